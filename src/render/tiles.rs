//! The render loop: tiles in parallel (rayon workers), and within a tile batches of coherent
//! camera rays (up to 64 samples of each pixel of a 4 x 4 block), each handed to the
//! integrator as a whole.
//!
//! Every pixel's value depends only on the scene, the pixel and the seed: samples come from a
//! stateless sampler, each tile sums its pixels' samples in sample order, and counters are
//! integers. So the image is identical bit for bit at any thread count and tile size.

use crate::accel::batch::Rays;
use crate::accel::camera_rays::CameraRays;
use crate::accel::ray::{HitKey, Ray};
use crate::base::error::{Error, Result};
use crate::base::memory;
use crate::film::image::{Channel, Image, LayerData, PixelSum};
use crate::render::integrator::{Counters, Kernels, Tracer};
use crate::sample::raygen::{Group, Kernel, RayGen};
use crate::scene::modes::BackFaces;
use crate::scene::resolved::{Layer, Scene};
use crate::shade::surface::surface;
use glam::DVec4;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use smallvec::SmallVec;
use std::io::IsTerminal;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
pub struct RenderOptions {
    /// Worker threads; None: rayon's default (one per core).
    pub threads: Option<usize>,
    /// Side of the square tiles, pixels.
    pub tile_size: u32,
    /// Show a progress bar on stderr (only if stderr is a terminal).
    pub progress: bool,
    /// The traversal and shading kernels (the fastest this CPU runs unless chosen); the image
    /// does not depend on them.
    pub kernels: Kernels,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            threads: None,
            tile_size: 16,
            progress: false,
            kernels: Kernels::default(),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stats {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub counters: Counters,
    pub seconds: f64,
    pub discarded: u64,
}

impl Stats {
    /// The one-line summary printed after a render.
    pub fn summary(&self) -> String {
        let rays = self.counters.total();
        format!(
            "{}x{}, {} spp, {} rays ({} camera, {} shadow, {} continuation), {:.3} s, {:.2} M rays/s, {} non-finite samples discarded",
            self.width,
            self.height,
            self.spp,
            rays,
            self.counters.camera_rays,
            self.counters.shadow_rays,
            self.counters.continuation_rays,
            self.seconds,
            rays as f64 / self.seconds.max(1e-9) / 1e6,
            self.discarded
        )
    }
}

struct Tile {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
}

struct TileResult {
    pixels: Vec<[f32; 4]>,
    counters: Counters,
    discarded: u64,
}

/// Time after which the progress bar appears: shorter renders stay silent.
const PROGRESS_DELAY: Duration = Duration::from_secs(1);

pub fn render(scene: &Scene, opts: &RenderOptions) -> Result<(Image, Stats)> {
    if opts.tile_size == 0 {
        return Err(Error::usage("tile size must be at least 1"));
    }
    let cam = &scene.camera;
    check_image_memory(scene)?;
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = opts.threads {
        builder = builder.num_threads(n);
    }
    let pool = builder
        .build()
        .map_err(|e| Error::runtime(None, format!("cannot start worker threads: {e}")))?;
    let start = Instant::now();
    let ts = opts.tile_size;
    let mut tiles = Vec::new();
    for y0 in (0..cam.height).step_by(ts as usize) {
        for x0 in (0..cam.width).step_by(ts as usize) {
            tiles.push(Tile {
                x0,
                y0,
                w: ts.min(cam.width - x0),
                h: ts.min(cam.height - y0),
            });
        }
    }
    let bar = ProgressBar::with_draw_target(Some(tiles.len() as u64), ProgressDrawTarget::hidden());
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {percent}% tiles, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .with_key("eta", crate::render::progress::EtaKey::default())
            .progress_chars("=> "),
    );
    let show = opts.progress && std::io::stderr().is_terminal();
    // Tiles are handed out one at a time from a shared counter, to one loop per worker that
    // keeps its buffers from tile to tile (as Mitsuba's block scheduler does). rayon's
    // `par_iter` instead splits the tiles into a few long runs at the start (a quarter of the
    // image per run on two threads) and splits a run further only when another worker steals
    // it, so when one worker loses its core mid-run the other waits for it at the end. Handed
    // out one at a time, a worker that loses its core delays only its own tile, and the
    // workers end close together (results/performance.md). `with_max_len(1)` evens them too
    // but gives every tile new buffers (map_init's state is per job), so it is slower.
    let next = AtomicUsize::new(0);
    let slots: Vec<OnceLock<TileResult>> = tiles.iter().map(|_| OnceLock::new()).collect();
    pool.broadcast(|_| {
        let mut buffers = TileBuffers {
            tracer: Tracer::new(opts.kernels),
            ..TileBuffers::default()
        };
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(t) = tiles.get(i) else {
                break;
            };
            let _ = slots[i].set(render_tile(scene, t, &mut buffers));
            if show && bar.is_hidden() && start.elapsed() > PROGRESS_DELAY {
                bar.set_draw_target(ProgressDrawTarget::stderr());
            }
            bar.inc(1);
        }
    });
    let results: Vec<TileResult> = slots
        .into_iter()
        .map(|s| s.into_inner().expect("every tile is rendered once"))
        .collect();
    bar.finish_and_clear();

    let mut image = Image::try_new(cam.width, cam.height).map_err(Error::usage)?;
    let mut counters = Counters::default();
    let mut discarded = 0;
    for (t, r) in tiles.iter().zip(&results) {
        for y in 0..t.h {
            for x in 0..t.w {
                image.pixels[((t.y0 + y) * cam.width + t.x0 + x) as usize] =
                    r.pixels[(y * t.w + x) as usize];
            }
        }
        counters.add(&r.counters);
        discarded += r.discarded;
    }
    if !scene.settings.layers.is_empty() {
        image.layers = pool.install(|| layers(scene));
    }
    let stats = Stats {
        width: cam.width,
        height: cam.height,
        spp: scene.settings.spp,
        counters,
        seconds: start.elapsed().as_secs_f64(),
        discarded,
    };
    Ok((image, stats))
}

/// Refuses an image whose film and layers cannot fit in the memory left, before any of it is
/// allocated.
fn check_image_memory(scene: &Scene) -> Result<()> {
    let (w, h) = (scene.camera.width, scene.camera.height);
    let layers = !scene.settings.layers.is_empty();
    let per_pixel = memory::BYTES_PER_PIXEL
        + if layers {
            memory::LAYER_BYTES_PER_PIXEL
        } else {
            0
        };
    memory::check(w as u64 * h as u64 * per_pixel).map_err(|e| {
        Error::usage(format!(
            "the image of {w} x {h} pixels (camera.width x camera.height, or --width x \
             --height){} {e}",
            if layers { " with render.layers" } else { "" }
        ))
    })
}

/// Side of the pixel blocks a tile's rays are ordered by: consecutive rays of a batch then
/// form 4 x 4 (16-lane packets) or 4 x 2 (8-lane packets) pixel blocks, the shape with the
/// smallest footprint (notes/coherent-traversal.md §2).
const PACKET_BLOCK: u32 = 4;

/// The tile's pixels (relative to its corner) in 4 x 4 blocks, blocks and the pixels in each
/// in row order. The order of rays in a batch changes no result, only the packets' coherence.
fn block_order(t: &Tile) -> Vec<(u32, u32)> {
    let b = PACKET_BLOCK;
    let mut order = Vec::with_capacity((t.w * t.h) as usize);
    for by in (0..t.h).step_by(b as usize) {
        for bx in (0..t.w).step_by(b as usize) {
            for y in by..(by + b).min(t.h) {
                for x in bx..(bx + b).min(t.w) {
                    order.push((x, y));
                }
            }
        }
    }
    order
}

/// Samples of one pixel that travel together in a batch: 16, one AVX-512 packet, so a packet's
/// rays span one pixel instead of 4 x 4 pixels (its footprint is 16 times smaller).
const SAMPLE_GROUP: u32 = 16;
const _: () = assert!(SAMPLE_GROUP <= crate::sample::raygen::MAX_GROUP);

/// Rays of one sample group in a batch: 16 pixels (a 4 x 4 block) at 16 samples.
const BATCH_RAYS: usize = 256;

/// Sample groups of the same pixels in one batch: up to 64 samples of a 4 x 4 pixel block,
/// 1024 rays, which the AVX-512 kernel walks down the tree as one group of 64 packets
/// (packet/frustum.rs), where four batches of 256 rays would walk it four times; the inner
/// nodes saved outweigh the tracer's buffers living in L2 rather than L1. The 8-lane kernels
/// keep groups of 16 packets (128 rays). The timings: results/performance.md.
const GROUPS_PER_BATCH: usize = 4;

/// A worker's buffers, kept from tile to tile by its loop in [`render`]: a tile allocates and
/// first-touches nothing once they have grown, and no result depends on what they held (every
/// buffer is overwritten before it is read, and the sums are reset per tile).
#[derive(Default)]
struct TileBuffers {
    tracer: Tracer,
    rays: CameraRays,
    out: Vec<DVec4>,
    xy: Vec<(u32, u32)>,
    sums: Vec<PixelSum>,
}

// Not inlined, so profilers and benches/instructions.sh can count a tile's work by its name.
#[inline(never)]
fn render_tile(scene: &Scene, t: &Tile, buffers: &mut TileBuffers) -> TileResult {
    let s = &scene.settings;
    let n = (t.w * t.h) as usize;
    let order = block_order(t);
    let TileBuffers {
        tracer,
        rays,
        out,
        xy,
        sums,
    } = buffers;
    // Sums in ray order; each pixel's samples are still added in sample-index order: groups of
    // sample indices in ascending order, and within a batch a pixel's samples in order.
    sums.clear();
    sums.resize(n, PixelSum::default());
    let cap = GROUPS_PER_BATCH * BATCH_RAYS.max(SAMPLE_GROUP as usize);
    // Every ray of a batch is generated before it is read, every result traced.
    out.resize(cap, DVec4::ZERO);
    // Ray i is Camera::ray at SamplerKind::offset's position, made a batch at a time in SIMD
    // lanes, bit for bit the same (raygen.rs).
    let raygen = RayGen::new(&scene.camera, s.sampler, s.spp, s.seed, Kernel::best());
    let mut counters = Counters::default();
    // The sample groups of each pixel (SAMPLE_GROUP samples each, the last one shorter), in
    // passes of up to GROUPS_PER_BATCH: a batch holds a pass's groups for the same pixels, one
    // group after another, so a pixel's samples are still added in index order.
    let pass_samples = SAMPLE_GROUP * GROUPS_PER_BATCH as u32;
    for pass in (0..s.spp).step_by(pass_samples as usize) {
        // On the stack: a pass's groups are built once per tile and pass.
        let gens: SmallVec<[(Group, usize); GROUPS_PER_BATCH]> =
            (pass..s.spp.min(pass + pass_samples))
                .step_by(SAMPLE_GROUP as usize)
                .map(|s0| {
                    let g = SAMPLE_GROUP.min(s.spp - s0);
                    (raygen.group(s0, g), g as usize)
                })
                .collect();
        // The first group is the widest: every group but the last has SAMPLE_GROUP samples.
        let chunk = (BATCH_RAYS / gens[0].1).max(1);
        for (c, pixels) in order.chunks(chunk).enumerate() {
            xy.clear();
            xy.extend(pixels.iter().map(|&(dx, dy)| (t.x0 + dx, t.y0 + dy)));
            rays.set_len(gens.iter().map(|(_, g)| pixels.len() * g).sum());
            let mut end = 0;
            for (group, g) in &gens {
                let start = end;
                end += pixels.len() * g;
                raygen.generate(group, xy, rays, start);
            }
            let out = &mut out[..end];
            tracer.trace_batch(scene, Rays::Camera(rays), out, &mut counters);
            let sums = &mut sums[c * chunk..c * chunk + pixels.len()];
            let mut end = 0;
            for (_, g) in &gens {
                let start = end;
                end += pixels.len() * g;
                PixelSum::add_rows(sums, &out[start..end], *g);
            }
        }
    }
    let mut pixels = vec![[0.0; 4]; n];
    for (&(x, y), sum) in order.iter().zip(sums.iter()) {
        pixels[(y * t.w + x) as usize] = sum.value();
    }
    TileResult {
        pixels,
        counters,
        discarded: sums.iter().map(|p| p.discarded as u64).sum(),
    }
}

/// The extra layers, from one ray through each pixel centre and its first visible surface
/// (culled back faces skipped). Misses: depth +inf, normals and uv 0, ids u32::MAX.
///
/// Channel names follow the conventions compositing tools read: OpenEXR's standard `Z` (depth)
/// and `id` (an object identifier) channel names, in Nuke's `depth` layer for Z; `N` and `Ng`
/// for the shading and geometric normals as RenderMan and Arnold name them; `uv.U`, `uv.V` as
/// Mitsuba 3's uv AOV writes them. scenes/README.md documents each layer.
fn layers(scene: &Scene) -> Vec<LayerData> {
    let cam = &scene.camera;
    let (w, h) = (cam.width, cam.height);
    let rows: Vec<Vec<Option<crate::shade::surface::Surface>>> = (0..h)
        .into_par_iter()
        // A row per job (no per-job state here), for the reason the tiles in `render` are
        // handed out one at a time.
        .with_max_len(1)
        .map(|y| {
            (0..w)
                .map(|x| first_surface(scene, &cam.ray(x as f64 + 0.5, y as f64 + 0.5)))
                .collect()
        })
        .collect();
    let surfs: Vec<_> = rows.into_iter().flatten().collect();
    let f = |g: &dyn Fn(&crate::shade::surface::Surface) -> f32, miss: f32| {
        Channel::F32(surfs.iter().map(|s| s.as_ref().map_or(miss, g)).collect())
    };
    let u = |g: &dyn Fn(&crate::shade::surface::Surface) -> u32| {
        Channel::U32(
            surfs
                .iter()
                .map(|s| s.as_ref().map_or(u32::MAX, g))
                .collect(),
        )
    };
    let xyz = |g: &dyn Fn(&crate::shade::surface::Surface) -> glam::DVec3| {
        ["X", "Y", "Z"]
            .into_iter()
            .enumerate()
            .map(|(i, name)| (name, f(&|s| g(s)[i] as f32, 0.0)))
            .collect::<Vec<_>>()
    };
    scene
        .settings
        .layers
        .iter()
        .map(|layer| match layer {
            Layer::Depth => LayerData {
                name: "depth",
                channels: vec![("Z", f(&|s| s.t as f32, f32::INFINITY))],
            },
            Layer::GeometricNormal => LayerData {
                name: "Ng",
                channels: xyz(&|s| s.ng),
            },
            Layer::ShadingNormal => LayerData {
                name: "N",
                channels: xyz(&|s| s.ns),
            },
            Layer::Uv => LayerData {
                name: "uv",
                channels: vec![
                    ("U", f(&|s| s.uv.x as f32, 0.0)),
                    ("V", f(&|s| s.uv.y as f32, 0.0)),
                ],
            },
            Layer::ObjectId => LayerData {
                name: "object_id",
                channels: vec![("id", u(&|s| s.object))],
            },
            Layer::TriangleId => LayerData {
                name: "triangle_id",
                channels: vec![(
                    "id",
                    u(&|s| {
                        if s.corners.is_some() {
                            s.face
                        } else {
                            u32::MAX
                        }
                    }),
                )],
            },
        })
        .collect()
}

/// The first surface a ray shows (skipping culled back faces), for layers and --debug-pixel.
pub fn first_surface(scene: &Scene, ray: &Ray) -> Option<crate::shade::surface::Surface> {
    let mut key = HitKey::START;
    loop {
        let hit = scene.geometry.intersect(ray, key);
        if !hit.is_hit() {
            return None;
        }
        let s = surface(scene, ray, &hit);
        if scene.settings.back_faces == BackFaces::Cull && !s.front {
            key = hit.key();
            continue;
        }
        return Some(s);
    }
}
