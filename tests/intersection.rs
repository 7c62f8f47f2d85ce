//! Intersection as a specification: the accelerator against brute force, watertightness, the
//! numerically hard cases of notes/hard-cases.md (A1-A5) and notes/obvhs.md, analytic shapes,
//! and batch/single determinism.
//!
//! Every random input comes from a seeded splitmix64 stream written here, so each run tests the
//! same rays.

use std::collections::HashMap;

use glam::{DVec3, Vec3};
use refshade::accel::analytic::{AnalyticKind, AnalyticShape};
use refshade::accel::bvh::BuildQuality;
use refshade::accel::geometry::Geometry;
use refshade::accel::ray::{Hit, HitKey, NO_PRIM, Ray};
use refshade::accel::traversal::Traversal;
use refshade::accel::triangle::{self, TriRay};
use refshade::base::transform::Transform;

// ---------------------------------------------------------------------------------------------
// Helpers

/// splitmix64 (Steele, Lea & Flood 2014): a tiny, well-mixed, seedable stream.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        let z = refshade::sample::sampler::hash64(self.0);
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z
    }

    /// Uniform in [0, 1).
    fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    fn dvec3(&mut self, lo: f64, hi: f64) -> DVec3 {
        DVec3::new(self.range(lo, hi), self.range(lo, hi), self.range(lo, hi))
    }

    fn vec3(&mut self, lo: f64, hi: f64) -> Vec3 {
        self.dvec3(lo, hi).as_vec3()
    }

    /// Uniform on the unit sphere.
    fn dir(&mut self) -> DVec3 {
        loop {
            let v = self.dvec3(-1.0, 1.0);
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
}

/// Every triangle hit along `ray` as (t, original id, u, v), by the same f32 watertight test
/// the BVH uses, over every non-degenerate triangle, sorted by (t, id).
fn brute_all(tris: &[[Vec3; 3]], ray: &Ray) -> Vec<Hit> {
    let Some(q) = TriRay::from_ray(ray) else {
        return vec![];
    };
    let mut hits: Vec<Hit> = tris
        .iter()
        .enumerate()
        .filter(|(_, tri)| !triangle::is_degenerate(tri))
        .filter_map(|(id, tri)| {
            triangle::intersect(&q, tri).map(|h| Hit {
                t: f64::from(h.t),
                prim: id as u32,
                u: h.u,
                v: h.v,
            })
        })
        .collect();
    hits.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.prim.cmp(&b.prim)));
    hits
}

/// The first hit of a sorted list that comes after `after` with t <= t_max.
fn first_after(hits: &[Hit], ray: &Ray, after: HitKey) -> Hit {
    hits.iter()
        .copied()
        .find(|h| h.t <= ray.t_max && after.precedes(h.t, h.prim))
        .unwrap_or(Hit::MISS)
}

fn same_hit(a: &Hit, b: &Hit) -> bool {
    a.prim == b.prim && a.t.to_bits() == b.t.to_bits() && a.u == b.u && a.v == b.v
}

/// A random soup: regular, tiny, sliver, duplicated (exact ties), re-wound and degenerate
/// triangles in [-11, 11]^3.
fn soup(rng: &mut Rng) -> Vec<[Vec3; 3]> {
    let mut tris = Vec::new();
    for _ in 0..2000 {
        let c = rng.dvec3(-10.0, 10.0);
        let size = 10f64.powf(rng.range(-1.0, 0.3));
        tris.push([(); 3].map(|_| (c + rng.dvec3(-1.0, 1.0) * size).as_vec3()));
    }
    for _ in 0..400 {
        let c = rng.dvec3(-10.0, 10.0);
        let size = 10f64.powf(rng.range(-4.0, -3.0));
        tris.push([(); 3].map(|_| (c + rng.dvec3(-1.0, 1.0) * size).as_vec3()));
    }
    for _ in 0..400 {
        // Slivers: the third corner within 1e-5 of the segment between the other two.
        let a = rng.dvec3(-10.0, 10.0);
        let b = a + rng.dvec3(-2.0, 2.0);
        let m = a.lerp(b, rng.f64()) + rng.dvec3(-1e-5, 1e-5);
        tris.push([a.as_vec3(), b.as_vec3(), m.as_vec3()]);
    }
    for _ in 0..100 {
        let t = tris[rng.below(tris.len())];
        tris.push(t);
    }
    for _ in 0..50 {
        let [a, b, c] = tris[rng.below(tris.len())];
        tris.push([a, c, b]);
    }
    for _ in 0..50 {
        let a = rng.vec3(-10.0, 10.0);
        let b = rng.vec3(-10.0, 10.0);
        tris.push([a, b, a]);
    }
    tris
}

/// A random query ray into the soup, and an after key: mostly aimed at triangle interiors,
/// some at corners, some axis-aligned (zero direction components), some random; directions
/// of random length; half with a finite t_max.
fn soup_ray(rng: &mut Rng, tris: &[[Vec3; 3]]) -> Ray {
    let o = rng.dvec3(-15.0, 15.0);
    let tri = tris[rng.below(tris.len())].map(|p| p.as_dvec3());
    let kind = rng.below(10);
    let mut dir = match kind {
        0..=5 => {
            let (a, b) = (rng.f64(), rng.f64());
            let (a, b) = if a + b > 1.0 {
                (1.0 - a, 1.0 - b)
            } else {
                (a, b)
            };
            tri[0] + (tri[1] - tri[0]) * a + (tri[2] - tri[0]) * b - o
        }
        6 => tri[rng.below(3)] - o,
        7 => {
            let mut d = DVec3::ZERO;
            d[rng.below(3)] = if rng.f64() < 0.5 { -1.0 } else { 1.0 };
            d
        }
        _ => rng.dir(),
    };
    dir *= 10f64.powf(rng.range(-1.0, 1.0));
    let mut ray = Ray::new(o, dir);
    if rng.f64() < 0.5 {
        ray.t_max = rng.range(0.0, 2.0) * 30.0 / dir.length();
    }
    ray
}

// ---------------------------------------------------------------------------------------------
// The accelerator equals brute force

#[test]
fn closest_hit_and_occlusion_equal_brute_force_for_every_preset() {
    const RAYS: usize = 100_000;
    let mut rng = Rng(0x5eed_0001);
    let tris = soup(&mut rng);
    let mut cases = Vec::with_capacity(RAYS);
    let mut non_start = 0;
    for _ in 0..RAYS {
        let ray = soup_ray(&mut rng, &tris);
        let all = brute_all(&tris, &ray);
        // A quarter of the queries start after a key: an existing hit (exact ties), or a
        // random t with a random id.
        let after = match rng.below(8) {
            0 if !all.is_empty() => all[rng.below(all.len())].key(),
            1 => HitKey {
                t: rng.range(0.0, 2.0),
                prim: if rng.f64() < 0.5 {
                    rng.below(tris.len()) as u32
                } else {
                    NO_PRIM
                },
            },
            _ => HitKey::START,
        };
        non_start += usize::from(after != HitKey::START);
        let want = first_after(&all, &ray, after);
        cases.push((ray, after, want));
    }
    let hits = cases.iter().filter(|c| c.2.is_hit()).count();
    println!(
        "{} triangles, {RAYS} rays, {hits} hit, {non_start} after non-START keys",
        tris.len()
    );
    assert!(hits > RAYS / 3 && non_start > RAYS / 10);

    for quality in BuildQuality::ALL {
        let geometry = Geometry::new(&tris, vec![], quality).unwrap();
        let stats = geometry.bvh().stats();
        println!("{quality:?}: {stats:?}");
        let mut wrong = 0;
        for (ray, after, want) in &cases {
            let got = geometry.intersect(ray, *after);
            let occluded = geometry.occluded(ray, *after);
            if !same_hit(&got, want) || occluded != want.is_hit() {
                if wrong < 5 {
                    eprintln!("{quality:?} {ray:?} after {after:?}: got {got:?}, want {want:?}");
                }
                wrong += 1;
            }
        }
        assert_eq!(wrong, 0, "{quality:?}: {wrong} of {RAYS} rays differ");
    }
}

#[test]
fn stepping_through_hits_gives_the_sorted_brute_force_sequence() {
    const RAYS: usize = 3_000;
    let mut rng = Rng(0x5eed_0002);
    let tris = soup(&mut rng);
    let rays: Vec<Ray> = (0..RAYS)
        .map(|_| Ray {
            t_max: f64::INFINITY,
            ..soup_ray(&mut rng, &tris)
        })
        .collect();
    let wanted: Vec<Vec<Hit>> = rays.iter().map(|r| brute_all(&tris, r)).collect();
    let total: usize = wanted.iter().map(Vec::len).sum();
    let ties = wanted
        .iter()
        .flat_map(|w| w.windows(2))
        .filter(|w| w[0].t == w[1].t)
        .count();
    println!("{RAYS} rays, {total} hits, {ties} equal-t neighbours");
    assert!(total > RAYS && ties > 0);
    for quality in BuildQuality::ALL {
        let geometry = Geometry::new(&tris, vec![], quality).unwrap();
        for (ray, want) in rays.iter().zip(&wanted) {
            let mut got = vec![];
            let mut key = HitKey::START;
            loop {
                let h = geometry.intersect(ray, key);
                if !h.is_hit() {
                    break;
                }
                got.push(h);
                key = h.key();
                assert!(got.len() <= want.len(), "{quality:?}: too many hits");
            }
            assert!(
                got.len() == want.len() && got.iter().zip(want).all(|(a, b)| same_hit(a, b)),
                "{quality:?} {ray:?}: {got:?} vs {want:?}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Watertightness (hard-cases A2)

/// An octahedron subdivided `levels` times with shared midpoints, projected onto the unit
/// sphere in f64, then scaled and translated as hard-cases A2 and cast to f32 once per vertex,
/// so neighbouring triangles share bit-identical corners.
fn closed_sphere(levels: usize, scale: f64, centre: DVec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut v = vec![
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
        DVec3::Z,
        -DVec3::Z,
    ];
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, v: &mut Vec<DVec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                v.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = midpoint(a, b, &mut v);
            let bc = midpoint(b, c, &mut v);
            let ca = midpoint(c, a, &mut v);
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        faces = next;
    }
    let positions = v.iter().map(|p| (*p * scale + centre).as_vec3()).collect();
    (positions, faces)
}

#[test]
fn closed_mesh_is_watertight_for_rays_at_vertices_and_edges() {
    // hard-cases A2's translation, digit for digit (not an approximation of e or sqrt 2).
    #[allow(clippy::approx_constant)]
    const CENTRE: DVec3 = DVec3::new(0.3141, -2.718, 1.414);
    const SCALE: f64 = 7.3;
    // Points along each edge: lerp s = i/16, i = 1..15 (the midpoint is i = 8).
    const EDGE_POINTS: usize = 15;
    let (positions, faces) = closed_sphere(4, SCALE, CENTRE);
    let tris: Vec<[Vec3; 3]> = faces
        .iter()
        .map(|f| f.map(|i| positions[i as usize]))
        .collect();
    let mut edges: Vec<(u32, u32)> = faces
        .iter()
        .flat_map(|&[a, b, c]| [(a, b), (b, c), (c, a)])
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    let mut targets: Vec<DVec3> = positions.iter().map(|p| p.as_dvec3()).collect();
    for &(a, b) in &edges {
        let (pa, pb) = (
            positions[a as usize].as_dvec3(),
            positions[b as usize].as_dvec3(),
        );
        targets.extend((1..=EDGE_POINTS).map(|i| pa.lerp(pb, i as f64 / 16.0)));
    }
    let origins = [
        CENTRE + DVec3::new(0.01, -0.02, 0.015),
        CENTRE + DVec3::new(1.3, 0.7, -2.1),
        CENTRE + DVec3::new(-3.0, 2.5, 1.0),
    ];
    let geometry = Geometry::new(&tris, vec![], BuildQuality::Medium).unwrap();
    let (mut rays, mut misses, mut brute_misses, mut occlusion_misses) = (0, 0, 0, 0);
    let mut different = 0;
    for o in origins {
        for &target in &targets {
            let ray = Ray::new(o, target - o);
            rays += 1;
            let hit = geometry.intersect(&ray, HitKey::START);
            misses += usize::from(!hit.is_hit());
            occlusion_misses += usize::from(!geometry.occluded(&ray, HitKey::START));
            let want = first_after(&brute_all(&tris, &ray), &ray, HitKey::START);
            brute_misses += usize::from(!want.is_hit());
            different += usize::from(!same_hit(&hit, &want));
        }
    }
    println!(
        "{} triangles, {} vertices, {} edges: {rays} rays, {misses} BVH misses, \
         {occlusion_misses} occlusion misses, {brute_misses} brute-force misses",
        tris.len(),
        positions.len(),
        edges.len()
    );
    assert!(rays >= 100_000);
    assert_eq!((misses, occlusion_misses, brute_misses), (0, 0, 0));
    assert_eq!(different, 0);
}

// ---------------------------------------------------------------------------------------------
// Hard cases

/// f32 rounding of the scaled inputs and of the test's ~10 operations: well under 1e-6
/// relative for these well-conditioned, axis-aligned configurations.
const F32_REL_TOL: f64 = 1e-6;

fn one_triangle(tri: [Vec3; 3]) -> Geometry {
    Geometry::new(&[tri], vec![], BuildQuality::Medium).unwrap()
}

#[test]
fn a1_tiny_triangle_is_hit_at_any_scale() {
    // p0 = 0, p1 = (s,0,0), p2 = (0,s,0), s = 2e-4; o = (s/3, s/3, -1), d = +z: hit at t = 1
    // with weights 1/3 each. Scaled by 10^k: same weights, t = 10^k.
    const S: f64 = 2e-4;
    for k in -6..=6 {
        let scale = 10f64.powi(k);
        let tri = [
            DVec3::ZERO,
            DVec3::new(S, 0.0, 0.0),
            DVec3::new(0.0, S, 0.0),
        ]
        .map(|p| (p * scale).as_vec3());
        let o = DVec3::new(S / 3.0, S / 3.0, -1.0) * scale;
        let hit = one_triangle(tri).intersect(&Ray::new(o, DVec3::Z), HitKey::START);
        assert!(hit.is_hit(), "scale 1e{k}: miss");
        assert!(
            (hit.t / scale - 1.0).abs() < F32_REL_TOL,
            "1e{k}: t = {}",
            hit.t
        );
        for w in [hit.u, hit.v] {
            assert!(
                (f64::from(w) * 3.0 - 1.0).abs() < F32_REL_TOL,
                "1e{k}: {hit:?}"
            );
        }
    }
}

#[test]
fn a3_rays_at_the_corners_of_a_flat_triangle_are_not_culled() {
    // The A3 triangle (flat in z) among other triangles of the same plane, so it sits in a
    // tree of flat boxes; rays from random origins at its corners and along edge p0-p2.
    let a3 = [
        Vec3::new(0.1, 0.2, 0.3),
        Vec3::new(1.7, 0.25, 0.3),
        Vec3::new(0.15, 1.9, 0.3),
    ];
    let mut rng = Rng(0x5eed_00a3);
    let mut tris = vec![a3];
    for _ in 0..200 {
        let c = rng.dvec3(-3.0, 4.0);
        tris.push([(); 3].map(|_| {
            let p = c + rng.dvec3(-0.3, 0.3);
            Vec3::new(p.x as f32, p.y as f32, 0.3)
        }));
    }
    let geometry = Geometry::new(&tris, vec![], BuildQuality::Medium).unwrap();
    let (mut tested, mut culled) = (0, 0);
    for i in 0..200_000 {
        let o = DVec3::new(
            rng.range(-1.0, 3.0),
            rng.range(-1.0, 3.0),
            rng.range(1.3, 2.3),
        );
        let target = match i % 4 {
            k @ 0..=2 => a3[k].as_dvec3(),
            _ => a3[0].as_dvec3().lerp(a3[2].as_dvec3(), rng.f64()),
        };
        let ray = Ray::new(o, target - o);
        let want = first_after(&brute_all(&tris, &ray), &ray, HitKey::START);
        if want.is_hit() {
            tested += 1;
            let got = geometry.intersect(&ray, HitKey::START);
            culled += usize::from(!same_hit(&got, &want));
        }
    }
    println!("A3: {tested} rays hit by brute force, {culled} differ through the BVH");
    assert!(tested > 50_000);
    assert_eq!(culled, 0);
}

/// The unit cube [0,1]^3 as 12 triangles.
fn unit_cube() -> Vec<[Vec3; 3]> {
    let corner = |i: u32| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, (i >> 2) as f32);
    let quads = [
        [0, 2, 6, 4],
        [1, 5, 7, 3],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 1, 3, 2],
        [4, 6, 7, 5],
    ];
    quads
        .iter()
        .flat_map(|&[a, b, c, d]| {
            [
                [corner(a), corner(b), corner(c)],
                [corner(a), corner(c), corner(d)],
            ]
        })
        .collect()
}

#[test]
fn a4_axis_aligned_rays_in_box_face_planes_hit() {
    let cube = unit_cube();
    let geometry = Geometry::new(&cube, vec![], BuildQuality::Medium).unwrap();
    let z = DVec3::new(0.0, 0.0, 1.0);
    let cases = [
        (DVec3::new(0.0, 0.5, -1.0), z),
        (DVec3::new(1.0, 0.5, -1.0), z),
        (DVec3::new(0.0, 0.0, -1.0), z),
        (DVec3::new(-0.0, 0.5, -1.0), DVec3::new(-0.0, 0.0, 1.0)),
        (DVec3::new(0.5, 0.5, -1.0), z),
    ];
    for (o, d) in cases {
        let hit = geometry.intersect(&Ray::new(o, d), HitKey::START);
        assert!(
            hit.is_hit() && (1.0..=2.0).contains(&hit.t),
            "{o} {d}: {hit:?}"
        );
    }
    // Property: a ray lying in a face plane and crossing the face's interior hits the cube
    // (at the edges of the neighbouring faces), through the BVH as by brute force.
    let mut rng = Rng(0x5eed_00a4);
    let mut rays = 0;
    for axis in 0..3 {
        for side in [0.0, 1.0] {
            for _ in 0..1000 {
                let mut target = DVec3::new(rng.f64(), rng.f64(), rng.f64());
                target[axis] = side;
                let mut o = target + rng.dir() * 3.0;
                o[axis] = side;
                let ray = Ray::new(o, target - o);
                assert_eq!(ray.dir[axis], 0.0);
                let hit = geometry.intersect(&ray, HitKey::START);
                let want = first_after(&brute_all(&cube, &ray), &ray, HitKey::START);
                assert!(want.is_hit(), "{ray:?}: brute force missed");
                assert!(same_hit(&hit, &want), "{ray:?}: {hit:?} vs {want:?}");
                rays += 1;
            }
        }
    }
    assert_eq!(rays, 6000);
}

#[test]
fn safe_inverse_probe_hits_at_t_10() {
    // notes/obvhs.md: d = (0,0,-1), 1e-6 inside the node's x slab, triangle at t = 10. The
    // triangle has a vertical right edge at x = 0.1 and small coordinates, so its padded box
    // ends 2e-7 beyond that edge and the origin is inside the triangle.
    let geometry = one_triangle([
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(0.1, 0.0, 0.0),
        Vec3::new(0.1, 0.1, 0.0),
    ]);
    let root = *geometry.bvh().nodes()[0].aabb();
    let ox = root.max.x - 1e-6;
    assert!(ox < 0.1);
    let o = Vec3::new(ox, 0.01, 10.0);
    let d = Vec3::new(0.0, 0.0, -1.0);
    let hit = geometry.intersect(&Ray::new(o.as_dvec3(), d.as_dvec3()), HitKey::START);
    assert!(
        hit.is_hit() && (hit.t / 10.0 - 1.0).abs() < F32_REL_TOL,
        "{hit:?}"
    );
    // obvhs' own ray (safe_inverse: 1/d_x = 1/EPSILON) misses this box, so the probe bites.
    let obvhs_ray = obvhs::ray::Ray::new_inf(o.into(), d.into());
    assert_eq!(root.intersect_ray(&obvhs_ray), f32::INFINITY);
}

#[test]
fn a_surface_1e_6_in_front_of_the_origin_is_found() {
    // CWBVH clamps node entry to 1e-4 (notes/obvhs.md); this BVH must not.
    let near = [
        Vec3::new(-1.0, -1.0, -1e-6),
        Vec3::new(1.0, -1.0, -1e-6),
        Vec3::new(0.0, 1.0, -1e-6),
    ];
    let far = near.map(|p| p + Vec3::new(5.0, 0.0, -3.0));
    let geometry = Geometry::new(&[far, near], vec![], BuildQuality::Medium).unwrap();
    let ray = Ray::new(DVec3::ZERO, DVec3::new(0.0, 0.0, -1.0));
    let hit = geometry.intersect(&ray, HitKey::START);
    assert_eq!(hit.prim, 1);
    assert!((hit.t / 1e-6 - 1.0).abs() < F32_REL_TOL, "{hit:?}");
    assert!(geometry.occluded(&Ray { t_max: 2e-6, ..ray }, HitKey::START));
}

#[test]
fn a_deep_bvh_never_loses_hits() {
    // 10,000 nested triangles around the origin, each 1.001 times larger than the last and
    // randomly turned: every box contains all smaller ones, so the best SAH merge is always
    // "everything so far + the next one" and the tree is a chain. Plus 90,000 ordinary
    // triangles far away. The depth exceeds obvhs' default 96-entry stack (and the CWBVH's 32).
    const NESTED: usize = 10_000;
    const RATIO: f64 = 1.001;
    const BULK: usize = 90_000;
    let mut rng = Rng(0x5eed_deef);
    let mut tris = Vec::with_capacity(NESTED + BULK);
    for k in 0..NESTED {
        let size = RATIO.powi(k as i32);
        let turn = rng.range(0.0, std::f64::consts::TAU);
        tris.push([0.0, 1.0, 2.0].map(|j: f64| {
            let a = turn + j * std::f64::consts::TAU / 3.0;
            (DVec3::new(a.cos(), a.sin(), rng.range(-0.5, 0.5)) * size).as_vec3()
        }));
    }
    let far = DVec3::new(10.0 * RATIO.powi(NESTED as i32), 0.0, 0.0);
    for _ in 0..BULK {
        let p = far + rng.dvec3(0.0, 1000.0);
        tris.push([(); 3].map(|_| (p + rng.dvec3(-2.0, 2.0)).as_vec3()));
    }
    let geometry = Geometry::new(&tris, vec![], BuildQuality::Medium).unwrap();
    let depth = geometry.bvh().stats().depth;
    println!("deep BVH: {:?}", geometry.bvh().stats());
    assert!(
        depth > 96,
        "depth {depth}: the scene no longer builds a deep tree"
    );
    let (mut wrong, mut hits) = (0, 0);
    for i in 0..1000 {
        // Nine in ten rays aim into the chain, at the centroid of a random nested triangle.
        let tri = if i % 10 == 0 {
            tris[NESTED + rng.below(BULK)]
        } else {
            tris[rng.below(NESTED)]
        }
        .map(|p| p.as_dvec3());
        let target = (tri[0] + tri[1] + tri[2]) / 3.0;
        let o = target + rng.dir() * (tri[1] - tri[0]).length() * 2.0;
        let ray = Ray::new(o, target - o);
        let want = first_after(&brute_all(&tris, &ray), &ray, HitKey::START);
        // A grazing ray can miss its target once rounded to f32; brute force decides.
        hits += usize::from(want.is_hit());
        let got = geometry.intersect(&ray, HitKey::START);
        wrong += usize::from(!same_hit(&got, &want));
        wrong += usize::from(geometry.occluded(&ray, HitKey::START) != want.is_hit());
    }
    assert!(hits > 900, "{hits}");
    assert_eq!(wrong, 0);
}

#[test]
fn empty_geometry_misses_everything() {
    let geometry = Geometry::new(&[], vec![], BuildQuality::Medium).unwrap();
    assert_eq!(geometry.primitive_count(), 0);
    let mut rng = Rng(7);
    let rays: Vec<Ray> = (0..100)
        .map(|_| Ray::new(rng.dvec3(-1.0, 1.0), rng.dir()))
        .collect();
    let after = vec![HitKey::START; rays.len()];
    let mut hits = vec![Hit::MISS; rays.len()];
    let mut occluded = vec![true; rays.len()];
    geometry.intersect_batch(Traversal::Auto, &rays, &after, &mut hits);
    geometry.occluded_batch(Traversal::Auto, &rays, &after, &mut occluded);
    for (i, ray) in rays.iter().enumerate() {
        assert_eq!(geometry.intersect(ray, HitKey::START), Hit::MISS);
        assert!(!geometry.occluded(ray, HitKey::START));
        assert_eq!(hits[i], Hit::MISS);
        assert!(!occluded[i]);
    }
}

// ---------------------------------------------------------------------------------------------
// Analytic shapes

/// f64 rounding of a few matrix products and a square root on unit-sized values.
const F64_TOL: f64 = 1e-12;

fn sphere(to_world: Transform) -> AnalyticShape {
    AnalyticShape::new(AnalyticKind::Sphere, to_world)
}

#[test]
fn sphere_hits_match_the_closed_form() {
    let s = sphere(Transform::IDENTITY);
    let mut rng = Rng(0x5eed_5fe1);
    let mut hits = 0;
    for _ in 0..10_000 {
        let o = rng.dir() * rng.range(1.5, 10.0);
        let d = (rng.dir() * 0.9 - o).normalize() * rng.range(0.5, 2.0);
        // |o + t d|^2 = 1: a t^2 + b t + c = 0 with the textbook formula.
        let (a, b, c) = (d.dot(d), 2.0 * o.dot(d), o.dot(o) - 1.0);
        let disc = b * b - 4.0 * a * c;
        let got = s.intersect(&Ray::new(o, d), 0, HitKey::START);
        if disc > 1e-6 {
            let want = (-b - disc.sqrt()) / (2.0 * a);
            let t = got.expect("closed form hits");
            assert!((t - want).abs() <= F64_TOL * want.max(1.0), "{t} vs {want}");
            hits += 1;
        } else if disc < -1e-6 {
            assert_eq!(got, None);
        }
    }
    assert!(hits > 5000);
}

#[test]
fn a_ray_from_inside_the_sphere_hits_the_far_side() {
    let s = sphere(Transform::IDENTITY);
    let mut rng = Rng(0x5eed_1451);
    for _ in 0..1000 {
        let o = rng.dir() * rng.range(0.0, 0.99);
        let d = rng.dir() * rng.range(0.1, 3.0);
        let ray = Ray::new(o, d);
        let t = s
            .intersect(&ray, 0, HitKey::START)
            .expect("inside rays hit");
        assert!(t > 0.0);
        assert!((ray.at(t).length() - 1.0).abs() < F64_TOL);
        // Only one root is ahead: the sphere is crossed once.
        assert_eq!(s.intersect(&ray, 0, HitKey { t, prim: 0 }), None);
    }
}

#[test]
fn grazing_rays_give_no_nan() {
    let shapes = [
        sphere(Transform::IDENTITY),
        sphere(Transform::from_srt(
            DVec3::new(2.0, 0.5, 1.3),
            DVec3::new(1.0, 2.0, 3.0),
            37.0,
            DVec3::new(1.0, -2.0, 3.0),
        )),
    ];
    for (i, s) in shapes.iter().enumerate() {
        for k in -50i32..=50 {
            // Object-space rays along x at height y = 1 + k * 1e-9: tangent at k = 0, a chord
            // of half-length ~sqrt(2e-9 |k|) below, a miss above.
            let y = 1.0 + f64::from(k) * 1e-9;
            let o = s.to_world.point(DVec3::new(-5.0, y, 0.0));
            let d = s.to_world.vector(DVec3::X);
            let ray = Ray::new(o, d);
            let mut key = HitKey::START;
            let mut hits = 0;
            while let Some(t) = s.intersect(&ray, 0, key) {
                assert!(t.is_finite() && t >= 0.0, "shape {i} k {k}: t = {t}");
                let surf = s.surface(&ray, t);
                assert!(surf.p.is_finite() && surf.n.is_finite() && surf.uv.is_finite());
                assert!((surf.n.length() - 1.0).abs() < F64_TOL);
                key = HitKey { t, prim: 0 };
                hits += 1;
            }
            // The transformed rays carry ~1e-16 of rounding, far below the 1e-9 steps.
            match k {
                ..0 => assert_eq!(hits, 2, "shape {i} k {k}"),
                0 if i == 0 => assert_eq!(hits, 1, "the exact tangent touches once"),
                1.. => assert_eq!(hits, 0, "shape {i} k {k}"),
                _ => {}
            }
        }
    }
    let ray = Ray::new(DVec3::new(-5.0, 1.0, 0.0), DVec3::X);
    assert_eq!(shapes[0].intersect(&ray, 0, HitKey::START), Some(5.0));
}

/// o + t d against the reprojected point: the error of t (a few f64 ulps) times |d| <= ~40,
/// plus the transform's rounding, on a scene of size ~10.
const REPROJECTION_TOL: f64 = 1e-9;

#[test]
fn transformed_sphere_hits_lie_on_the_ellipsoid_with_perpendicular_normals() {
    let s = sphere(Transform::from_srt(
        DVec3::new(2.0, 0.5, 1.3),
        DVec3::new(1.0, 2.0, 3.0),
        37.0,
        DVec3::new(1.0, -2.0, 3.0),
    ));
    let centre = s.to_world.point(DVec3::ZERO);
    let mut rng = Rng(0x5eed_e111);
    let mut hits = 0;
    for _ in 0..10_000 {
        let o = centre + rng.dir() * rng.range(3.0, 8.0);
        let target = s.to_world.point(rng.dir() * 0.9);
        let ray = Ray::new(o, (target - o) * rng.range(0.2, 5.0));
        let t = s.intersect(&ray, 0, HitKey::START).expect("aimed inside");
        hits += 1;
        let surf = s.surface(&ray, t);
        let p_obj = s.to_world.inv_point(surf.p);
        assert!((p_obj.length() - 1.0).abs() < F64_TOL, "{}", p_obj.length());
        // Tangent plane: the object-space tangents at p_obj, mapped as vectors.
        let (t1, t2) = p_obj.normalize().any_orthonormal_pair();
        for tangent in [s.to_world.vector(t1), s.to_world.vector(t2)] {
            assert!(surf.n.dot(tangent.normalize()).abs() < F64_TOL);
        }
        assert!((surf.n.length() - 1.0).abs() < F64_TOL);
        assert!(surf.n.dot(surf.p - centre) > 0.0, "outward");
        // The unprojected point agrees with the reprojected one.
        assert!((ray.at(t) - surf.p).length() < REPROJECTION_TOL);
    }
    assert_eq!(hits, 10_000);
}

#[test]
fn plane_and_disk_hits_and_the_disk_rim() {
    let t = Transform::from_srt(
        DVec3::new(3.0, 1.0, 2.0),
        DVec3::new(1.0, 0.0, 1.0),
        30.0,
        DVec3::new(0.5, 1.0, -2.0),
    );
    let plane = AnalyticShape::new(AnalyticKind::Plane, t);
    let normal = t.normal(DVec3::Y).normalize();
    let mut rng = Rng(0x5eed_91a2);
    for _ in 0..1000 {
        let target = t.point(DVec3::new(rng.range(-5.0, 5.0), 0.0, rng.range(-5.0, 5.0)));
        // At least 30 degrees from the plane, from either side, so t is well conditioned.
        let side = if rng.f64() < 0.5 { 1.0 } else { -1.0 };
        let o = target + (rng.dir() + normal * side * 2.0) * 2.0;
        let ray = Ray::new(o, target - o);
        let hit_t = plane
            .intersect(&ray, 0, HitKey::START)
            .expect("aimed at the plane");
        assert!((hit_t - 1.0).abs() < F64_TOL);
        let surf = plane.surface(&ray, hit_t);
        // Both points went through the transform, which is ~10 units from the origin.
        assert!((surf.p - target).length() < 10.0 * F64_TOL);
        let in_plane = t.vector(DVec3::new(1.0, 0.0, 0.5));
        assert!(surf.n.dot(in_plane.normalize()).abs() < F64_TOL);
    }

    let disk = AnalyticShape::new(AnalyticKind::Disk, Transform::IDENTITY);
    let down = DVec3::new(0.0, -1.0, 0.0);
    let hit =
        |x: f64, z: f64| disk.intersect(&Ray::new(DVec3::new(x, 1.0, z), down), 0, HitKey::START);
    for (x, z) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.0, 0.0)] {
        assert_eq!(hit(x, z), Some(1.0), "({x}, {z}) is on the disk");
    }
    // One f64 ulp (or a little more) outside the rim.
    for (x, z) in [(1.0 + 1e-12, 0.0), (0.0, -1.0 - 1e-12), (0.8, 0.6000001)] {
        assert_eq!(hit(x, z), None, "({x}, {z}) is outside the disk");
    }
    assert_eq!(hit(1.0 - 1e-12, 0.0), Some(1.0));
    // Both faces: from below as well.
    let up = Ray::new(DVec3::new(0.3, -2.0, 0.2), DVec3::new(0.0, 1.0, 0.0));
    assert_eq!(disk.intersect(&up, 0, HitKey::START), Some(2.0));
}

// ---------------------------------------------------------------------------------------------
// Determinism

#[test]
fn batch_results_equal_single_ray_results() {
    let mut rng = Rng(0x5eed_ba7c);
    let tris = soup(&mut rng);
    let shapes = vec![
        sphere(Transform::from_srt(
            DVec3::splat(3.0),
            DVec3::Y,
            0.0,
            DVec3::new(2.0, 1.0, -1.0),
        )),
        AnalyticShape::new(
            AnalyticKind::Plane,
            Transform::from_srt(DVec3::ONE, DVec3::X, 10.0, DVec3::new(0.0, -9.0, 0.0)),
        ),
        AnalyticShape::new(
            AnalyticKind::Disk,
            Transform::from_srt(DVec3::splat(4.0), DVec3::Z, 60.0, DVec3::ZERO),
        ),
    ];
    let geometry = Geometry::new(&tris, shapes, BuildQuality::Fast).unwrap();
    let rays: Vec<Ray> = (0..20_000).map(|_| soup_ray(&mut rng, &tris)).collect();
    // After keys: START, or the first hit of the ray (so the second surface is asked for).
    let after: Vec<HitKey> = rays
        .iter()
        .map(|r| {
            let h = geometry.intersect(r, HitKey::START);
            if h.is_hit() && rng.f64() < 0.5 {
                h.key()
            } else {
                HitKey::START
            }
        })
        .collect();
    let mut hits = vec![Hit::MISS; rays.len()];
    let mut occluded = vec![false; rays.len()];
    geometry.intersect_batch(Traversal::Auto, &rays, &after, &mut hits);
    geometry.occluded_batch(Traversal::Auto, &rays, &after, &mut occluded);
    let mut analytic_hits = 0;
    for i in 0..rays.len() {
        let single = geometry.intersect(&rays[i], after[i]);
        assert!(
            same_hit(&hits[i], &single),
            "{i}: {:?} vs {single:?}",
            hits[i]
        );
        assert_eq!(occluded[i], geometry.occluded(&rays[i], after[i]), "{i}");
        assert_eq!(occluded[i], single.is_hit(), "{i}");
        analytic_hits += usize::from(single.is_hit() && !geometry.is_triangle(single.prim));
    }
    assert!(analytic_hits > 100, "{analytic_hits}");
}
