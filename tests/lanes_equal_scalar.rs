//! The f64 shading lanes (src/shade/shade_lanes.rs) against the scalar shading path, their oracle:
//! every scene of the repository and a stress scene, rendered with each lane kernel this CPU
//! runs, must give the scalar path's pixels bit for bit.

mod common;

use refshade::accel::batch::Rays;
use refshade::accel::camera_rays::CameraRays;
use refshade::film::image::Image;
use refshade::render::integrator::Kernels;
use refshade::render::tiles::RenderOptions;
use refshade::scene::modes::SamplerKind;
use refshade::scene::resolved::Scene;
use refshade::shade::shade_lanes::{self, ShadingKernel};
use std::path::Path;

/// Size and samples of the comparison renders: small enough for ~60 scenes x 4 kernels in a
/// few seconds, with several samples per pixel so edges and shared vertices are crossed.
const WIDTH: u32 = 64;
const HEIGHT: u32 = 48;
const SPP: u32 = 4;

fn bits(img: &Image) -> Vec<u32> {
    img.pixels.iter().flatten().map(|v| v.to_bits()).collect()
}

/// Pixels of `scene` rendered with `kernel`.
fn render(scene: &Scene, kernel: ShadingKernel) -> Vec<u32> {
    let opts = RenderOptions {
        threads: Some(2),
        kernels: Kernels {
            shading: kernel,
            ..Kernels::default()
        },
        ..RenderOptions::default()
    };
    bits(
        &refshade::render::tiles::render(scene, &opts)
            .expect("render")
            .0,
    )
}

/// Every lane kernel this CPU runs gives the scalar path's bits; returns how many kernels ran.
fn check(scene: &Scene, what: &str) -> usize {
    let oracle = render(scene, ShadingKernel::Scalar);
    let mut ran = 0;
    for k in refshade::base::isa::exercised("shade_lanes images", &ShadingKernel::ALL[1..]) {
        let got = render(scene, k);
        let differ = got.iter().zip(&oracle).filter(|(a, b)| a != b).count();
        assert_eq!(
            differ,
            0,
            "{what}: {} values differ with {}",
            differ,
            k.name()
        );
        ran += 1;
    }
    ran
}

fn small(path: &Path) -> Scene {
    let mut scene = Scene::load(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    scene.camera = scene.camera.with_size(WIDTH, HEIGHT).unwrap();
    scene.settings.spp = SPP;
    if scene.settings.sampler == SamplerKind::Center {
        scene.settings.sampler = SamplerKind::Jittered;
    }
    scene
}

#[test]
fn every_repository_scene_is_bit_identical() {
    let dirs = [
        "scenes",
        "benches/scenes",
        "tests/mitsuba/scenes",
        "tests/opengl/scenes",
    ];
    let mut scenes = 0;
    let mut eligible = 0;
    for dir in dirs {
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        paths.sort();
        for p in paths {
            let scene = small(&p);
            eligible += (0..scene.objects.len() as u32)
                .filter(|&o| shade_lanes::eligible(&scene, o))
                .count();
            assert!(check(&scene, &p.display().to_string()) >= 1);
            scenes += 1;
        }
    }
    assert!(scenes >= 39, "only {scenes} scenes found");
    // The comparison means something only if the lanes shade most objects.
    // 35 when written (session 3).
    assert!(eligible >= 30, "only {eligible} objects take the lanes");
}

/// Everything the lanes handle in one scene: Phong and faceted meshes, non-integer shininess
/// and spot exponent (powf lane by lane), different materials within one chunk, an open tube's
/// back faces with a back material, point / spot / directional lights with attenuation, a point
/// light on a sphere's pole vertex, translucency and shadows; run with every back-face mode,
/// specular model and clamp mode.
const STRESS: &str = r#"
[camera]
eye = [0.3, 0.4, 3.5]
target = [0.0, 0.0, 0.0]
fov_y_deg = 50.0
width = 64
height = 48

[render]
spp = 4
sampler = "jittered"
back_faces = "BACK"
specular = "SPEC"
clamp = "CLAMP"
shadows = true
global_ambient = [0.05, 0.04, 0.03, 1.0]

[materials.red]
diffuse = [0.8, 0.2, 0.1]
specular = [0.9, 0.9, 0.9]
ambient = [0.3, 0.1, 0.1]
emission = [0.02, 0.0, 0.0]
shininess = 37.5
back = "inside"

[materials.inside]
diffuse = [0.1, 0.7, 0.2]
shininess = 3.0

[materials.glass]
diffuse = [0.2, 0.3, 0.9, 0.4]
specular = [1.0, 1.0, 1.0]
shininess = 1000.0

[[lights]]
position = [2.0, 3.0, 4.0, 1.0]
diffuse = [1.5, 1.5, 1.5, 1.0]
attenuation = [1.0, 0.1, 0.02]

[[lights]]
position = [-2.0, 1.0, 3.0, 1.0]
spot_direction = [0.6, -0.2, -0.9]
spot_cutoff_deg = 35.0
spot_exponent = 2.5

[[lights]]
position = [0.0, -1.0, 1.0, 0.0]
specular = [0.3, 0.3, 0.3, 1.0]

[[lights]]
position = [-0.5, 0.75, 0.5, 1.0]

[[objects]]
shape = "cylinder"
capped = false
material = "red"
shading = "phong"
rotate = [1.0, 0.0, 0.0, 70.0]

[[objects]]
shape = "box"
material = "glass"
shading = "faceted"
scale = [0.6, 0.6, 0.6]
translate = [0.9, -0.4, 0.5]

[[objects]]
shape = "tess_sphere"
tessellation = 6
material = "glass"
shading = "phong"
scale = [0.5, 0.5, 0.5]
translate = [-0.5, 0.25, 0.5]
"#;

#[test]
fn stress_scene_is_bit_identical_in_every_mode() {
    for back in ["one_sided", "two_sided", "cull"] {
        for spec in ["blinn", "phong"] {
            for clamp in ["lit", "output", "none"] {
                let text = STRESS
                    .replace("BACK", back)
                    .replace("SPEC", spec)
                    .replace("CLAMP", clamp);
                let scene = common::scene(&text);
                check(&scene, &format!("stress {back} {spec} {clamp}"));
            }
        }
    }
}

/// The first layer's rays that end at a lane's surface are resolved in the lanes
/// (`shade_lanes::shade_first`): with a depth limit of 1 translucent surfaces end there too,
/// and a background with alpha shows through what they transmit.
#[test]
fn first_layer_resolved_in_the_lanes_is_bit_identical() {
    for depth in [1, 2, 64] {
        for background in ["[0.0, 0.0, 0.0, 0.0]", "[0.2, 0.3, 0.4, 0.5]"] {
            for shadows in [false, true] {
                for clamp in ["lit", "output", "none"] {
                    let render = format!(
                        "shadows = {shadows}\nmax_depth = {depth}\nbackground = {background}"
                    );
                    let text = STRESS
                        .replace("shadows = true", &render)
                        .replace("BACK", "two_sided")
                        .replace("SPEC", "blinn")
                        .replace("CLAMP", clamp);
                    let scene = common::scene(&text);
                    let what = format!("depth {depth}, background {background}, {clamp}");
                    check(&scene, &what);
                }
            }
        }
    }
}

#[test]
fn unavailable_kernel_falls_back_to_the_portable_lanes() {
    for k in ShadingKernel::ALL {
        let chosen = Kernels {
            shading: k,
            ..Kernels::default()
        };
        let expect = if k.available() {
            k
        } else {
            ShadingKernel::Portable
        };
        assert_eq!(chosen.runnable().shading, expect);
    }
    assert_eq!(
        ShadingKernel::from_name("auto"),
        Some(ShadingKernel::best())
    );
    assert_eq!(ShadingKernel::from_name("avx3"), None);
}

/// Lanes against the scalar records and colours in f64 (the images above store f32, which
/// hides a 1-ulp change in many pixels): every hit of a grid of rays through each scene of
/// `dirs`, in chunks as the integrator sends them, with shadow factors that differ per light.
fn check_hits(scene: &mut Scene, what: &str, shadow_rays: &mut usize) -> usize {
    use refshade::accel::ray::{HitKey, Ray};
    use refshade::shade::shading;
    use refshade::shade::shadow::shadow_ray;
    use refshade::shade::shadow_lanes;
    use refshade::shade::surface::surface;
    let cam = scene.camera.clone();
    let mut rays = Vec::new();
    let mut hits = Vec::new();
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            for (ox, oy) in [(0.5, 0.5), (0.13, 0.71)] {
                let ray = cam.ray(x as f64 + ox, y as f64 + oy);
                let hit = scene.geometry.intersect(&ray, HitKey::START);
                if hit.is_hit() && shade_lanes::eligible(scene, scene.object_of(hit.prim)) {
                    hits.push((rays.len() as u32, hit));
                }
                rays.push(ray);
            }
        }
    }
    let camera = CameraRays::from_rays(&rays).expect("camera rays from one eye");
    let n_lights = scene.lights.len();
    let vis_of = |ray: u32, l: usize| ((ray as usize + 3 * l) % 5) as f64 / 4.0;
    for k in refshade::base::isa::exercised("shade_lanes hits", &ShadingKernel::ALL[1..]) {
        for chunk in hits.chunks(shade_lanes::LANES) {
            let layer: Vec<_> = chunk.iter().map(|&(_, h)| h).collect();
            let items: Vec<_> = (0..chunk.len() as u32)
                .map(|j| (chunk[j as usize].0, j))
                .collect();
            let sl = shade_lanes::refine(k, scene, Rays::Structs(&rays), &layer, &items);
            // The same records from the rays as camera lanes (render.rs's batches).
            let as_lanes = shade_lanes::refine(k, scene, Rays::Camera(&camera), &layer, &items);
            assert_eq!(
                format!("{as_lanes:?}"),
                format!("{sl:?}"),
                "{what}: camera lanes"
            );
            let mut vis = vec![1.0; shade_lanes::LANES * n_lights];
            for (lane, &(r, _)) in chunk.iter().enumerate() {
                for l in 0..n_lights {
                    vis[lane * n_lights + l] = vis_of(r, l);
                }
            }
            let colors = shade_lanes::shade(k, scene, &sl, Some(&vis));
            for (lane, &(r, hit)) in chunk.iter().enumerate() {
                let s = surface(scene, &rays[r as usize], &hit);
                let ctx = format!("{what}, {}, ray {r}", k.name());
                assert_eq!(sl.p.lane(lane), s.p, "{ctx}: p");
                assert_eq!(sl.ng.lane(lane), s.ng, "{ctx}: ng");
                assert_eq!(sl.ns.lane(lane), s.ns, "{ctx}: ns");
                assert_eq!(sl.front >> lane & 1 != 0, s.front, "{ctx}: front");
                let c = shading::fragment(scene, &s, &|l| vis_of(r, l));
                let same =
                    c.to_array().map(f64::to_bits) == colors[lane].to_array().map(f64::to_bits);
                assert!(same, "{ctx}: colour {} vs scalar {c}", colors[lane]);
            }
            // The shadow rays of the lanes (src/shade/shadow_lanes.rs) against `shadow_ray`.
            let cull = scene.settings.back_faces == refshade::scene::modes::BackFaces::Cull;
            for light in &scene.lights {
                let got = shadow_lanes::shadow_rays(k, scene, &sl, light, cull);
                for (lane, &(r, hit)) in chunk.iter().enumerate() {
                    let s = surface(scene, &rays[r as usize], &hit);
                    let want = if cull && !s.front {
                        None
                    } else {
                        shadow_ray(s.p, s.ng, light, shading::lit_normal(scene, &s))
                    };
                    let got = (got.cast >> lane & 1 != 0).then(|| got.ray(lane));
                    let b = |r: Option<Ray>| {
                        r.map(|r| {
                            [r.origin, r.dir]
                                .map(|v| v.to_array().map(f64::to_bits))
                                .concat()
                                .into_iter()
                                .chain([r.t_max.to_bits()])
                                .collect::<Vec<_>>()
                        })
                    };
                    let ctx = format!("{what}, {}, ray {r}", k.name());
                    assert_eq!(b(got), b(want), "{ctx}: shadow ray {got:?} vs {want:?}");
                    *shadow_rays += want.is_some() as usize;
                }
            }
        }
    }
    hits.len()
}

#[test]
fn every_hit_rounds_as_the_scalar_path() {
    let (mut total, mut shadow_rays) = (0, 0);
    for dir in ["scenes", "tests/mitsuba/scenes", "tests/opengl/scenes"] {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let what = p.display().to_string();
                total += check_hits(&mut small(&p), &what, &mut shadow_rays);
            }
        }
    }
    for back in ["one_sided", "two_sided", "cull"] {
        for spec in ["blinn", "phong"] {
            let text = STRESS
                .replace("BACK", back)
                .replace("SPEC", spec)
                .replace("CLAMP", "lit");
            let what = format!("stress {back} {spec}");
            total += check_hits(&mut common::scene(&text), &what, &mut shadow_rays);
        }
    }
    // 47,181 when written (session 3).
    assert!(total > 40_000, "only {total} hits compared");
    assert!(
        shadow_rays > 40_000,
        "only {shadow_rays} shadow rays compared"
    );
}
