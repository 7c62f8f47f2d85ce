//! The batch queries of the BVH and the choice of traversal that answers them: one ray at a time
//! (`bvh.rs`, the oracle) or in SIMD packets (`packet.rs`). The choice is the caller's (a render
//! option); the hits never depend on it.

use crate::accel::batch::Rays;
use crate::accel::bvh::Bvh;
use crate::accel::packet::{self, Kernel};
use crate::accel::ray::{Hit, HitKey, Ray};

/// Which traversal answers the batch queries ([`Bvh::intersect_batch`],
/// [`Bvh::occluded_batch`]): a render option, not part of the BVH. Every choice returns the same
/// hits bit for bit; only the speed differs. Single queries always use the scalar traversal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Traversal {
    /// The widest packet kernel this CPU runs ([`Kernel::best`]), chosen at run time.
    #[default]
    Auto,
    /// One ray at a time: the oracle the packet kernels are tested against.
    Scalar,
    /// Packets with the given kernel; falls back to [`Traversal::Scalar`] when the CPU lacks
    /// its instructions (the command line refuses such a choice: [`Traversal::choose`]).
    Packet(Kernel),
}

impl Traversal {
    /// Every choice, in the order the tests compare them.
    pub const ALL: [Traversal; 5] = [
        Traversal::Auto,
        Traversal::Scalar,
        Traversal::Packet(Kernel::Portable8),
        Traversal::Packet(Kernel::Avx2x8),
        Traversal::Packet(Kernel::Avx512x16),
    ];

    /// What actually runs on this CPU: `Auto` and unavailable kernels resolved.
    pub fn resolve(self) -> Traversal {
        match self {
            Traversal::Auto => Traversal::Packet(Kernel::best()),
            Traversal::Packet(k) if !k.available() => Traversal::Scalar,
            t => t,
        }
    }

    /// The name used on the command line and in statistics.
    pub fn name(self) -> &'static str {
        match self {
            Traversal::Auto => "auto",
            Traversal::Scalar => "scalar",
            Traversal::Packet(Kernel::Portable8) => "packet8",
            Traversal::Packet(Kernel::Avx2x8) => "avx2x8",
            Traversal::Packet(Kernel::Avx512x16) => "avx512x16",
        }
    }

    /// The choice named `name` (see [`Traversal::name`]).
    pub fn from_name(name: &str) -> Option<Traversal> {
        Traversal::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The traversal named on the command line; the message says which names exist, or what
    /// this CPU lacks for the one named.
    pub fn choose(name: &str) -> Result<Traversal, String> {
        let t = Traversal::from_name(name)
            .ok_or("not one of auto, scalar, packet8, avx2x8, avx512x16".to_string())?;
        // The list of what runs leaves out "auto", which always does.
        crate::base::isa::require(t, &Traversal::ALL[1..])
    }
}

impl crate::base::isa::CpuKernel for Traversal {
    fn name(self) -> &'static str {
        Traversal::name(self)
    }

    fn lacking(self) -> Option<&'static str> {
        match self {
            Traversal::Packet(k) if !k.available() => Some(k.features()),
            _ => None,
        }
    }
}

impl Bvh {
    /// [`Bvh::intersect`] for each ray, in packets of consecutive rays unless `traversal` is
    /// [`Traversal::Scalar`] (or one this CPU lacks): the hits are the same bit for bit. Every
    /// element of `hits` is written (a miss as [`Hit::MISS`]), whatever it held.
    pub fn intersect_batch(
        &self,
        traversal: Traversal,
        rays: &[Ray],
        after: &[HitKey],
        hits: &mut [Hit],
    ) {
        self.intersect_rays(traversal, Rays::Structs(rays), after, hits);
    }

    /// [`Bvh::intersect_batch`] of rays in either form; camera rays ([`Rays::Camera`]) are
    /// camera queries, `after` must be [`HitKey::START`] throughout. The same hits.
    pub fn intersect_rays(
        &self,
        traversal: Traversal,
        rays: Rays,
        after: &[HitKey],
        hits: &mut [Hit],
    ) {
        assert_eq!(rays.len(), after.len());
        assert_eq!(rays.len(), hits.len());
        if let Traversal::Packet(k) = traversal.resolve() {
            return packet::intersect(k, self, rays, after, hits);
        }
        rays.with_structs(0..rays.len(), |start, rs| {
            let r = start..start + rs.len();
            self.intersect_scalar(rs, &after[r.clone()], &mut hits[r]);
        });
    }

    /// [`Bvh::occluded`] for each ray (packets as in [`Bvh::intersect_batch`]).
    pub fn occluded_batch(
        &self,
        traversal: Traversal,
        rays: &[Ray],
        after: &[HitKey],
        out: &mut [bool],
    ) {
        assert_eq!(rays.len(), after.len());
        assert_eq!(rays.len(), out.len());
        if let Traversal::Packet(k) = traversal.resolve() {
            return packet::occluded(k, self, rays, after, out);
        }
        self.occluded_scalar(rays, after, out);
    }
}
