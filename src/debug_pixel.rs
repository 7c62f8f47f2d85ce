//! `--debug-pixel X,Y`: everything about the ray through one pixel centre: the hit (object,
//! triangle, barycentrics, t), both normals, uv, and each light's ambient, diffuse and specular
//! contribution at that point.

use crate::lighting;
use crate::render::first_surface;
use crate::scene::Scene;
use crate::shading::{self, ShadingMode};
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
    // Per-light terms at the sample point with the normal the mode uses there (Gouraud
    // interpolates corner colours, so its per-sample terms are shown for information).
    let n = match obj.shading {
        ShadingMode::Flat | ShadingMode::Faceted => s.ng,
        _ => s.ns,
    };
    let n = shading::oriented(scene, &s, n);
    let v = (scene.camera.eye - s.p).normalize();
    for (i, light) in scene.lights.iter().enumerate() {
        let t = lighting::light_terms(light, s.p, n, v, mat, scene.settings.specular);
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
    let frag = shading::fragment(scene, &s, &|_| 1.0);
    let _ = writeln!(
        o,
        "  fragment colour (unshadowed, before output clamp) {frag:?}"
    );
    o
}
