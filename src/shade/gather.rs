//! Loads of sixteen lanes from tables, one element per lane: what the shading lanes
//! (`shade_lanes.rs`) read of their hits, rays and triangles before any arithmetic.
//!
//! [`Loops`] reads lane by lane and runs anywhere; [`x86::Avx512`] uses AVX-512 gathers. Both
//! give the same values (moved, or widened from f32 to f64, which is exact), so the kernel
//! choice cannot change a bit.
//!
//! Why gathers: lane-by-lane reads store each value to the stack alone, and the vector loads of
//! the rows then wait until those stores reach the cache (a store cannot forward to a wider
//! load), long enough to dominate the refinement (`refine_avx512`; results/performance.md); a
//! gather puts the sixteen values straight into a register.

use crate::accel::camera_rays::{WideFields, varying_field};
use crate::accel::ray::{Hit, Ray};
use crate::base::wide::{F, N, V3};
use glam::Vec3;

/// The loads the shading lanes make. Every method returns, lane by lane, exactly what the
/// plain indexing in its doc returns, and panics where that indexing would.
pub(crate) trait Gather: Copy {
    /// `items[min(k, items.len() - 1)]` for lane k, as rows (ray index, hit index).
    fn items(self, items: &[(u32, u32)]) -> ([u32; N], [u32; N]);
    /// `(hits[j].prim, hits[j].u as f64, hits[j].v as f64)` for each lane's `j`.
    fn hits(self, hits: &[Hit], j: &[u32; N]) -> ([u32; N], F, F);
    /// `(rays[i].origin, rays[i].dir)` for each lane's `i`.
    fn rays(self, rays: &[Ray], i: &[u32; N]) -> (V3, V3);
    /// `table[i]` for each lane's `i`.
    fn doubles(self, table: &[f64], i: &[u32; N]) -> F;
    /// `(rays.ray(i).origin, rays.ray(i).dir)` for each lane's `i`, from camera rays' fields:
    /// the varying three gathered, the shared three broadcast.
    #[inline(always)]
    fn camera_rays(self, rays: &WideFields, i: &[u32; N]) -> (V3, V3) {
        // A loop, not `array::map`: a closure would not get the entry point's features.
        let mut f = [F::splat(0.0); 6];
        for (k, f) in f.iter_mut().enumerate() {
            *f = match varying_field(rays.first, k) {
                Some(j) => self.doubles(rays.varying[j], i),
                None => F::splat(rays.shared[k]),
            };
        }
        let [ox, oy, oz, dx, dy, dz] = f;
        (V3::new(ox, oy, oz), V3::new(dx, dy, dz))
    }
    /// `table[f]` for each lane's `f`, as three rows (corner 0, 1, 2).
    fn triangles(self, table: &[[u32; 3]], f: &[u32; N]) -> [[u32; N]; 3];
    /// `table[i].as_dvec3()` for each lane's `i`.
    fn vec3s(self, table: &[Vec3], i: &[u32; N]) -> V3;
    /// `table[f].map(as_dvec3)` for each lane's `f`: a triangle's three corners.
    fn corners(self, table: &[[Vec3; 3]], f: &[u32; N]) -> [V3; 3];
}

/// Lane by lane, on any CPU.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Loops;

/// f32 lanes widened to f64 lanes (exact), in one loop LLVM makes `vcvtps2pd`.
#[inline(always)]
fn widen(x: &[f32; N]) -> F {
    let mut r = [0.0; N];
    for k in 0..N {
        r[k] = x[k] as f64;
    }
    F(r)
}

impl Gather for Loops {
    #[inline(always)]
    fn items(self, items: &[(u32, u32)]) -> ([u32; N], [u32; N]) {
        let (mut i, mut j) = ([0; N], [0; N]);
        for k in 0..N {
            (i[k], j[k]) = items[k.min(items.len() - 1)];
        }
        (i, j)
    }

    #[inline(always)]
    fn hits(self, hits: &[Hit], j: &[u32; N]) -> ([u32; N], F, F) {
        let mut prim = [0; N];
        let (mut u, mut v) = ([0.0f32; N], [0.0f32; N]);
        for k in 0..N {
            let h = &hits[j[k] as usize];
            (prim[k], u[k], v[k]) = (h.prim, h.u, h.v);
        }
        (prim, widen(&u), widen(&v))
    }

    #[inline(always)]
    fn rays(self, rays: &[Ray], i: &[u32; N]) -> (V3, V3) {
        let mut r = [[0.0; N]; 6];
        for k in 0..N {
            let ray = &rays[i[k] as usize];
            (r[0][k], r[1][k], r[2][k]) = (ray.origin.x, ray.origin.y, ray.origin.z);
            (r[3][k], r[4][k], r[5][k]) = (ray.dir.x, ray.dir.y, ray.dir.z);
        }
        (
            V3::new(F(r[0]), F(r[1]), F(r[2])),
            V3::new(F(r[3]), F(r[4]), F(r[5])),
        )
    }

    #[inline(always)]
    fn doubles(self, table: &[f64], i: &[u32; N]) -> F {
        let mut r = [0.0; N];
        for k in 0..N {
            r[k] = table[i[k] as usize];
        }
        F(r)
    }

    #[inline(always)]
    fn triangles(self, table: &[[u32; 3]], f: &[u32; N]) -> [[u32; N]; 3] {
        let mut c = [[0; N]; 3];
        for k in 0..N {
            let t = table[f[k] as usize];
            (c[0][k], c[1][k], c[2][k]) = (t[0], t[1], t[2]);
        }
        c
    }

    #[inline(always)]
    fn corners(self, table: &[[Vec3; 3]], f: &[u32; N]) -> [V3; 3] {
        let mut c = [[[0.0f32; N]; 3]; 3];
        for k in 0..N {
            let t = table[f[k] as usize];
            for (corner, v) in c.iter_mut().zip(t) {
                (corner[0][k], corner[1][k], corner[2][k]) = (v.x, v.y, v.z);
            }
        }
        let mut v = [V3::splat(glam::DVec3::ZERO); 3];
        for (v, c) in v.iter_mut().zip(&c) {
            *v = V3::new(widen(&c[0]), widen(&c[1]), widen(&c[2]));
        }
        v
    }

    #[inline(always)]
    fn vec3s(self, table: &[Vec3], i: &[u32; N]) -> V3 {
        // Gathered in f32 and widened a whole row at a time.
        let mut c = [[0.0f32; N]; 3];
        for k in 0..N {
            let v = table[i[k] as usize];
            (c[0][k], c[1][k], c[2][k]) = (v.x, v.y, v.z);
        }
        V3::new(widen(&c[0]), widen(&c[1]), widen(&c[2]))
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    use super::*;
    use std::arch::x86_64::*;
    use std::mem::{offset_of, size_of, transmute};

    /// AVX-512 gathers. A value of this type is the proof that the CPU has AVX-512 F and DQ:
    /// only [`Avx512::new`] makes one, and only the `#[target_feature]` entry points of
    /// `shade_lanes.rs` call it, so the methods (always inlined) compile into code with those
    /// features. A closure or a call that is not inlined would leave the intrinsics out of line.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx512(());

    impl Avx512 {
        /// # Safety
        /// The CPU has AVX-512 F and DQ, and the caller is compiled with them enabled.
        #[inline(always)]
        pub(crate) unsafe fn new() -> Avx512 {
            Avx512(())
        }
    }

    // The tables read as arrays of 32- or 64-bit words: the layouts the gathers index.
    const _: () = assert!(size_of::<(u32, u32)>() == 8);
    const _: () =
        assert!(size_of::<Hit>().is_multiple_of(4) && offset_of!(Hit, prim).is_multiple_of(4));
    const _: () =
        assert!(offset_of!(Hit, u).is_multiple_of(4) && offset_of!(Hit, v).is_multiple_of(4));
    const _: () =
        assert!(size_of::<Ray>().is_multiple_of(8) && offset_of!(Ray, origin).is_multiple_of(8));
    const _: () = assert!(offset_of!(Ray, dir).is_multiple_of(8));
    const _: () = assert!(size_of::<Vec3>() == 3 * size_of::<f32>());

    /// Lanes 0..16 as 32-bit integers.
    #[inline(always)]
    fn lane_ids() -> __m512i {
        // SAFETY (all intrinsics in this module): `Avx512` exists only inside code compiled
        // with AVX-512 F and DQ on a CPU that has them (see its doc).
        unsafe { _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15) }
    }

    #[inline(always)]
    fn load(x: &[u32; N]) -> __m512i {
        // SAFETY: `x` is 16 u32s, an unaligned 64-byte load (and see `lane_ids`).
        unsafe { _mm512_loadu_si512(x.as_ptr() as *const __m512i) }
    }

    /// `stride * x + offset` per lane, after checking every `x < len`; None when a word index
    /// could pass i32::MAX (the gathers' indices are signed 32-bit), so the caller falls back
    /// to the loops.
    #[inline(always)]
    fn word_index(x: __m512i, len: usize, stride: usize) -> Option<__m512i> {
        if len > (i32::MAX as usize) / stride - 1 {
            return None;
        }
        // SAFETY: see `lane_ids`.
        unsafe {
            let inside = _mm512_cmplt_epu32_mask(x, _mm512_set1_epi32(len as i32));
            assert!(
                inside == 0xffff,
                "shade lanes: index out of bounds of {len}"
            );
            Some(_mm512_mullo_epi32(x, _mm512_set1_epi32(stride as i32)))
        }
    }

    /// The 32-bit words `base[idx + offset]`.
    ///
    /// # Safety
    /// Every `idx + offset` is a word of the table at `base`.
    #[inline(always)]
    unsafe fn words(base: *const i32, idx: __m512i, offset: usize) -> __m512i {
        unsafe {
            let idx = _mm512_add_epi32(idx, _mm512_set1_epi32(offset as i32));
            _mm512_i32gather_epi32::<4>(idx, base)
        }
    }

    /// The f64s `base[idx + offset]` of sixteen lanes.
    ///
    /// # Safety
    /// Every `idx + offset` is an f64 of the table at `base`.
    #[inline(always)]
    unsafe fn doubles(base: *const f64, idx: __m512i, offset: usize) -> F {
        unsafe {
            let idx = _mm512_add_epi32(idx, _mm512_set1_epi32(offset as i32));
            let lo = _mm512_i32gather_pd::<8>(_mm512_castsi512_si256(idx), base);
            let hi = _mm512_i32gather_pd::<8>(_mm512_extracti64x4_epi64::<1>(idx), base);
            F(transmute::<[__m512d; 2], [f64; N]>([lo, hi]))
        }
    }

    /// Sixteen f32s widened to f64 (exact).
    #[inline(always)]
    fn widen(x: __m512) -> F {
        // SAFETY: see `lane_ids`; two vectors of 8 f64 are 16 f64.
        unsafe {
            let lo = _mm512_cvtps_pd(_mm512_castps512_ps256(x));
            let hi = _mm512_cvtps_pd(_mm512_extractf32x8_ps::<1>(x));
            F(transmute::<[__m512d; 2], [f64; N]>([lo, hi]))
        }
    }

    /// The f32s `base[idx + offset]` of sixteen lanes, widened to f64.
    ///
    /// # Safety
    /// Every `idx + offset` is an f32 of the table at `base`.
    #[inline(always)]
    unsafe fn floats(base: *const f32, idx: __m512i, offset: usize) -> F {
        unsafe {
            let idx = _mm512_add_epi32(idx, _mm512_set1_epi32(offset as i32));
            widen(_mm512_i32gather_ps::<4>(idx, base))
        }
    }

    #[inline(always)]
    fn rows(x: __m512i) -> [u32; N] {
        // SAFETY: 16 i32s are 16 u32s.
        unsafe { transmute::<__m512i, [u32; N]>(x) }
    }

    impl Gather for Avx512 {
        #[inline(always)]
        fn items(self, items: &[(u32, u32)]) -> ([u32; N], [u32; N]) {
            assert!(!items.is_empty());
            // SAFETY: see `lane_ids`.
            let k = unsafe {
                let last = _mm512_set1_epi32(items.len().min(N) as i32 - 1);
                _mm512_min_epu32(lane_ids(), last)
            };
            let Some(pairs) = word_index(k, items.len(), 2) else {
                return Loops.items(items);
            };
            // SAFETY: `word_index` checked every k < items.len(), and (u32, u32) is two
            // words (asserted above).
            unsafe {
                let base = items.as_ptr() as *const i32;
                let i = words(base, pairs, offset_of!((u32, u32), 0) / 4);
                let j = words(base, pairs, offset_of!((u32, u32), 1) / 4);
                (rows(i), rows(j))
            }
        }

        #[inline(always)]
        fn hits(self, hits: &[Hit], j: &[u32; N]) -> ([u32; N], F, F) {
            const STRIDE: usize = size_of::<Hit>() / 4;
            let Some(idx) = word_index(load(j), hits.len(), STRIDE) else {
                return Loops.hits(hits, j);
            };
            // SAFETY: `word_index` checked every j < hits.len(); the offsets name fields of
            // the hit (asserted above).
            unsafe {
                let base = hits.as_ptr() as *const i32;
                let prim = words(base, idx, offset_of!(Hit, prim) / 4);
                let u = words(base, idx, offset_of!(Hit, u) / 4);
                let v = words(base, idx, offset_of!(Hit, v) / 4);
                (
                    rows(prim),
                    widen(_mm512_castsi512_ps(u)),
                    widen(_mm512_castsi512_ps(v)),
                )
            }
        }

        #[inline(always)]
        fn rays(self, rays: &[Ray], i: &[u32; N]) -> (V3, V3) {
            const STRIDE: usize = size_of::<Ray>() / 8;
            let Some(idx) = word_index(load(i), rays.len(), STRIDE) else {
                return Loops.rays(rays, i);
            };
            // SAFETY: `word_index` checked every i < rays.len(); a `Ray` is f64s (its size is
            // a multiple of 8) and `DVec3` is `#[repr(C)] { x, y, z: f64 }`.
            unsafe {
                let base = rays.as_ptr() as *const f64;
                let (o, d) = (offset_of!(Ray, origin) / 8, offset_of!(Ray, dir) / 8);
                (
                    V3::new(
                        doubles(base, idx, o),
                        doubles(base, idx, o + 1),
                        doubles(base, idx, o + 2),
                    ),
                    V3::new(
                        doubles(base, idx, d),
                        doubles(base, idx, d + 1),
                        doubles(base, idx, d + 2),
                    ),
                )
            }
        }

        #[inline(always)]
        fn doubles(self, table: &[f64], i: &[u32; N]) -> F {
            let Some(idx) = word_index(load(i), table.len(), 1) else {
                return Loops.doubles(table, i);
            };
            // SAFETY: `word_index` checked every i < table.len().
            unsafe { doubles(table.as_ptr(), idx, 0) }
        }

        #[inline(always)]
        fn triangles(self, table: &[[u32; 3]], f: &[u32; N]) -> [[u32; N]; 3] {
            let Some(idx) = word_index(load(f), table.len(), 3) else {
                return Loops.triangles(table, f);
            };
            // SAFETY: `word_index` checked every f < table.len(); `[u32; 3]` is three words.
            unsafe {
                let base = table.as_ptr() as *const i32;
                [
                    rows(words(base, idx, 0)),
                    rows(words(base, idx, 1)),
                    rows(words(base, idx, 2)),
                ]
            }
        }

        #[inline(always)]
        fn corners(self, table: &[[Vec3; 3]], f: &[u32; N]) -> [V3; 3] {
            let Some(idx) = word_index(load(f), table.len(), 9) else {
                return Loops.corners(table, f);
            };
            // SAFETY: `word_index` checked every f < table.len(); `[Vec3; 3]` is nine f32
            // (`Vec3` is `#[repr(C)] { x, y, z: f32 }`, size asserted above).
            unsafe {
                let base = table.as_ptr() as *const f32;
                // No closure: it would not get this function's features.
                let mut c = [V3::splat(glam::DVec3::ZERO); 3];
                for (k, c) in c.iter_mut().enumerate() {
                    *c = V3::new(
                        floats(base, idx, 3 * k),
                        floats(base, idx, 3 * k + 1),
                        floats(base, idx, 3 * k + 2),
                    );
                }
                c
            }
        }

        #[inline(always)]
        fn vec3s(self, table: &[Vec3], i: &[u32; N]) -> V3 {
            let Some(idx) = word_index(load(i), table.len(), 3) else {
                return Loops.vec3s(table, i);
            };
            // SAFETY: `word_index` checked every i < table.len(); `Vec3` is
            // `#[repr(C)] { x, y, z: f32 }` (size asserted above).
            unsafe {
                let base = table.as_ptr() as *const f32;
                V3::new(
                    floats(base, idx, 0),
                    floats(base, idx, 1),
                    floats(base, idx, 2),
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::sampler::uniform_stream;
    use glam::DVec3;

    fn bits(v: &V3) -> Vec<u64> {
        [v.x, v.y, v.z]
            .iter()
            .flat_map(|f| f.0.map(f64::to_bits))
            .collect()
    }

    /// Every method of `g` returns what the loops return, on random tables and indices.
    fn same_as_loops(g: impl Gather) {
        let mut u = uniform_stream(7);
        let mut index = |n: usize| [0; N].map(|_| (u() * n as f64) as u32);
        let vec3s: Vec<Vec3> = (0..1000)
            .map(|k| Vec3::new(k as f32 * 0.37, -(k as f32) / 3.0, 1e-40 * k as f32))
            .collect();
        let tris: Vec<[u32; 3]> = (0..500).map(|k| [k, 2 * k + 1, 3 * k + 2]).collect();
        let corners: Vec<[Vec3; 3]> = tris
            .iter()
            .map(|t| t.map(|i| vec3s[i as usize % vec3s.len()]))
            .collect();
        let hits: Vec<Hit> = (0..300)
            .map(|k| Hit {
                t: k as f64,
                prim: 7 * k,
                u: k as f32 / 300.0,
                v: 1.0 - k as f32 / 7.0,
            })
            .collect();
        let rays: Vec<Ray> = (0..200)
            .map(|k| {
                let k = k as f64;
                Ray::new(
                    DVec3::new(k, -k, 0.1 * k),
                    DVec3::new(1.0 / (k + 1.0), k, -3.0),
                )
            })
            .collect();
        for len in 1..=N + 3 {
            let items: Vec<(u32, u32)> = (0..len as u32).map(|k| (3 * k, 5 * k + 1)).collect();
            assert_eq!(g.items(&items), Loops.items(&items), "{len} items");
        }
        for _ in 0..50 {
            let (j, i, f, v) = (index(300), index(200), index(500), index(1000));
            let (p, u, w) = g.hits(&hits, &j);
            let (lp, lu, lw) = Loops.hits(&hits, &j);
            assert_eq!((p, u.0.map(f64::to_bits)), (lp, lu.0.map(f64::to_bits)));
            assert_eq!(w.0.map(f64::to_bits), lw.0.map(f64::to_bits));
            let ((o, d), (lo, ld)) = (g.rays(&rays, &i), Loops.rays(&rays, &i));
            assert_eq!((bits(&o), bits(&d)), (bits(&lo), bits(&ld)));
            assert_eq!(g.triangles(&tris, &f), Loops.triangles(&tris, &f));
            assert_eq!(bits(&g.vec3s(&vec3s, &v)), bits(&Loops.vec3s(&vec3s, &v)));
            let (c, lc) = (g.corners(&corners, &f), Loops.corners(&corners, &f));
            for (c, lc) in c.iter().zip(&lc) {
                assert_eq!(bits(c), bits(lc));
            }
        }
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx512_gathers_load_what_the_loops_load() {
        #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
        fn run() {
            // SAFETY: compiled with the features, and the caller checked the CPU.
            same_as_loops(unsafe { x86::Avx512::new() });
        }
        use crate::base::isa::{Isa, exercised};
        if exercised("gather AVX-512 loads", &[Isa::Avx512]) == [Isa::Avx512] {
            // SAFETY: the CPU has AVX-512 F, DQ and VL.
            unsafe { run() };
        }
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn an_avx512_gather_past_the_table_panics() {
        #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
        fn run() {
            // SAFETY: as above.
            let g = unsafe { x86::Avx512::new() };
            let mut i = [0; N];
            i[9] = 4;
            g.vec3s(&[Vec3::ONE; 4], &i);
        }
        use crate::base::isa::{Isa, exercised};
        // On a CPU without AVX-512 the test is reported as skipped (by `exercised`), not passed
        // by a panic of its own.
        if exercised("gather AVX-512 bounds", &[Isa::Avx512]) == [Isa::Avx512] {
            // SAFETY: as above.
            let outcome = std::panic::catch_unwind(|| unsafe { run() });
            assert!(outcome.is_err(), "an index past the table must panic");
        }
    }
}
