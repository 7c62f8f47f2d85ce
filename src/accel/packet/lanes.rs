//! Lane vectors for the packet kernels: one small interface ([`Lanes`], [`Mask`]) over 16 f32
//! lanes in an AVX-512 register, 8 lanes in an AVX2 register, and 8 lanes in a plain array for
//! the portable kernel. The traversal is written once against this interface.
//!
//! Why explicit intrinsics: lane loops over `[f32; N]` arrays left to LLVM's auto-vectoriser
//! mostly vectorise, but next to scalar remnants (per-lane set-up, permutation picks, masks
//! folded to bits lane by lane; `objdump` of an AVX-512 build shows them) and with the
//! `[f32; N]` arrays kept in memory between loops. Here every value of a packet is one
//! register and every mask a `k` register (AVX-512) or one vector (AVX2), whatever the
//! optimiser's cost model decides.
//!
//! Every operation is the IEEE operation of the scalar code, lane by lane, so a lane rounds
//! exactly as the scalar test does:
//! - `add`, `sub`, `mul`, `div`, `sqrt` are the correctly rounded IEEE operations (no FMA:
//!   separate `vmulps` and `vaddps`; no `rcp`/`rsqrt` approximations).
//! - `max(a, b)` is `if a > b { a } else { b }` and `min(a, b)` is `if a < b { a } else { b }`:
//!   x86's `maxps`/`minps` semantics (the second operand when either is NaN), which is what the
//!   scalar slab fold writes out; never IEEE `maxNum`.
//! - Comparisons are the ordered predicates of Rust's `<`, `<=`, `>`, `>=`, `==` (false when
//!   either side is NaN).
//!
//! The AVX2 and AVX-512 types may only be used inside the `#[target_feature]` entry points of
//! `packet.rs`, which are entered after `Kernel::available` checked the CPU. Their methods are
//! `#[inline(always)]` so that they inline into those entry points, where the intrinsics can
//! be inlined too (a helper carrying no target feature cannot inline an intrinsic by itself).

use crate::accel::ray::{Hit, Ray};
use obvhs::aabb::Aabb;

/// A lane mask.
pub(crate) trait Mask: Copy {
    /// Lane `l` in bit `l`.
    fn bits(self) -> u32;
    /// `self & o`.
    fn and(self, o: Self) -> Self;
    /// `self | o`.
    fn or(self, o: Self) -> Self;
    /// `self & !o`.
    fn and_not(self, o: Self) -> Self;
}

/// Lanes of f32 (see the module documentation for the semantics of each operation).
pub(crate) trait Lanes: Copy {
    /// Lane count.
    const N: usize;
    /// Packets grouped under one interval test (`frustum.rs`): a group is `N * GROUP`
    /// consecutive rays, at most [`super::frustum::MAX_GROUP`] packets.
    const GROUP: usize;
    /// The mask type of comparisons.
    type M: Mask;
    fn splat(x: f32) -> Self;
    /// The first `N` values of `a`.
    fn load(a: &[f32; MAX_LANES]) -> Self;
    /// Writes the lanes to the first `N` values of `a`.
    fn store(self, a: &mut [f32; MAX_LANES]);
    /// The mask of the lanes whose bit is set in `b`.
    fn mask(b: u32) -> Self::M;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    fn div(self, o: Self) -> Self;
    fn abs(self) -> Self;
    /// `if self > o { self } else { o }`.
    fn max(self, o: Self) -> Self;
    /// `if self < o { self } else { o }`.
    fn min(self, o: Self) -> Self;
    fn lt(self, o: Self) -> Self::M;
    fn le(self, o: Self) -> Self::M;
    fn gt(self, o: Self) -> Self::M;
    fn ge(self, o: Self) -> Self::M;
    fn eq(self, o: Self) -> Self::M;
    /// `if m { a } else { b }` per lane.
    fn select(m: Self::M, a: Self, b: Self) -> Self;
    /// The lanes where `a`, `b` and `c` have the same sign bit (`-0` and a NaN by theirs):
    /// two bitwise operations on the values instead of six comparisons.
    fn same_sign(a: Self, b: Self, c: Self) -> Self::M;
    /// The least and the greatest lane, for bounds that only cull (`frustum.rs`): NaN-free
    /// lanes give the same value in any order of reduction, up to the sign of a zero.
    #[inline(always)]
    fn hmin(self) -> f32 {
        let mut a = [0.0f32; MAX_LANES];
        self.store(&mut a);
        a[..Self::N]
            .iter()
            .fold(f32::INFINITY, |m, &x| if x < m { x } else { m })
    }
    #[inline(always)]
    fn hmax(self) -> f32 {
        let mut a = [0.0f32; MAX_LANES];
        self.store(&mut a);
        a[..Self::N]
            .iter()
            .fold(f32::NEG_INFINITY, |m, &x| if x > m { x } else { m })
    }
    /// [`Frustum::entry`](super::frustum::Frustum) of two sibling boxes at once, where the
    /// kernel has a vector form of it (`f`: the frustum laid out for it); None where it has
    /// not, and the caller tests each box itself.
    /// `f`: the frustum laid out for it); None where it has not, and the caller tests each box
    /// itself.
    #[inline(always)]
    fn entry_pair(_f: &PairLanes, _a: &Aabb, _b: &Aabb, _t_hi: f32) -> Option<[Option<f32>; 2]> {
        None
    }
    /// `out[l] = Hit { t: t[l] as f64, prim: prim[l]'s bits, u: u[l], v: v[l] }` for each of
    /// the first `out.len()` lanes (at most `N`).
    #[inline(always)]
    fn store_hits(t: Self, prim: Self, u: Self, v: Self, out: &mut [Hit]) {
        store_hits_scalar(t, prim, u, v, out)
    }
    /// `as f32` of the rays' origins and directions as lanes `[ox, oy, oz, dx, dy, dz]`, lane
    /// `l` from `rays[l]` (at most `N` rays); lanes without a ray get origin 0 and direction
    /// (0, 0, 1).
    #[inline(always)]
    fn load_rays(rays: &[Ray]) -> [Self; 6] {
        load_rays_scalar(rays)
    }
}

/// [`Lanes::store_hits`] one lane at a time.
#[inline(always)]
fn store_hits_scalar<V: Lanes>(t: V, prim: V, u: V, v: V, out: &mut [Hit]) {
    let mut a = [[0.0f32; MAX_LANES]; 4];
    t.store(&mut a[0]);
    prim.store(&mut a[1]);
    u.store(&mut a[2]);
    v.store(&mut a[3]);
    for (l, h) in out.iter_mut().enumerate().take(V::N) {
        *h = Hit {
            t: f64::from(a[0][l]),
            prim: a[1][l].to_bits(),
            u: a[2][l],
            v: a[3][l],
        };
    }
}

/// Where each 32-bit word of sixteen consecutive [`Hit`]s comes from, for the AVX-512
/// [`Lanes::store_hits`]: word `16 k + j` of the block is output register `k`'s lane `j`.
/// `t`: its index among the 32 words of the sixteen `t`s as f64; `pu`: `prim` (0..16) or `u`
/// (16..32); `v`: `v`'s lane; the masks pick `t` words and `v` words (the rest, prim, u and the
/// padding, from `pu`). Built from the field offsets, so Rust's layout of `Hit` is read, not
/// assumed.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
struct HitWords {
    t: [[u32; 16]; 6],
    pu: [[u32; 16]; 6],
    v: [[u32; 16]; 6],
    t_mask: [u16; 6],
    v_mask: [u16; 6],
}

#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const HIT_WORDS: HitWords = {
    use std::mem::{offset_of, size_of};
    assert!(size_of::<Hit>() == 24 && offset_of!(Hit, t) % 4 == 0);
    let (ot, op) = (offset_of!(Hit, t) / 4, offset_of!(Hit, prim) / 4);
    let (ou, ov) = (offset_of!(Hit, u) / 4, offset_of!(Hit, v) / 4);
    let mut w = HitWords {
        t: [[0; 16]; 6],
        pu: [[0; 16]; 6],
        v: [[0; 16]; 6],
        t_mask: [0; 6],
        v_mask: [0; 6],
    };
    let mut i = 0;
    while i < 96 {
        let (k, j, hit, slot) = (i / 16, i % 16, (i / 6) as u32, i % 6);
        if slot == ot || slot == ot + 1 {
            w.t[k][j] = 2 * hit + (slot - ot) as u32;
            w.t_mask[k] |= 1 << j;
        } else if slot == ov {
            w.v[k][j] = hit;
            w.v_mask[k] |= 1 << j;
        } else if slot == ou {
            w.pu[k][j] = 16 + hit;
        } else if slot == op {
            w.pu[k][j] = hit;
        }
        i += 1;
    }
    w
};

/// [`Lanes::load_rays`] one value at a time.
#[inline(always)]
fn load_rays_scalar<V: Lanes>(rays: &[Ray]) -> [V; 6] {
    let mut a = [[0.0f32; MAX_LANES]; 6];
    a[5] = [1.0; MAX_LANES];
    for (l, r) in rays.iter().enumerate().take(V::N) {
        // f64 -> f32 as glam's as_vec3: round to nearest.
        a[0][l] = r.origin.x as f32;
        a[1][l] = r.origin.y as f32;
        a[2][l] = r.origin.z as f32;
        a[3][l] = r.dir.x as f32;
        a[4][l] = r.dir.y as f32;
        a[5][l] = r.dir.z as f32;
    }
    a.map(|v| V::load(&v))
}

/// A group's interval bounds laid out for [`Lanes::entry_pair`] over the 16 f32s of two boxes
/// (an [`Aabb`] is min x, y, z, padding, max x, y, z, padding): lanes `4 g + a` hold axis
/// `a < 3` of group `g`, where group 0 is the first box's near planes, 1 its far planes, 2 and
/// 3 the second box's; lanes `4 g + 3` are padding.
pub(crate) struct PairLanes {
    /// Which of the 16 f32s each lane takes: its axis' near or far plane (the group's octant).
    pub(crate) index: [u32; 16],
    pub(crate) o_lo: [f32; 16],
    pub(crate) o_hi: [f32; 16],
    pub(crate) i_lo: [f32; 16],
    pub(crate) i_hi: [f32; 16],
    pub(crate) t_lo: f32,
}

/// The widest lane count of any kernel.
pub(crate) const MAX_LANES: usize = 16;

/// The portable kernel's lanes: plain arrays, so the build's baseline (SSE2 on x86-64) is all
/// it needs. Masks hold 0 or 1 per lane (`[bool; 8]` keeps LLVM from vectorising the loops).
#[derive(Clone, Copy)]
pub(crate) struct Portable8([f32; 8]);

#[derive(Clone, Copy)]
pub(crate) struct PortableMask([u32; 8]);

impl Mask for PortableMask {
    #[inline(always)]
    fn bits(self) -> u32 {
        let mut b = 0;
        for (l, &x) in self.0.iter().enumerate() {
            b |= x << l;
        }
        b
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        PortableMask(std::array::from_fn(|l| self.0[l] & o.0[l]))
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        PortableMask(std::array::from_fn(|l| self.0[l] | o.0[l]))
    }
    #[inline(always)]
    fn and_not(self, o: Self) -> Self {
        PortableMask(std::array::from_fn(|l| self.0[l] & !o.0[l] & 1))
    }
}

impl Portable8 {
    #[inline(always)]
    fn map2(self, o: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        Portable8(std::array::from_fn(|l| f(self.0[l], o.0[l])))
    }
    #[inline(always)]
    fn cmp(self, o: Self, f: impl Fn(f32, f32) -> bool) -> PortableMask {
        PortableMask(std::array::from_fn(|l| f(self.0[l], o.0[l]) as u32))
    }
}

impl Lanes for Portable8 {
    const N: usize = 8;
    const GROUP: usize = 16;
    type M = PortableMask;
    #[inline(always)]
    fn same_sign(a: Self, b: Self, c: Self) -> PortableMask {
        PortableMask(std::array::from_fn(|l| {
            let (x, y, z) = (a.0[l].to_bits(), b.0[l].to_bits(), c.0[l].to_bits());
            1 ^ (((x ^ y) | (x ^ z)) >> 31)
        }))
    }
    #[inline(always)]
    fn splat(x: f32) -> Self {
        Portable8([x; 8])
    }
    #[inline(always)]
    fn load(a: &[f32; MAX_LANES]) -> Self {
        Portable8(std::array::from_fn(|l| a[l]))
    }
    #[inline(always)]
    fn store(self, a: &mut [f32; MAX_LANES]) {
        a[..8].copy_from_slice(&self.0);
    }
    #[inline(always)]
    fn mask(b: u32) -> PortableMask {
        PortableMask(std::array::from_fn(|l| (b >> l) & 1))
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.map2(o, |a, b| a + b)
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.map2(o, |a, b| a - b)
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.map2(o, |a, b| a * b)
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self.map2(o, |a, b| a / b)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Portable8(self.0.map(f32::abs))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.map2(o, |a, b| if a > b { a } else { b })
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        self.map2(o, |a, b| if a < b { a } else { b })
    }
    #[inline(always)]
    fn lt(self, o: Self) -> PortableMask {
        self.cmp(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: Self) -> PortableMask {
        self.cmp(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> PortableMask {
        self.cmp(o, |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> PortableMask {
        self.cmp(o, |a, b| a >= b)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> PortableMask {
        self.cmp(o, |a, b| a == b)
    }
    #[inline(always)]
    fn select(m: PortableMask, a: Self, b: Self) -> Self {
        Portable8(std::array::from_fn(|l| {
            if m.0[l] != 0 { a.0[l] } else { b.0[l] }
        }))
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{Avx2x8, Avx512x16};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{
        Aabb, HIT_WORDS, Hit, Lanes, MAX_LANES, Mask, PairLanes, load_rays_scalar,
        store_hits_scalar,
    };
    use crate::accel::bvh::FAR_SCALE;
    use crate::accel::ray::Ray;
    use glam::DVec3;
    use std::arch::x86_64::*;
    use std::mem::{offset_of, size_of};

    /// A [`Ray`] starts with its origin and direction as six consecutive f64s (`Ray` is not
    /// `#[repr(C)]`, so this is checked rather than assumed; otherwise the scalar loads run).
    const RAY_STARTS_WITH_SIX_F64: bool = offset_of!(Ray, origin) == 0
        && offset_of!(Ray, dir) == size_of::<DVec3>()
        && size_of::<DVec3>() == 3 * size_of::<f64>()
        && size_of::<Ray>() >= 6 * size_of::<f64>();

    /// 8 lanes in an AVX2 register; masks are vectors of all-ones / all-zeros lanes.
    #[derive(Clone, Copy)]
    pub(crate) struct Avx2x8(__m256);

    #[derive(Clone, Copy)]
    pub(crate) struct Avx2Mask(__m256);

    // SAFETY (every `unsafe` block in the AVX2 impls): these values exist only inside
    // `packet::x86::run_avx2`, entered after `Kernel::Avx2x8.available()` found AVX2 on this
    // CPU; loads and stores stay inside the `MAX_LANES`-long arrays they are given.
    impl Mask for Avx2Mask {
        #[inline(always)]
        fn bits(self) -> u32 {
            unsafe { _mm256_movemask_ps(self.0) as u32 }
        }
        #[inline(always)]
        fn and(self, o: Self) -> Self {
            Avx2Mask(unsafe { _mm256_and_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn or(self, o: Self) -> Self {
            Avx2Mask(unsafe { _mm256_or_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn and_not(self, o: Self) -> Self {
            // andnot(a, b) = !a & b.
            Avx2Mask(unsafe { _mm256_andnot_ps(o.0, self.0) })
        }
    }

    impl Avx2x8 {
        #[inline(always)]
        fn cmp<const P: i32>(self, o: Self) -> Avx2Mask {
            Avx2Mask(unsafe { _mm256_cmp_ps::<P>(self.0, o.0) })
        }
    }

    impl Lanes for Avx2x8 {
        const N: usize = 8;
        const GROUP: usize = 16;
        type M = Avx2Mask;
        #[inline(always)]
        fn splat(x: f32) -> Self {
            Avx2x8(unsafe { _mm256_set1_ps(x) })
        }
        #[inline(always)]
        fn load(a: &[f32; MAX_LANES]) -> Self {
            Avx2x8(unsafe { _mm256_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, a: &mut [f32; MAX_LANES]) {
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn mask(b: u32) -> Avx2Mask {
            unsafe {
                let lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
                let set = _mm256_and_si256(_mm256_set1_epi32(b as i32), lane);
                Avx2Mask(_mm256_castsi256_ps(_mm256_cmpeq_epi32(set, lane)))
            }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            Avx2x8(unsafe { _mm256_add_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            Avx2x8(unsafe { _mm256_sub_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            Avx2x8(unsafe { _mm256_mul_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            Avx2x8(unsafe { _mm256_div_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Avx2x8(unsafe {
                _mm256_and_ps(self.0, _mm256_castsi256_ps(_mm256_set1_epi32(!(1 << 31))))
            })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            Avx2x8(unsafe { _mm256_max_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            Avx2x8(unsafe { _mm256_min_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Avx2Mask {
            self.cmp::<_CMP_LT_OQ>(o)
        }
        #[inline(always)]
        fn le(self, o: Self) -> Avx2Mask {
            self.cmp::<_CMP_LE_OQ>(o)
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Avx2Mask {
            self.cmp::<_CMP_GT_OQ>(o)
        }
        #[inline(always)]
        fn ge(self, o: Self) -> Avx2Mask {
            self.cmp::<_CMP_GE_OQ>(o)
        }
        #[inline(always)]
        fn eq(self, o: Self) -> Avx2Mask {
            self.cmp::<_CMP_EQ_OQ>(o)
        }
        #[inline(always)]
        fn select(m: Avx2Mask, a: Self, b: Self) -> Self {
            // blendv takes its second operand where the mask lane's sign bit is set.
            Avx2x8(unsafe { _mm256_blendv_ps(b.0, a.0, m.0) })
        }
        #[inline(always)]
        fn same_sign(a: Self, b: Self, c: Self) -> Avx2Mask {
            // (a ^ b) | (a ^ c) has its sign bit set where the signs differ; spread it over
            // the lane and invert, for a whole-lane mask as the comparisons give.
            unsafe {
                let d = _mm256_or_ps(_mm256_xor_ps(a.0, b.0), _mm256_xor_ps(a.0, c.0));
                let d = _mm256_srai_epi32::<31>(_mm256_castps_si256(d));
                let all = _mm256_set1_epi32(-1);
                Avx2Mask(_mm256_castsi256_ps(_mm256_xor_si256(d, all)))
            }
        }
        #[inline(always)]
        fn hmin(self) -> f32 {
            // Halves, then pairs, then neighbours.
            unsafe {
                let m = _mm_min_ps(
                    _mm256_castps256_ps128(self.0),
                    _mm256_extractf128_ps::<1>(self.0),
                );
                let m = _mm_min_ps(m, _mm_movehl_ps(m, m));
                _mm_cvtss_f32(_mm_min_ss(m, _mm_shuffle_ps::<1>(m, m)))
            }
        }
        #[inline(always)]
        fn hmax(self) -> f32 {
            unsafe {
                let m = _mm_max_ps(
                    _mm256_castps256_ps128(self.0),
                    _mm256_extractf128_ps::<1>(self.0),
                );
                let m = _mm_max_ps(m, _mm_movehl_ps(m, m));
                _mm_cvtss_f32(_mm_max_ss(m, _mm_shuffle_ps::<1>(m, m)))
            }
        }
    }

    /// 16 lanes in an AVX-512 register; masks are `k` registers.
    #[derive(Clone, Copy)]
    pub(crate) struct Avx512x16(__m512);

    #[derive(Clone, Copy)]
    pub(crate) struct Avx512Mask(__mmask16);

    impl Mask for Avx512Mask {
        #[inline(always)]
        fn bits(self) -> u32 {
            u32::from(self.0)
        }
        #[inline(always)]
        fn and(self, o: Self) -> Self {
            Avx512Mask(self.0 & o.0)
        }
        #[inline(always)]
        fn or(self, o: Self) -> Self {
            Avx512Mask(self.0 | o.0)
        }
        #[inline(always)]
        fn and_not(self, o: Self) -> Self {
            Avx512Mask(self.0 & !o.0)
        }
    }

    impl Avx512x16 {
        #[inline(always)]
        fn cmp<const P: i32>(self, o: Self) -> Avx512Mask {
            Avx512Mask(unsafe { _mm512_cmp_ps_mask::<P>(self.0, o.0) })
        }
    }

    // SAFETY (every `unsafe` block in the AVX-512 impl): these values exist only inside
    // `packet::x86::run_avx512`, entered after `Kernel::Avx512x16.available()` found
    // AVX-512 F/VL/BW/DQ on this CPU; loads and stores cover exactly the `MAX_LANES`-long
    // arrays they are given.
    impl Lanes for Avx512x16 {
        const N: usize = 16;
        // A 4 x 4 pixel block at 64 samples per pixel: render.rs's batches of 1024 rays.
        const GROUP: usize = 64;
        type M = Avx512Mask;
        #[inline(always)]
        fn splat(x: f32) -> Self {
            Avx512x16(unsafe { _mm512_set1_ps(x) })
        }
        #[inline(always)]
        fn load(a: &[f32; MAX_LANES]) -> Self {
            Avx512x16(unsafe { _mm512_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, a: &mut [f32; MAX_LANES]) {
            unsafe { _mm512_storeu_ps(a.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn mask(b: u32) -> Avx512Mask {
            Avx512Mask(b as __mmask16)
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            Avx512x16(unsafe { _mm512_add_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            Avx512x16(unsafe { _mm512_sub_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            Avx512x16(unsafe { _mm512_mul_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            Avx512x16(unsafe { _mm512_div_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Avx512x16(unsafe { _mm512_abs_ps(self.0) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            Avx512x16(unsafe { _mm512_max_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            Avx512x16(unsafe { _mm512_min_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Avx512Mask {
            self.cmp::<_CMP_LT_OQ>(o)
        }
        #[inline(always)]
        fn le(self, o: Self) -> Avx512Mask {
            self.cmp::<_CMP_LE_OQ>(o)
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Avx512Mask {
            self.cmp::<_CMP_GT_OQ>(o)
        }
        #[inline(always)]
        fn ge(self, o: Self) -> Avx512Mask {
            self.cmp::<_CMP_GE_OQ>(o)
        }
        #[inline(always)]
        fn eq(self, o: Self) -> Avx512Mask {
            self.cmp::<_CMP_EQ_OQ>(o)
        }
        #[inline(always)]
        fn select(m: Avx512Mask, a: Self, b: Self) -> Self {
            // mask_blend takes its third operand where the mask bit is set.
            Avx512x16(unsafe { _mm512_mask_blend_ps(m.0, b.0, a.0) })
        }
        /// The scalar entry test's operations lane by lane (a near lane the least of its four
        /// corner products, a far lane the greatest), then each box's fold over its three
        /// lanes within one 128-bit lane. The fold's order differs from the scalar one, which
        /// can change only the sign of a zero entry distance (no term is NaN: every `1 / d`
        /// of a group is finite), and the entry is used only to cull and to order.
        #[inline(always)]
        fn entry_pair(f: &PairLanes, a: &Aabb, b: &Aabb, t_hi: f32) -> Option<[Option<f32>; 2]> {
            // SAFETY: as every block of this impl; an `Aabb` is 8 f32s (packet.rs asserts it).
            unsafe {
                let load = |a: &[f32; 16]| _mm512_loadu_ps(a.as_ptr());
                let index = _mm512_loadu_si512(f.index.as_ptr() as *const __m512i);
                let boxes = _mm512_insertf32x8::<1>(
                    _mm512_castps256_ps512(_mm256_loadu_ps(a as *const Aabb as *const f32)),
                    _mm256_loadu_ps(b as *const Aabb as *const f32),
                );
                let p = _mm512_permutexvar_ps(index, boxes);
                let (il, ih) = (load(&f.i_lo), load(&f.i_hi));
                let xl = _mm512_sub_ps(p, load(&f.o_hi));
                let xh = _mm512_sub_ps(p, load(&f.o_lo));
                let (a, b) = (_mm512_mul_ps(xl, il), _mm512_mul_ps(xl, ih));
                let (c, d) = (_mm512_mul_ps(xh, il), _mm512_mul_ps(xh, ih));
                let near = _mm512_min_ps(_mm512_min_ps(a, b), _mm512_min_ps(c, d));
                let far = _mm512_max_ps(_mm512_max_ps(a, b), _mm512_max_ps(c, d));
                let t = _mm512_mask_blend_ps(0xf0f0, near, far);
                // Padding: t_lo in the near groups (the fold starts from it), +inf in the far.
                let t = _mm512_mask_blend_ps(0x0808, t, _mm512_set1_ps(f.t_lo));
                let t = _mm512_mask_blend_ps(0x8080, t, _mm512_set1_ps(f32::INFINITY));
                // Greatest and least of each four lanes, in every one of them.
                let hi = _mm512_max_ps(t, _mm512_permute_ps::<0xb1>(t));
                let hi = _mm512_max_ps(hi, _mm512_permute_ps::<0x4e>(hi));
                let lo = _mm512_min_ps(t, _mm512_permute_ps::<0xb1>(t));
                let lo = _mm512_min_ps(lo, _mm512_permute_ps::<0x4e>(lo));
                // Each box's exit (groups 1 and 3) beside its entry (groups 0 and 2).
                let exit = _mm512_shuffle_f32x4::<0xb1>(lo, lo);
                let exit = _mm512_min_ps(
                    _mm512_set1_ps(t_hi),
                    _mm512_mul_ps(exit, _mm512_set1_ps(FAR_SCALE)),
                );
                let hit = _mm512_cmp_ps_mask::<_CMP_LE_OQ>(hi, exit);
                let t0 = _mm512_cvtss_f32(hi);
                let t1 = _mm_cvtss_f32(_mm512_extractf32x4_ps::<2>(hi));
                Some([
                    (hit & 1 != 0).then_some(t0),
                    (hit & 0x100 != 0).then_some(t1),
                ])
            }
        }
        /// Sixteen hits as six whole-line stores: each output register of 16 words is
        /// permuted from the widened `t` (two registers), `prim` and `u` (one two-source
        /// permute), and `v`, after [`HIT_WORDS`]' tables.
        #[inline(always)]
        fn store_hits(t: Self, prim: Self, u: Self, v: Self, out: &mut [Hit]) {
            if out.len() < 16 {
                return store_hits_scalar(t, prim, u, v, out);
            }
            let w = &HIT_WORDS;
            // SAFETY: as every block of this impl; `out` holds 16 `Hit`s, 96 words (asserted
            // with the tables), written by six unaligned 64-byte stores.
            unsafe {
                let t0 = _mm512_castpd_si512(_mm512_cvtps_pd(_mm512_castps512_ps256(t.0)));
                let t1 = _mm512_castpd_si512(_mm512_cvtps_pd(_mm512_extractf32x8_ps::<1>(t.0)));
                let (p, u, v) = (
                    _mm512_castps_si512(prim.0),
                    _mm512_castps_si512(u.0),
                    _mm512_castps_si512(v.0),
                );
                let base = out.as_mut_ptr() as *mut i32;
                for k in 0..6 {
                    let load = |a: &[u32; 16]| _mm512_loadu_si512(a.as_ptr() as *const __m512i);
                    let a = _mm512_permutex2var_epi32(t0, load(&w.t[k]), t1);
                    let b = _mm512_permutex2var_epi32(p, load(&w.pu[k]), u);
                    let c = _mm512_permutexvar_epi32(load(&w.v[k]), v);
                    let r = _mm512_mask_blend_epi32(
                        w.t_mask[k],
                        _mm512_mask_blend_epi32(w.v_mask[k], b, c),
                        a,
                    );
                    _mm512_storeu_si512(base.add(16 * k) as *mut __m512i, r);
                }
            }
        }
        #[inline(always)]
        fn same_sign(a: Self, b: Self, c: Self) -> Avx512Mask {
            // One ternary-logic instruction, (a ^ b) | (a ^ c) (truth table 0x7e: zero only
            // where all three bits agree), then its sign bits.
            unsafe {
                let (a, b, c) = (
                    _mm512_castps_si512(a.0),
                    _mm512_castps_si512(b.0),
                    _mm512_castps_si512(c.0),
                );
                let d = _mm512_ternarylogic_epi32::<0x7e>(a, b, c);
                Avx512Mask(!_mm512_movepi32_mask(d))
            }
        }
        #[inline(always)]
        fn hmin(self) -> f32 {
            unsafe { _mm512_reduce_min_ps(self.0) }
        }
        #[inline(always)]
        fn hmax(self) -> f32 {
            unsafe { _mm512_reduce_max_ps(self.0) }
        }
        /// One masked 6-double load and one conversion per ray, then a 16 x 8 -> 8 x 16
        /// transpose in registers (three rounds of two-source permutes). Lane by lane the same
        /// round-to-nearest conversion as `as f32`, instead of 96 scalar conversions and
        /// stores whose reload as vectors would stall on store forwarding.
        #[inline(always)]
        fn load_rays(rays: &[Ray]) -> [Self; 6] {
            if !RAY_STARTS_WITH_SIX_F64 {
                return load_rays_scalar(rays);
            }
            // No closures or `array::from_fn` here: a closure does not inherit the entry
            // point's target features, so the intrinsics in it would not be inlined.
            unsafe {
                let missing = _mm512_setr_pd(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
                // z[j]: rays 2j (elements 0..8) and 2j + 1 (8..16), each [ox oy oz dx dy dz 0 0].
                let mut z = [_mm512_setzero_ps(); 8];
                for (j, z) in z.iter_mut().enumerate() {
                    let mut pair = [_mm256_setzero_ps(); 2];
                    for (k, p) in pair.iter_mut().enumerate() {
                        let l = 2 * j + k;
                        let r = if l < rays.len() {
                            // SAFETY (with the block's): mask 0x3f reads only the first six
                            // f64s of `rays[l]`, which RAY_STARTS_WITH_SIX_F64 shows are its
                            // origin and direction; masked-off lanes are not accessed.
                            _mm512_mask_loadu_pd(missing, 0x3f, (&rays[l] as *const Ray).cast())
                        } else {
                            missing
                        };
                        *p = _mm512_cvtpd_ps(r);
                    }
                    *z = _mm512_insertf32x8::<1>(_mm512_castps256_ps512(pair[0]), pair[1]);
                }
                // Round 1, per group g of 4 rays: lo[g] = components 0..4 of those rays
                // (ray-major), hi[g] = components 4..8.
                let i_lo =
                    _mm512_setr_epi32(0, 1, 2, 3, 8, 9, 10, 11, 16, 17, 18, 19, 24, 25, 26, 27);
                let i_hi = _mm512_add_epi32(i_lo, _mm512_set1_epi32(4));
                let (mut lo, mut hi) = ([_mm512_setzero_ps(); 4], [_mm512_setzero_ps(); 4]);
                for g in 0..4 {
                    lo[g] = _mm512_permutex2var_ps(z[2 * g], i_lo, z[2 * g + 1]);
                    hi[g] = _mm512_permutex2var_ps(z[2 * g], i_hi, z[2 * g + 1]);
                }
                // Round 2, per 8 rays: two components, each over the 8 rays.
                let i_01 =
                    _mm512_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28, 1, 5, 9, 13, 17, 21, 25, 29);
                let i_23 = _mm512_add_epi32(i_01, _mm512_set1_epi32(2));
                let mut c = [[_mm512_setzero_ps(); 2]; 3];
                for h in 0..2 {
                    c[0][h] = _mm512_permutex2var_ps(lo[2 * h], i_01, lo[2 * h + 1]);
                    c[1][h] = _mm512_permutex2var_ps(lo[2 * h], i_23, lo[2 * h + 1]);
                    c[2][h] = _mm512_permutex2var_ps(hi[2 * h], i_01, hi[2 * h + 1]);
                }
                // Round 3: rays 0..8 and 8..16 of one component (128-bit lanes 0,1 or 2,3).
                [
                    Avx512x16(_mm512_shuffle_f32x4::<0x44>(c[0][0], c[0][1])),
                    Avx512x16(_mm512_shuffle_f32x4::<0xee>(c[0][0], c[0][1])),
                    Avx512x16(_mm512_shuffle_f32x4::<0x44>(c[1][0], c[1][1])),
                    Avx512x16(_mm512_shuffle_f32x4::<0xee>(c[1][0], c[1][1])),
                    Avx512x16(_mm512_shuffle_f32x4::<0x44>(c[2][0], c[2][1])),
                    Avx512x16(_mm512_shuffle_f32x4::<0xee>(c[2][0], c[2][1])),
                ]
            }
        }
    }
}
