//! Several packets down the tree together: one interval test per node for all their lanes
//! (Reshetov, Soupikov & Hurley, "Multi-level ray tracing algorithm", SIGGRAPH 2005; Embree's
//! coherent stream mode), the packets' own slab tests only at leaves.
//!
//! A batch carries the samples of a 4 x 4 pixel block together, up to 64 per pixel in four
//! groups of 16 (render.rs), so one 16-lane packet spans one pixel and the 64 packets of a
//! 64-spp batch span the block four times over: inner nodes are then fetched and tested once
//! per 1024 rays instead of once per 16 (notes/coherent-traversal.md §2, "BVH8 frustum 8x8").
//! The 8-lane kernels group 16 packets (128 rays).
//!
//! **Exactness.** The interval test culls a node only when every lane's own slab test would
//! cull it, so the set of triangles that can give a lane its answer is unchanged and the
//! answer, defined by the triangle test alone (`packet.rs`), has the same bits. Why it is
//! conservative: the packets share one octant, so every lane takes the same near plane `nb`
//! and far plane `fb` per axis, and its terms are `fl(fl(nb - o) * i)` with `i = 1 / d`
//! finite. Correctly rounded subtraction and multiplication are monotone in each argument, so
//! with `o` in `[o_lo, o_hi]` and `i` in `[i_lo, i_hi]` over the lanes, `fl(nb - o)` lies in
//! `[fl(nb - o_hi), fl(nb - o_lo)]` and each lane's product between the least and the greatest
//! of the four corner products, rounded the same way. The lane folds its terms with max (near)
//! and min (far), then scales the far distance by `FAR_SCALE` and bounds it by its `t_hi`, all
//! monotone again; so its entry distance is at least the interval fold's `tn` and its exit at
//! most the interval fold's `tf`, and `tn > tf` means no lane meets the box. Lanes whose
//! `1 / d` is not finite (an axis-parallel direction, where `0 * inf` gives the NaN terms the
//! scalar fold drops) would break the argument: such packets are not grouped. The AVX-512
//! kernel tests a node's two children in one register (`Lanes::entry_pair`) with the same
//! terms; only the order of each fold differs, which changes at most the sign of a zero.

use glam::Vec3A;
use obvhs::aabb::Aabb;

use super::lanes::{Lanes, Mask, PairLanes};
use super::{Packet, Query, plane};
use crate::accel::bvh::{Bvh, FAR_SCALE};

/// The most packets grouped under one interval test (`Lanes::GROUP`): the capacity of the
/// group's packet list on the stack.
pub(super) const MAX_GROUP: usize = 64;

/// Packets of a smaller group tried when a whole group's packets cannot share one interval
/// test (`packet::run`), the size of the 8-lane kernels' group. Batches of shadow rays toward
/// several lights (as in the translucent benchmark scene) seldom make a coherent 64-packet
/// group, but their quarters often do; without it their packets would go down one by one.
pub(super) const SUBGROUP: usize = 16;

/// The packets of a group must point within this cosine of the group's mean direction (about
/// 8 degrees); a wider group's intervals would admit most of the tree and each packet would
/// pay a slab test at every leaf.
const GROUP_COS: f32 = 0.99;

/// Bounds over the valid lanes of a group of packets.
pub(super) struct Frustum {
    /// The near and far plane offsets shared by every lane (`Packet::octant`).
    octant: [usize; 6],
    o_lo: [f32; 3],
    o_hi: [f32; 3],
    i_lo: [f32; 3],
    i_hi: [f32; 3],
    /// The least `t_lo` of the lanes.
    t_lo: f32,
    mean_dir: Vec3A,
    /// The same bounds laid out for the kernel's test of two sibling boxes at once.
    pair: PairLanes,
}

/// `if a < b { a } else { b }`: f32::min's NaN handling costs three instructions more, and
/// no NaN reaches these bounds (module doc).
#[inline(always)]
fn lt_or(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// `if a > b { a } else { b }`.
#[inline(always)]
fn gt_or(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// The least lane of `lo` and the greatest of `hi`.
#[inline(always)]
fn reduce<V: Lanes>(lo: V, hi: V) -> (f32, f32) {
    (lo.hmin(), hi.hmax())
}

impl Frustum {
    /// The bounds of `ps`, or None when they cannot share them (different octants, a
    /// non-finite `1 / d`, directions spread wider than [`GROUP_COS`]).
    #[inline(always)]
    pub(super) fn of<V: Lanes>(ps: &[Packet<V>]) -> Option<Frustum> {
        let octant = ps.first()?.octant?;
        let (inf, neg) = (V::splat(f32::INFINITY), V::splat(f32::NEG_INFINITY));
        // Lane-wise bounds over the packets first, one horizontal reduction at the end.
        let mut lo = [inf; 7];
        let mut hi = [neg; 7];
        let mut mean_dir = Vec3A::ZERO;
        for p in ps {
            if p.octant != Some(octant) {
                return None;
            }
            if p.pending == 0 {
                continue;
            }
            let m = V::mask(p.pending);
            for (k, v) in [p.ox, p.oy, p.oz, p.ix, p.iy, p.iz, p.t_lo]
                .into_iter()
                .enumerate()
            {
                lo[k] = lo[k].min(V::select(m, v, inf));
                hi[k] = hi[k].max(V::select(m, v, neg));
            }
            mean_dir += p.mean_dir;
        }
        // A loop, not `array::map`: its closure would not inline into the target-feature
        // kernel, and the intrinsics in `reduce` with it.
        let mut r = [(0.0, 0.0); 7];
        for k in 0..7 {
            r[k] = reduce(lo[k], hi[k]);
        }
        // Every 1 / d finite (module doc); an all-idle group has infinite bounds too.
        if !r[3..6].iter().all(|(l, h)| l.is_finite() && h.is_finite()) {
            return None;
        }
        // Within GROUP_COS of the sum of the packets' directions, tested squared as
        // `packet.rs`'s `spread` does: no square root or division per packet.
        let m2 = mean_dir.length_squared();
        let coherent = m2 > 0.0
            && m2.is_finite()
            && ps.iter().all(|p| {
                let dm = p.mean_dir.dot(mean_dir);
                p.pending == 0
                    || (dm >= 0.0
                        && dm * dm >= GROUP_COS * GROUP_COS * p.mean_dir.length_squared() * m2)
            });
        // Tests group every packet the bounds allow, however spread: wide intervals exercise
        // the conservative test on every ray set.
        #[cfg(test)]
        let coherent = coherent || super::FORCE_PACKETS.with(|f| f.get());
        if !coherent {
            return None;
        }
        let mut pair = PairLanes {
            index: [0; 16],
            o_lo: [0.0; 16],
            o_hi: [0.0; 16],
            i_lo: [0.0; 16],
            i_hi: [0.0; 16],
            t_lo: r[6].0,
        };
        for g in 0..4 {
            for a in 0..3 {
                let l = 4 * g + a;
                // Groups 1 and 3 are far planes; 2 and 3 read the second node.
                let plane = octant[a + 3 * (g % 2)];
                pair.index[l] = (8 * (g / 2) + plane) as u32;
                (pair.o_lo[l], pair.o_hi[l]) = (r[a].0, r[a].1);
                (pair.i_lo[l], pair.i_hi[l]) = (r[3 + a].0, r[3 + a].1);
            }
        }
        Some(Frustum {
            octant,
            o_lo: [r[0].0, r[1].0, r[2].0],
            o_hi: [r[0].1, r[1].1, r[2].1],
            i_lo: [r[3].0, r[4].0, r[5].0],
            i_hi: [r[3].1, r[4].1, r[5].1],
            t_lo: r[6].0,
            mean_dir,
            pair,
        })
    }

    /// A lower bound of every lane's entry distance of `b`, or None when no lane with exit
    /// bound at most `t_hi` meets it (module doc).
    #[inline(always)]
    fn entry(&self, b: &Aabb, t_hi: f32) -> Option<f32> {
        let mut tn = self.t_lo;
        let mut tf = f32::INFINITY;
        for a in 0..3 {
            let (il, ih) = (self.i_lo[a], self.i_hi[a]);
            let nb = plane(b, self.octant[a]);
            let (xl, xh) = (nb - self.o_hi[a], nb - self.o_lo[a]);
            let near = lt_or(lt_or(xl * il, xl * ih), lt_or(xh * il, xh * ih));
            let fb = plane(b, self.octant[a + 3]);
            let (yl, yh) = (fb - self.o_hi[a], fb - self.o_lo[a]);
            let far = gt_or(gt_or(yl * il, yl * ih), gt_or(yh * il, yh * ih));
            tn = gt_or(near, tn);
            tf = lt_or(far, tf);
        }
        let tf = lt_or(t_hi, tf * FAR_SCALE);
        (tn <= tf).then_some(tn)
    }
}

/// The greatest `t_hi` over the packets' lanes: the group's culling bound.
#[inline(always)]
fn group_t_hi<V: Lanes>(ps: &[Packet<V>]) -> f32 {
    let mut m = V::splat(f32::NEG_INFINITY);
    for p in ps {
        m = m.max(p.t_hi);
    }
    m.hmax()
}

/// The group walk's stack of (node, the group's entry distance): on the call's own stack
/// frame up to 64 entries, so a batch allocates nothing for it.
pub(super) type GroupStack = smallvec::SmallVec<[(u32, f32); 64]>;

/// Traces the packets `ps` (with their queries `qs`) through `bvh` under one interval test.
#[inline(always)]
pub(super) fn traverse<V: Lanes, const ANY_HIT: bool>(
    bvh: &Bvh,
    f: &Frustum,
    ps: &mut [Packet<V>],
    qs: &mut [Query<'_>],
    stack: &mut GroupStack,
) {
    #[cfg(test)]
    super::GROUPED.with(|g| g.set(g.get() + ps.len()));
    let nodes = bvh.nodes();
    let (tris, ids) = (bvh.leaf_triangles(), bvh.original_ids());
    let Some(root) = nodes.first() else {
        return;
    };
    let mut t_hi = group_t_hi(ps);
    let Some(mut t_near) = f.entry(root.aabb(), t_hi) else {
        return;
    };
    let mut index = 0usize;
    stack.clear();
    loop {
        // The bound may have shrunk since the node was pushed.
        if t_near <= t_hi {
            let node = &nodes[index];
            if node.is_leaf() {
                let (first, count) = (node.first_index as usize, node.prim_count as usize);
                let planes = super::octant_planes(node.aabb(), &f.octant);
                for (p, q) in ps.iter_mut().zip(qs.iter_mut()) {
                    if p.pending == 0 {
                        continue;
                    }
                    let (_, live) = p.slab_planes(&planes, V::mask(p.pending));
                    if live.bits() != 0 {
                        p.leaf::<ANY_HIT>(q, tris, ids, first, count, live);
                    }
                }
                t_hi = group_t_hi(ps);
                if t_hi == f32::NEG_INFINITY {
                    return;
                }
            } else {
                let left = node.first_index as usize;
                let (bl, br) = (nodes[left].aabb(), nodes[left + 1].aabb());
                let entries = V::entry_pair(&f.pair, bl, br, t_hi)
                    .unwrap_or_else(|| [f.entry(bl, t_hi), f.entry(br, t_hi)]);
                match (entries[0], entries[1]) {
                    (Some(tl), Some(tr)) => {
                        // Nearer child first along the group's mean direction.
                        let gap = (bl.min + bl.max - br.min - br.max).dot(f.mean_dir);
                        let (near, far) = if gap <= 0.0 {
                            ((left, tl), (left + 1, tr))
                        } else {
                            ((left + 1, tr), (left, tl))
                        };
                        stack.push((far.0 as u32, far.1));
                        (index, t_near) = near;
                        continue;
                    }
                    (Some(tl), None) => {
                        (index, t_near) = (left, tl);
                        continue;
                    }
                    (None, Some(tr)) => {
                        (index, t_near) = (left + 1, tr);
                        continue;
                    }
                    (None, None) => {}
                }
            }
        }
        let Some((i, t)) = stack.pop() else {
            return;
        };
        (index, t_near) = (i as usize, t);
    }
}
