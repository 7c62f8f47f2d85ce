//! What a camera ray sees: the surfaces it crosses, shaded and composited front to back.
//!
//! A batch of rays (one tile's camera rays for one sample index) is traced layer by layer: all
//! first hits in one accelerator call, then the rays that continue through translucent surfaces
//! in the next, and so on, so the accelerator always receives batches (a packet traversal can
//! replace the single-ray loop without changing this file).
//!
//! Compositing is exact front to back: with transmittance T (1 at the eye), a surface of colour
//! c and alpha a adds T a c and leaves T (1 - a): the "over" operator applied in depth order
//! through every surface, so there is no sorting artefact. A ray stops at an opaque surface,
//! after `max_depth` surfaces, or when it leaves the scene; the background (premultiplied by
//! its alpha) shows through what transmittance remains. The result is premultiplied RGBA with
//! alpha = coverage.
//!
//! Shadows (off by default: OpenGL has none) scale a light's diffuse and specular terms by the
//! transmittance toward it: opaque occluders block, translucent ones let 1 - alpha through.

use crate::accel::batch::Rays;
use crate::accel::ray::{Hit, HitKey, Ray};
use crate::accel::traversal::Traversal;
use crate::scene::modes::{BackFaces, ClampMode};
use crate::scene::resolved::{Scene, Settings};
use crate::shade::shade_lanes::{self, LANES, ShadingKernel, SurfaceLanes};
use crate::shade::shading;
use crate::shade::shadow::shadow_ray;
use crate::shade::shadow_lanes;
use crate::shade::surface::{Surface, surface};
use glam::{DVec3, DVec4};

/// Counters a render reports; integers, so summing them per thread is deterministic.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    pub camera_rays: u64,
    /// Continuation rays through translucent surfaces.
    pub continuation_rays: u64,
    pub shadow_rays: u64,
}

impl Counters {
    pub fn add(&mut self, o: &Counters) {
        self.camera_rays += o.camera_rays;
        self.continuation_rays += o.continuation_rays;
        self.shadow_rays += o.shadow_rays;
    }

    pub fn total(&self) -> u64 {
        self.camera_rays + self.continuation_rays + self.shadow_rays
    }
}

#[cfg(test)]
thread_local! {
    /// Tests trace opaque scenes layer by layer too: the oracle of the single-layer path.
    static FORCE_LAYERS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn forced_layers() -> bool {
    #[cfg(test)]
    return FORCE_LAYERS.with(|f| f.get());
    #[cfg(not(test))]
    false
}

/// Per-ray state while a batch is traced.
#[derive(Clone, Copy)]
struct Path {
    key: HitKey,
    color: DVec3,
    transmittance: f64,
    depth: u32,
    last_object: u32,
}

impl Path {
    const START: Path = Path {
        key: HitKey::START,
        color: DVec3::ZERO,
        transmittance: 1.0,
        depth: 0,
        last_object: u32::MAX,
    };

    /// The premultiplied RGBA result: the background, premultiplied by its alpha, shows
    /// through the transmittance left.
    fn resolve(&self, settings: &Settings) -> DVec4 {
        let (bg, t) = (settings.background, self.transmittance);
        (self.color + t * bg.w * bg.truncate()).extend(1.0 - t + t * bg.w)
    }
}

/// The buffers of [`Tracer::trace_batch`], kept from batch to batch (one tile traces one batch
/// per sample index): tracing a batch allocates nothing once they have grown to its size.
/// How the integrator runs, never what it computes: the accelerator's batch traversal and the
/// kernel that shades the hits the lanes can take. Render options, not scene data: every
/// choice gives the same bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kernels {
    pub traversal: Traversal,
    pub shading: ShadingKernel,
}

impl Default for Kernels {
    /// The fastest this CPU runs.
    fn default() -> Kernels {
        Kernels {
            traversal: Traversal::Auto,
            shading: ShadingKernel::best(),
        }
    }
}

impl Kernels {
    /// These kernels with any this CPU lacks replaced by one it runs (the command line refuses
    /// such a choice before; a library caller gets the portable lanes or the scalar traversal).
    pub fn runnable(self) -> Kernels {
        Kernels {
            traversal: self.traversal.resolve(),
            shading: if self.shading.available() {
                self.shading
            } else {
                ShadingKernel::Portable
            },
        }
    }
}

#[derive(Default)]
pub struct Tracer {
    kernels: Kernels,
    /// Per ray of the batch, but written (and read) only for the rays that go on after the
    /// first layer; the other entries are stale.
    paths: Vec<Path>,
    /// Indices (into the batch) of the rays still going, ascending.
    active: Vec<u32>,
    next: Vec<u32>,
    /// `HitKey::START` for every ray: the first layer's keys.
    start_keys: Vec<HitKey>,
    layer_rays: Vec<Ray>,
    layer_keys: Vec<HitKey>,
    hits: Vec<Hit>,
    /// The hits for the shading lanes (`shade_lanes::eligible`): (ray index, index into
    /// `hits`).
    lane_hits: Vec<(u32, u32)>,
    /// Surfaces waiting for their shadow rays (shadows only), with their ray's index; the
    /// lanes' ones in `pending_lanes`.
    pending: Vec<(u32, Surface)>,
    pending_lanes: Vec<SurfaceLanes>,
    visibility: Vec<f64>,
    shadow_rays: Vec<Ray>,
    shadow_slots: Vec<u32>,
    blocked: Vec<bool>,
    /// The rays that went on after the first layer: their results come from their paths.
    went_on: Vec<u32>,
    /// A batch of camera rays written out as structs, for the scenes that read rays one at
    /// a time (see [`Tracer::trace_batch`]).
    camera_structs: Vec<Ray>,
}

/// Traces `rays` and writes each one's premultiplied RGBA to `out` (a one-off [`Tracer`]).
pub fn trace_batch(
    scene: &Scene,
    kernels: Kernels,
    rays: &[Ray],
    out: &mut [DVec4],
    counters: &mut Counters,
) {
    Tracer::new(kernels).trace_batch(scene, Rays::Structs(rays), out, counters);
}

impl Tracer {
    /// A tracer that runs `kernels` ([`Kernels::runnable`]).
    pub fn new(kernels: Kernels) -> Tracer {
        Tracer {
            kernels: kernels.runnable(),
            ..Tracer::default()
        }
    }

    /// Traces `rays` and writes each one's premultiplied RGBA to `out`.
    pub fn trace_batch(
        &mut self,
        scene: &Scene,
        rays: Rays,
        out: &mut [DVec4],
        counters: &mut Counters,
    ) {
        let settings = &scene.settings;
        let n = rays.len();
        // The first layer writes the result of every ray that ends there (a miss, an opaque
        // surface: alpha 1 leaves transmittance 0) at once; only a ray that goes on (through
        // a translucent or a culled surface) gets a path, resolved after its last layer.
        // Most rays of most scenes keep no per-ray state (a fifth of a background ray's cost).
        let miss = Path::START.resolve(settings);
        if self.paths.len() < n {
            // Stale entries are never read: a ray's path is written when it goes on.
            self.paths.resize(n, Path::START);
        }
        // Tests trace every ray through its path instead, the oracle of the above.
        let layered = forced_layers();
        let kernels = self.kernels;
        let lanes = kernels.shading != ShadingKernel::Scalar;
        // A scene whose every object the lanes shade: the first layer's hits go to them as
        // they are (the general loop below would look up each hit's object to find that).
        let all_lanes = lanes && scene.objects.iter().all(shade_lanes::object_eligible);
        // Then that loop also writes the misses' results, and nothing else needs a first value:
        // a hit's result is written by its lanes or, if it goes on, from its path. Filling all
        // of `out` first would store 32 bytes per ray into a batch too large for L1.
        let fast_first = !layered && all_lanes;
        if !fast_first {
            out.fill(miss);
        }
        // Every other scene reads its rays one at a time (scalar surfaces, analytic shapes):
        // camera rays are written out as structs once, here, and read in place.
        let mut structs = std::mem::take(&mut self.camera_structs);
        let rays = match rays {
            Rays::Camera(c) if !fast_first => {
                c.write_structs(&mut structs);
                Rays::Structs(&structs)
            }
            rays => rays,
        };
        if layered {
            self.paths[..n].fill(Path::START);
        }
        if self.start_keys.len() < n {
            self.start_keys.resize(n, HitKey::START);
        }
        self.active.clear();
        self.went_on.clear();
        let mut first = true;
        // Where this layer's fragments go (see `Sink`).
        macro_rules! sink {
            () => {
                Sink::new(
                    first && !layered,
                    &mut self.paths,
                    out,
                    &self.hits,
                    &mut self.next,
                )
            };
        }
        loop {
            // The first layer is every ray from the start: no copies. Later layers gather
            // the continuing rays and their keys.
            let (layer_rays, layer_keys): (Rays, &[HitKey]) = if first {
                (rays, &self.start_keys[..n])
            } else {
                if self.active.is_empty() {
                    break;
                }
                self.layer_rays.clear();
                self.layer_keys.clear();
                for &i in &self.active {
                    self.layer_rays.push(rays.get(i as usize));
                    self.layer_keys.push(self.paths[i as usize].key);
                }
                (Rays::Structs(&self.layer_rays), &self.layer_keys)
            };
            let m = layer_rays.len();
            // Grown, never cleared: `intersect_batch` writes every hit it is given.
            if self.hits.len() < m {
                self.hits.resize(m, Hit::MISS);
            }
            let hits = &mut self.hits[..m];
            scene
                .geometry
                .intersect_rays(kernels.traversal, layer_rays, layer_keys, hits);
            if first {
                counters.camera_rays += m as u64;
            } else {
                counters.continuation_rays += m as u64;
            }

            self.next.clear();
            self.pending.clear();
            self.lane_hits.clear();
            self.pending_lanes.clear();
            if first && fast_first {
                for (j, hit) in self.hits[..m].iter().enumerate() {
                    if hit.is_hit() {
                        self.lane_hits.push((j as u32, j as u32));
                    } else {
                        out[j] = miss;
                    }
                }
            } else {
                for j in 0..m {
                    let hit = self.hits[j];
                    if !hit.is_hit() {
                        continue;
                    }
                    let i = if first { j as u32 } else { self.active[j] };
                    let object = scene.object_of(hit.prim);
                    if !first || layered {
                        let path = &mut self.paths[i as usize];
                        let duplicate = hit.t == path.key.t && object == path.last_object;
                        path.key = hit.key();
                        // A ray through a shared edge meets both triangles at the same t: count
                        // the surface once (hard-cases A2).
                        if duplicate {
                            self.next.push(i);
                            continue;
                        }
                    }
                    if lanes && shade_lanes::eligible(scene, object) {
                        self.lane_hits.push((i, j as u32));
                        continue;
                    }
                    let s = rays.with_ray(i as usize, |ray| surface(scene, ray, &hit));
                    let mut to = sink!();
                    // Culled back faces are passed through.
                    if settings.back_faces == BackFaces::Cull && !s.front {
                        to.pass(i);
                    } else if scene.features.shadows {
                        self.pending.push((i, s));
                    } else {
                        // Without shadows a surface is shaded at once, never stored.
                        let c = shading::fragment(scene, &s, &|_| 1.0);
                        to.take(settings, i, s.object, c);
                    }
                }
            }
            let kernel = kernels.shading;
            for chunk in self.lane_hits.chunks(LANES) {
                let sl = shade_lanes::refine(kernel, scene, rays, &self.hits, chunk);
                if scene.features.shadows {
                    self.pending_lanes.push(sl);
                } else {
                    sink!().shade_lanes(kernel, scene, &sl, None);
                }
            }
            if scene.features.shadows {
                self.shadow_visibility(scene, counters);
                let n_lights = scene.lights.len();
                let mut to = sink!();
                for (k, (i, s)) in self.pending.iter().enumerate() {
                    let vis = &self.visibility[k * n_lights..(k + 1) * n_lights];
                    let c = shading::fragment(scene, s, &|l| vis[l]);
                    to.take(settings, *i, s.object, c);
                }
                let base = self.pending.len() * n_lights;
                for (c, sl) in self.pending_lanes.iter().enumerate() {
                    let start = base + c * LANES * n_lights;
                    let vis = &self.visibility[start..start + LANES * n_lights];
                    to.shade_lanes(kernel, scene, sl, Some(vis));
                }
            }
            self.next.sort_unstable();
            if first {
                // Later layers hold only these rays.
                self.went_on.extend_from_slice(&self.next);
            }
            std::mem::swap(&mut self.active, &mut self.next);
            first = false;
        }
        if layered {
            for (o, p) in out.iter_mut().zip(&self.paths[..n]) {
                *o = p.resolve(settings);
            }
        }
        for &i in &self.went_on {
            out[i as usize] = self.paths[i as usize].resolve(settings);
        }
        self.camera_structs = structs;
    }

    /// Shadow factor of every (pending surface, light) pair into `self.visibility`,
    /// row-major by surface.
    fn shadow_visibility(&mut self, scene: &Scene, counters: &mut Counters) {
        let n_lights = scene.lights.len();
        self.visibility.clear();
        self.shadow_rays.clear();
        self.shadow_slots.clear();
        // Rows: the scalar surfaces, then LANES rows per lane chunk (padding rows unused).
        let rows = self.pending.len() + self.pending_lanes.len() * LANES;
        self.visibility.resize(rows * n_lights, 1.0);
        let cull = scene.settings.back_faces == BackFaces::Cull;
        // Light by light, so consecutive rays (one packet) head for the same light.
        for (l, light) in scene.lights.iter().enumerate() {
            for (k, (_, s)) in self.pending.iter().enumerate() {
                if let Some(ray) = shadow_ray(s.p, s.ng, light, shading::lit_normal(scene, s)) {
                    self.shadow_rays.push(ray);
                    self.shadow_slots.push((k * n_lights + l) as u32);
                }
            }
            for (c, sl) in self.pending_lanes.iter().enumerate() {
                // A culled lane is passed through, never shaded: it casts no ray.
                let rays = shadow_lanes::shadow_rays(self.kernels.shading, scene, sl, light, cull);
                let mut todo = rays.cast;
                while todo != 0 {
                    let k = todo.trailing_zeros() as usize;
                    todo &= todo - 1;
                    let row = self.pending.len() + c * LANES + k;
                    self.shadow_rays.push(rays.ray(k));
                    self.shadow_slots.push((row * n_lights + l) as u32);
                }
            }
        }
        let m = self.shadow_rays.len();
        counters.shadow_rays += m as u64;
        if scene.features.translucency {
            for (t, &slot) in transmittances(scene, self.kernels.traversal, &self.shadow_rays)
                .into_iter()
                .zip(&self.shadow_slots)
            {
                self.visibility[slot as usize] = t;
            }
        } else {
            if self.start_keys.len() < m {
                self.start_keys.resize(m, HitKey::START);
            }
            self.blocked.clear();
            self.blocked.resize(m, false);
            scene.geometry.occluded_batch(
                self.kernels.traversal,
                &self.shadow_rays,
                &self.start_keys[..m],
                &mut self.blocked,
            );
            for (&b, &slot) in self.blocked.iter().zip(&self.shadow_slots) {
                if b {
                    self.visibility[slot as usize] = 0.0;
                }
            }
        }
    }
}

/// Where shaded fragments go. In the first layer a ray that ends at its surface is written
/// to the results at once and one that goes on gets its path (from the start, with its hit's
/// key); later layers composite into the paths.
enum Sink<'a> {
    First {
        out: &'a mut [DVec4],
        paths: &'a mut [Path],
        /// The first layer's hits, one per ray.
        hits: &'a [Hit],
        next: &'a mut Vec<u32>,
    },
    Paths(&'a mut [Path], &'a mut Vec<u32>),
}

impl<'a> Sink<'a> {
    fn new(
        first: bool,
        paths: &'a mut [Path],
        out: &'a mut [DVec4],
        hits: &'a [Hit],
        next: &'a mut Vec<u32>,
    ) -> Sink<'a> {
        if first {
            Sink::First {
                out,
                paths,
                hits,
                next,
            }
        } else {
            Sink::Paths(paths, next)
        }
    }

    /// Fragment colour `c` of a surface of `object` seen by ray `i`.
    #[inline(always)]
    fn take(&mut self, settings: &Settings, i: u32, object: u32, c: DVec4) {
        match self {
            Sink::First {
                out,
                paths,
                hits,
                next,
            } => {
                let mut path = Path::START;
                if composite(settings, &mut path, object, c) {
                    // Compositing does not read the key: set for the next layer only.
                    path.key = hits[i as usize].key();
                    paths[i as usize] = path;
                    next.push(i);
                } else {
                    out[i as usize] = path.resolve(settings);
                }
            }
            Sink::Paths(paths, next) => {
                if composite(settings, &mut paths[i as usize], object, c) {
                    next.push(i);
                }
            }
        }
    }

    /// Ray `i` passes its surface (a culled back face) untouched.
    fn pass(&mut self, i: u32) {
        match self {
            Sink::First {
                paths, hits, next, ..
            } => {
                paths[i as usize] = Path {
                    key: hits[i as usize].key(),
                    ..Path::START
                };
                next.push(i);
            }
            Sink::Paths(_, next) => next.push(i),
        }
    }

    /// Shades the lanes of `sl` (`visibility` as [`shade_lanes::shade`]'s) and takes their
    /// colours. In the first layer, when no lane is culled, the lanes resolve the rays that end
    /// there themselves ([`shade_lanes::shade_first`]).
    fn shade_lanes(
        &mut self,
        kernel: ShadingKernel,
        scene: &Scene,
        sl: &SurfaceLanes,
        visibility: Option<&[f64]>,
    ) {
        let settings = &scene.settings;
        let all = sl.valid();
        let culled = settings.back_faces == BackFaces::Cull && sl.front & all != all;
        if let (Sink::First { out, .. }, false) = (&mut *self, culled) {
            match shade_lanes::shade_first(kernel, scene, sl, visibility) {
                shade_lanes::Shaded::Resolved(r) => {
                    for (&i, r) in sl.ray.iter().zip(r).take(sl.len) {
                        out[i as usize] = r;
                    }
                }
                shade_lanes::Shaded::Colors(c) => self.take_lanes(settings, sl, &c),
            }
            return;
        }
        let colors = shade_lanes::shade(kernel, scene, sl, visibility);
        self.take_lanes(settings, sl, &colors);
    }

    /// [`Sink::take`] for each lane of `sl` (a culled back face is passed through).
    fn take_lanes(&mut self, settings: &Settings, sl: &SurfaceLanes, colors: &[DVec4]) {
        let cull = settings.back_faces == BackFaces::Cull;
        for (k, &c) in colors.iter().enumerate().take(sl.len) {
            let i = sl.ray[k];
            if cull && sl.front >> k & 1 == 0 {
                self.pass(i);
            } else {
                self.take(settings, i, sl.object[k], c);
            }
        }
    }
}

/// Adds fragment colour `c` of a surface of `object` to `path` front to back ("over"); true
/// while light still passes and the depth limit allows the ray to go on.
fn composite(settings: &Settings, path: &mut Path, object: u32, mut c: DVec4) -> bool {
    if settings.clamp == ClampMode::Output {
        c = shading::clamp01(c);
    }
    let alpha = c.w.clamp(0.0, 1.0);
    path.color += path.transmittance * alpha * c.truncate();
    path.transmittance *= 1.0 - alpha;
    path.depth += 1;
    path.last_object = object;
    path.transmittance > 0.0 && path.depth < settings.max_depth
}

/// Transmittance along one shadow ray (see [`transmittances`]).
fn transmittance(scene: &Scene, ray: &Ray) -> f64 {
    transmittances(scene, Traversal::Scalar, std::slice::from_ref(ray))[0]
}

/// Transmittance along each shadow ray through translucent occluders: the product of
/// (1 - alpha) of the front material of every surface crossed (a shared edge counted once).
/// The rays step through their surfaces together, one batch query per layer.
fn transmittances(scene: &Scene, traversal: Traversal, rays: &[Ray]) -> Vec<f64> {
    struct State {
        t: f64,
        key: HitKey,
        last_object: u32,
    }
    let mut state: Vec<State> = rays
        .iter()
        .map(|_| State {
            t: 1.0,
            key: HitKey::START,
            last_object: u32::MAX,
        })
        .collect();
    let mut active: Vec<usize> = (0..rays.len()).collect();
    let (mut batch, mut keys, mut hits) = (Vec::new(), Vec::new(), Vec::new());
    while !active.is_empty() {
        batch.clear();
        batch.extend(active.iter().map(|&i| rays[i]));
        keys.clear();
        keys.extend(active.iter().map(|&i| state[i].key));
        hits.clear();
        hits.resize(active.len(), Hit::MISS);
        scene
            .geometry
            .intersect_batch(traversal, &batch, &keys, &mut hits);
        active = active
            .iter()
            .zip(&hits)
            .filter_map(|(&i, hit)| {
                if !hit.is_hit() {
                    return None;
                }
                let st = &mut state[i];
                let object = scene.object_of(hit.prim);
                if !(hit.t == st.key.t && object == st.last_object) {
                    let m = scene.objects[object as usize].material;
                    st.t *= 1.0 - scene.materials[m].alpha();
                    if st.t == 0.0 {
                        return None;
                    }
                }
                st.key = hit.key();
                st.last_object = object;
                Some(i)
            })
            .collect();
    }
    state.into_iter().map(|s| s.t).collect()
}

/// Light `l`'s shadow factor at surface `s` (1 without shadows): for --debug-pixel.
pub fn visibility(scene: &Scene, s: &Surface, l: usize) -> f64 {
    if !scene.features.shadows {
        return 1.0;
    }
    match shadow_ray(s.p, s.ng, &scene.lights[l], None) {
        Some(ray) if scene.features.translucency => transmittance(scene, &ray),
        Some(ray) if scene.geometry.occluded(&ray, HitKey::START) => 0.0,
        Some(_) => 1.0,
        None => 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::sampler::uniform_stream;
    use std::path::Path as FilePath;

    /// Camera rays give the same result bits when the first layer writes the rays that end
    /// there as when every ray goes through its path (misses included: background with
    /// alpha, output clamping, shadows, translucent and culled surfaces).
    #[test]
    fn first_layer_results_equal_the_paths_bitwise() {
        let dir = FilePath::new(env!("CARGO_MANIFEST_DIR"));
        let scenes = [
            "scenes/default.toml",
            "tests/mitsuba/scenes/shadows.toml",
            "scenes/teapot_shading.toml",
            "scenes/cylinder_two_sided.toml",
            "scenes/material_grid.toml",
            "tests/mitsuba/scenes/mixed.toml",
            "scenes/translucent.toml",
            "scenes/shadows.toml",
            "scenes/cylinder_one_sided.toml",
            "tests/mitsuba/scenes/ortho_translucent.toml",
        ];
        // Each scene as it is; with a half-transparent background and output clamping; with
        // back faces culled.
        let variants = scenes
            .iter()
            .flat_map(|&name| (0..3).map(move |v| (name, v)));
        for (name, variant) in variants {
            let mut scene = Scene::load(&dir.join(name)).unwrap();
            if variant == 1 {
                scene.settings.background = DVec4::new(0.7, 0.2, 1.5, 0.5);
                scene.settings.clamp = ClampMode::Output;
            }
            if variant == 2 {
                scene.settings.back_faces = BackFaces::Cull;
            }
            let cam = &scene.camera;
            let mut next = uniform_stream(11);
            let rays: Vec<Ray> = (0..600)
                .map(|_| cam.ray(next() * cam.width as f64, next() * cam.height as f64))
                .collect();
            let trace = |layers: bool| {
                FORCE_LAYERS.with(|f| f.set(layers));
                let mut out = vec![DVec4::splat(f64::NAN); rays.len()];
                let mut counters = Counters::default();
                trace_batch(&scene, Kernels::default(), &rays, &mut out, &mut counters);
                FORCE_LAYERS.with(|f| f.set(false));
                (out, counters)
            };
            let (single, c1) = trace(false);
            let (layered, c2) = trace(true);
            assert_eq!(c1, c2, "{name}");
            let bits = |c: &DVec4| c.to_array().map(f64::to_bits);
            let differ: Vec<usize> = (0..rays.len())
                .filter(|&i| bits(&single[i]) != bits(&layered[i]))
                .collect();
            assert!(
                differ.is_empty(),
                "{name}, variant {variant}: rays {differ:?} differ"
            );
            let hits = single.iter().filter(|c| **c != single[0]).count();
            assert!(
                hits > 0 && hits < rays.len(),
                "{name}: {hits} rays differ from the first"
            );
        }
    }
}
