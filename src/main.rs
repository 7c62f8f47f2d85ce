//! The `refshade` command line.

mod cli;

use clap::{Parser, Subcommand};
use refshade::accel::bvh::BuildQuality;
use refshade::base::error::{Error, Result};
use refshade::film::output::{self, Encoding8};
use refshade::render::integrator::Kernels;
use refshade::render::tiles::{RenderOptions, render};
use refshade::scene::camera::MAX_IMAGE_SIDE;
use refshade::scene::resolved::Scene;
use refshade::shade::shade_lanes::ShadingKernel;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "refshade",
    version,
    about = "A reference renderer for the classic OpenGL shading pipeline"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene file to an image (.png: 8-bit sRGB; .exr: float32 linear).
    Render(RenderArgs),
    /// Write the resolved scene (defaults filled in, world space) as JSON for the cross-checks.
    Export {
        /// The scene file (TOML, see scenes/README.md).
        scene: PathBuf,
        /// Output JSON file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Time a fixed set of scenes end to end (render alone and whole process), optionally
    /// beside Mitsuba 3; prints a Markdown table.
    Bench(BenchArgs),
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Timed runs per figure, after one warm-up.
    #[arg(long, default_value_t = 5, value_parser = int_in(1, MAX_RUNS), allow_negative_numbers = true)]
    runs: usize,
    /// Worker threads (default: one per core).
    #[arg(long, value_parser = int_in(1, MAX_THREADS), allow_negative_numbers = true)]
    threads: Option<usize>,
    /// Only the scenes whose name contains this.
    #[arg(long)]
    only: Option<String>,
    /// Batch traversal: auto, scalar, packet8, avx2x8 or avx512x16 (the image does not
    /// depend on it; the whole-process runs always use auto).
    #[arg(long, default_value = "auto")]
    traversal: String,
    /// Shading of Phong and faceted mesh hits: auto, scalar, portable, avx2 or avx512 (the
    /// image does not depend on it; the whole-process runs get the same kernel).
    #[arg(long, default_value = "auto")]
    shading: String,
    /// BVH build preset: very_fast, fast, medium or slow (the image does not depend on it).
    #[arg(long, default_value = BuildQuality::default().name())]
    bvh: String,
    /// Also render every scene with Mitsuba 3 (tests/mitsuba) and print the ratios.
    #[arg(long)]
    vs_mitsuba: bool,
    /// Skip the whole-process timings.
    #[arg(long)]
    no_process: bool,
    /// The repository root, where benches/scenes and scenes/ are (default: the source tree
    /// this binary was built from, so the bench runs from any directory).
    #[arg(long, default_value = env!("CARGO_MANIFEST_DIR"))]
    root: PathBuf,
    /// Also write the table to this file.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Time this scene file instead of the fixed set.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// With --scene: samples per pixel (default: the scene's).
    #[arg(long, requires = "scene", value_parser = int_in(1, u32::MAX), allow_negative_numbers = true)]
    spp: Option<u32>,
    /// With --scene: image width.
    #[arg(long, requires = "scene", value_parser = int_in(1, MAX_IMAGE_SIDE), allow_negative_numbers = true)]
    width: Option<u32>,
    /// With --scene: image height.
    #[arg(long, requires = "scene", value_parser = int_in(1, MAX_IMAGE_SIDE), allow_negative_numbers = true)]
    height: Option<u32>,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// The scene file (TOML, see scenes/README.md).
    scene: PathBuf,
    /// Output image; the extension chooses the format. Default: the scene's name with .png in
    /// the current directory.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Samples per pixel (overrides render.spp). With the default centre sampler, more than
    /// one sample switches to the jittered sampler.
    #[arg(long, value_parser = int_in(1, u32::MAX), allow_negative_numbers = true)]
    spp: Option<u32>,
    /// Image width in pixels (overrides camera.width).
    #[arg(long, value_parser = int_in(1, MAX_IMAGE_SIDE), allow_negative_numbers = true)]
    width: Option<u32>,
    /// Image height in pixels (overrides camera.height).
    #[arg(long, value_parser = int_in(1, MAX_IMAGE_SIDE), allow_negative_numbers = true)]
    height: Option<u32>,
    /// Worker threads (default: one per core). The image does not depend on it.
    #[arg(long, value_parser = int_in(1, MAX_THREADS), allow_negative_numbers = true)]
    threads: Option<usize>,
    /// Sampler seed (overrides render.seed).
    #[arg(long, value_parser = int_in(0, u64::MAX), allow_negative_numbers = true)]
    seed: Option<u64>,
    /// Sampler: center, grid, jittered or random (overrides render.sampler).
    #[arg(long)]
    sampler: Option<String>,
    /// BVH build preset: very_fast, fast, medium or slow (the image does not depend on it).
    #[arg(long, default_value = BuildQuality::default().name())]
    bvh: String,
    /// Shading of Phong and faceted mesh hits: auto, scalar (one hit at a time, the oracle),
    /// portable, avx2 or avx512 (16 hits in f64 lanes). The image does not depend on it.
    #[arg(long, default_value = "auto")]
    shading: String,
    /// Tile side in pixels. The image does not depend on it.
    #[arg(long, default_value_t = 16, value_parser = int_in(1, MAX_IMAGE_SIDE), allow_negative_numbers = true)]
    tile_size: u32,
    /// PNG values stored linearly (as a non-sRGB OpenGL framebuffer) instead of sRGB-encoded.
    #[arg(long)]
    linear_png: bool,
    /// Print everything about the ray through pixel X,Y instead of rendering.
    #[arg(long, value_name = "X,Y")]
    debug_pixel: Option<String>,
    /// No progress bar and no summary (warnings and errors are still printed).
    #[arg(long)]
    quiet: bool,
}

/// Most worker threads: far beyond the cores of the machines refshade runs on, and each
/// thread reserves a stack, so a mistyped count fails here rather than in thread creation.
const MAX_THREADS: usize = 1024;

/// Most timed runs per figure of the bench: 10,000 runs of the shortest figure (0.07 s) are
/// already twelve minutes.
const MAX_RUNS: usize = 10_000;

/// A command-line integer in `[lo, hi]`; anything else (a negative number, a fraction, a
/// number out of range) gets the one message stating the range. With
/// `allow_negative_numbers`, "-3" reaches it instead of being taken for a flag.
fn int_in<T>(lo: T, hi: T) -> impl Fn(&str) -> std::result::Result<T, String> + Clone
where
    T: std::str::FromStr + PartialOrd + Copy + std::fmt::Display + Send + Sync + 'static,
{
    move |s: &str| match s.parse::<T>() {
        Ok(v) if lo <= v && v <= hi => Ok(v),
        _ => Err(format!("must be an integer in [{lo}, {hi}]")),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => run_render(args),
        Command::Export { scene, output } => run_export(&scene, &output),
        Command::Bench(args) => run_bench(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("refshade: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

fn run_render(a: RenderArgs) -> Result<()> {
    let out = a.output.clone().unwrap_or_else(|| {
        let stem = a
            .scene
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned());
        PathBuf::from(format!("{}.png", stem.unwrap_or_else(|| "render".into())))
    });
    // Check the output and the kernel before the (possibly long) load and render.
    output::check_writable(&out)?;
    let kernel = shading_kernel(&a.shading)?;
    let mut scene = Scene::load_with(&a.scene, bvh_quality(&a.bvh)?)?;
    apply_overrides(&mut scene, &a)?;
    for w in &scene.warnings {
        eprintln!("refshade: warning: {w}");
    }
    if let Some(xy) = &a.debug_pixel {
        let (x, y) = parse_xy(xy, &scene)?;
        print!("{}", refshade::render::debug_pixel::describe(&scene, x, y));
        return Ok(());
    }
    let opts = RenderOptions {
        threads: a.threads,
        tile_size: a.tile_size,
        progress: !a.quiet,
        kernels: Kernels {
            shading: kernel,
            ..Kernels::default()
        },
    };
    let (image, stats) = render(&scene, &opts)?;
    let enc = if a.linear_png {
        Encoding8::Linear
    } else {
        Encoding8::Srgb
    };
    output::write(&image, &out, enc)?;
    if !a.quiet {
        eprintln!(
            "refshade: {} -> {}: {}",
            a.scene.display(),
            out.display(),
            stats.summary()
        );
    }
    Ok(())
}

fn apply_overrides(scene: &mut Scene, a: &RenderArgs) -> Result<()> {
    let s = &mut scene.settings;
    if let Some(name) = &a.sampler {
        s.sampler = refshade::scene::modes::SamplerKind::NAMES
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, k)| *k)
            .ok_or_else(|| {
                Error::usage(format!(
                    "--sampler {name}: not one of center, grid, jittered, random"
                ))
            })?;
    }
    if let Some(spp) = a.spp {
        s.spp = spp;
        // A larger --spp on a scene that used the default centre sampler means "supersample".
        if spp > 1
            && a.sampler.is_none()
            && s.sampler == refshade::scene::modes::SamplerKind::Center
        {
            s.sampler = refshade::scene::modes::SamplerKind::Jittered;
        }
    }
    s.sampler
        .check_spp(s.spp)
        .map_err(|e| Error::usage(format!("--spp / --sampler: {e}")))?;
    if let Some(seed) = a.seed {
        s.seed = seed;
    }
    if a.width.is_some() || a.height.is_some() {
        let c = &scene.camera;
        scene.camera = c
            .with_size(a.width.unwrap_or(c.width), a.height.unwrap_or(c.height))
            .map_err(|e| Error::usage(format!("--width / --height: {e}")))?;
    }
    Ok(())
}

fn shading_kernel(name: &str) -> Result<ShadingKernel> {
    ShadingKernel::choose(name).map_err(|e| Error::usage(format!("--shading {name}: {e}")))
}

fn bvh_quality(name: &str) -> Result<BuildQuality> {
    BuildQuality::from_name(name).ok_or_else(|| {
        Error::usage(format!(
            "--bvh {name}: not one of very_fast, fast, medium, slow"
        ))
    })
}

fn parse_xy(s: &str, scene: &Scene) -> Result<(u32, u32)> {
    let bad = || {
        Error::usage(format!(
            "--debug-pixel {s}: expected X,Y with 0 <= X < {} and 0 <= Y < {}",
            scene.camera.width, scene.camera.height
        ))
    };
    let (x, y) = s.split_once(',').ok_or_else(bad)?;
    let x: u32 = x.trim().parse().map_err(|_| bad())?;
    let y: u32 = y.trim().parse().map_err(|_| bad())?;
    if x >= scene.camera.width || y >= scene.camera.height {
        return Err(bad());
    }
    Ok((x, y))
}

fn run_export(scene: &Path, out: &Path) -> Result<()> {
    output::check_creatable(out)?;
    let scene = Scene::load(scene)?;
    let json = refshade::scene::export::resolved_json(&scene);
    let text = serde_json::to_string(&json)
        .map_err(|e| Error::runtime(Some(out), format!("cannot encode JSON: {e}")))?;
    let tmp = out.with_extension("json.partial");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, out))
        .map_err(|e| Error::runtime(Some(out), format!("cannot write: {e}")))
}

fn run_bench(a: BenchArgs) -> Result<()> {
    let traversal = refshade::accel::traversal::Traversal::choose(&a.traversal)
        .map_err(|e| Error::usage(format!("--traversal {}: {e}", a.traversal)))?;
    let shading = shading_kernel(&a.shading)?;
    if let Some(out) = &a.output {
        output::check_creatable(out)?;
    }
    let exe = std::env::current_exe()
        .map_err(|e| Error::runtime(None, format!("cannot find this executable: {e}")))?;
    let opts = cli::bench::BenchOptions {
        root: a.root,
        runs: a.runs,
        threads: a.threads,
        only: a.only,
        traversal,
        shading,
        bvh: bvh_quality(&a.bvh)?,
        vs_mitsuba: a.vs_mitsuba,
        no_process: a.no_process,
        exe,
        custom: a.scene.map(|scene| cli::bench::Custom {
            scene,
            spp: a.spp,
            width: a.width,
            height: a.height,
        }),
    };
    let report = cli::bench::run(&opts)?;
    print!("{report}");
    if let Some(out) = a.output {
        std::fs::write(&out, &report)
            .map_err(|e| Error::runtime(Some(&out), format!("cannot write: {e}")))?;
    }
    Ok(())
}
