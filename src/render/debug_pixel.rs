//! `--debug-pixel X,Y`: everything about the ray through one pixel centre: the hit (object,
//! triangle, barycentrics, t), both normals, uv, and each light's ambient, diffuse and specular
//! contribution at that point.

use crate::accel::ray::HitKey;
use crate::render::integrator;
use crate::render::tiles::first_surface;
use crate::scene::modes::BackFaces;
use crate::scene::resolved::Scene;
use crate::shade::lighting;
use crate::shade::shading::{self, LitAt};
use crate::shade::surface::surface;
use glam::DVec3;
use std::fmt::Write;

pub fn describe(scene: &Scene, x: u32, y: u32) -> String {
    let mut o = String::new();
    let ray = scene.camera.ray(x as f64 + 0.5, y as f64 + 0.5);
    let _ = writeln!(
        o,
        "pixel ({x}, {y}): centre ray origin {:?} dir {:?}",
        ray.origin, ray.dir
    );
    let Some(s) = first_surface(scene, &ray) else {
        let _ = writeln!(o, "  no hit: background {:?}", scene.settings.background);
        return o;
    };
    let obj = &scene.objects[s.object as usize];
    let mat = &scene.materials[scene.material_for(obj, s.front)];
    let _ = writeln!(
        o,
        "  hit object {} \"{}\" ({:?}, shading {:?}), primitive {}, triangle {}, t = {:.9}",
        s.object,
        obj.name,
        obj.shape,
        obj.shading,
        s.prim,
        if s.corners.is_some() {
            s.face.to_string()
        } else {
            "-".into()
        },
        s.t
    );
    let _ = writeln!(
        o,
        "  barycentrics {:?}  {} face",
        s.bary,
        if s.front { "front" } else { "back" }
    );
    let _ = writeln!(o, "  p  {:?}", s.p);
    let _ = writeln!(o, "  Ng {:?}", s.ng);
    let _ = writeln!(o, "  Ns {:?}", s.ns);
    let _ = writeln!(o, "  uv {:?}", s.uv);
    let _ = writeln!(o, "  material \"{}\"", mat.name);
    // Per-light terms where the mode evaluates the equation (shading::lit_at): flat at the
    // centroid, faceted and Phong at the sample, Gouraud at each corner.
    let (at, note): (Vec<(DVec3, DVec3)>, &str) = match shading::lit_at(scene, &s) {
        LitAt::Point { p, n, at_sample } => (
            vec![(p, n)],
            if at_sample {
                "at the sample"
            } else {
                "at the centroid, face normal"
            },
        ),
        LitAt::Corners { p, n } => (
            (0..3).map(|i| (p[i], n[i])).collect(),
            "at each corner (Gouraud interpolates these colours)",
        ),
    };
    let _ = writeln!(o, "  light terms {note}:");
    for (k, &(p, n)) in at.iter().enumerate() {
        if at.len() > 1 {
            let _ = writeln!(o, "  corner {k}: p {p:?}, n {n:?}");
        }
        let v = shading::view(scene, p, n);
        let n = shading::oriented(scene, &s, n);
        for (i, light) in scene.lights.iter().enumerate() {
            let t = lighting::light_terms(light, p, n, v, mat, scene.settings.specular);
            let _ = writeln!(
                o,
                "  light {i} ({}): att*spot {:.9}, n.l {:.9}, ambient {:?}, diffuse {:?}, specular {:?}",
                light.kind_name(),
                t.scale,
                t.n_dot_l,
                t.ambient,
                t.diffuse,
                t.specular
            );
        }
    }
    let vis: Vec<f64> = (0..scene.lights.len())
        .map(|l| integrator::visibility(scene, &s, l))
        .collect();
    if scene.features.shadows {
        let _ = writeln!(o, "  shadow factor per light {vis:?}");
    }
    let frag = shading::fragment(scene, &s, &|l| vis[l]);
    let _ = writeln!(o, "  fragment colour (before output clamp) {frag:?}");
    if scene.features.translucency {
        // Every surface the ray composites, front to back, as the integrator visits them.
        let mut key = HitKey::START;
        let _ = writeln!(o, "  surfaces along the ray:");
        for depth in 0..scene.settings.max_depth {
            let hit = scene.geometry.intersect(&ray, key);
            if !hit.is_hit() {
                break;
            }
            key = hit.key();
            let s = surface(scene, &ray, &hit);
            let obj = &scene.objects[s.object as usize];
            let alpha = scene.materials[scene.material_for(obj, s.front)].alpha();
            let culled = !s.front && scene.settings.back_faces == BackFaces::Cull;
            let side = match (s.front, culled) {
                (true, _) => "front",
                (false, false) => "back",
                (false, true) => "back, culled: passed through",
            };
            let _ = writeln!(
                o,
                "    {depth}: object {} \"{}\" t = {:.9} alpha {alpha} {side}",
                s.object, obj.name, s.t
            );
            if alpha >= 1.0 && !culled {
                break;
            }
        }
    }
    o
}
