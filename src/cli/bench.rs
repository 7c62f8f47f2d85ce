//! `refshade bench`: a fixed set of scenes rendered end to end, with two timings each.
//!
//! ```text
//! refshade bench [--runs 5] [--threads N] [--only NAME] [--traversal auto] [--shading auto]
//!                 [--vs-mitsuba]
//! ```
//!
//! - **render**: the render alone, in this process, after one warm-up render: the median (and
//!   range) of `--runs` renders of the loaded scene.
//! - **process**: the whole process as a user runs it, `refshade render SCENE -o x.png --spp N
//!   --quiet` (load + BVH build + render + PNG write), started `--runs` times after one
//!   warm-up; wall time, and the child's peak resident memory from `wait4`'s `ru_maxrss`.
//!   The child gets the same `--bvh` and `--shading` as the renders in this process.
//! - `--vs-mitsuba` renders the same scenes with Mitsuba 3 in the same run: the exported scene
//!   (`refshade export`) through `benches/mitsuba_time.py --serve` (render alone, after a
//!   warm-up, in one Python process, each of its renders alternated with one of refshade's:
//!   `bench/mitsuba.rs`) and `tests/mitsuba/render.py` (the whole process), both with the
//!   independent sampler at the same spp, and prints the ratios (> 1: refshade is faster):
//!   of the medians, and per pair.
//!
//! The scenes are read relative to the repository root (`--root`, default the source tree the
//! binary was built from): benches/scenes/*.toml and scenes/default.toml. `--scene FILE` (with optional
//! `--spp`, `--width`, `--height`) times one scene instead, for scaling measurements. The
//! table is Markdown.

mod mitsuba;

use refshade::accel::bvh::BuildQuality;
use refshade::accel::traversal::Traversal;
use refshade::base::error::{Error, Result};
use refshade::film::image::Image;
use refshade::render::integrator::Kernels;
use refshade::render::tiles::{RenderOptions, render};
use refshade::scene::modes::SamplerKind;
use refshade::scene::resolved::Scene;
use refshade::shade::shade_lanes::ShadingKernel;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// One benchmark: a scene file rendered at `spp` samples per pixel.
#[derive(Clone, Debug)]
pub struct Case {
    pub name: &'static str,
    /// Relative to the repository root.
    pub scene: &'static str,
    pub spp: u32,
    /// A reference image of the same scene (EXR, relative to the repository root), if it has
    /// one: the report gives the render's error against it.
    pub reference: Option<&'static str>,
}

/// A scene of the user's instead of the fixed set (`--scene`), for scaling measurements.
#[derive(Clone, Debug)]
pub struct Custom {
    pub scene: PathBuf,
    pub spp: Option<u32>,
    pub width: Option<u32>,
    pub height: Option<u32>,
}

/// The fixed set: the headline sphere with and without shadows at 16 and 64 spp, the default
/// teapot, a translucent scene with three light types and shadows, and two cross-check scenes with
/// their Mitsuba references.
pub const CASES: [Case; 8] = [
    Case {
        name: "sphere100k",
        scene: "benches/scenes/sphere100k.toml",
        spp: 16,
        reference: None,
    },
    Case {
        name: "sphere100k",
        scene: "benches/scenes/sphere100k.toml",
        spp: 64,
        reference: None,
    },
    Case {
        name: "sphere100k_shadows",
        scene: "benches/scenes/sphere100k_shadows.toml",
        spp: 16,
        reference: None,
    },
    Case {
        name: "sphere100k_shadows",
        scene: "benches/scenes/sphere100k_shadows.toml",
        spp: 64,
        reference: None,
    },
    Case {
        name: "teapot",
        scene: "scenes/default.toml",
        spp: 16,
        reference: None,
    },
    Case {
        name: "translucent",
        scene: "benches/scenes/translucent.toml",
        spp: 16,
        reference: None,
    },
    // Two scenes of the Mitsuba cross-check (grid sampler, HDR, 128 x 96) against Mitsuba 3's
    // renders of the same 16 sample positions (tests/mitsuba/README.md): the error is rounding
    // only, except for shadow-edge samples that graze an occluder.
    Case {
        name: "multi_light_ref",
        scene: "tests/mitsuba/scenes/multi_light.toml",
        spp: 16,
        reference: Some("tests/mitsuba/refs/multi_light.grid4.exr"),
    },
    Case {
        name: "shadows_ref",
        scene: "tests/mitsuba/scenes/shadows.toml",
        spp: 16,
        reference: Some("tests/mitsuba/refs/shadows.grid4.exr"),
    },
];

#[derive(Clone, Debug)]
pub struct BenchOptions {
    pub root: PathBuf,
    pub runs: usize,
    pub threads: Option<usize>,
    /// Only cases whose name contains this.
    pub only: Option<String>,
    pub traversal: Traversal,
    /// The shading kernel of every refshade run (render alone and whole process).
    pub shading: ShadingKernel,
    /// The BVH preset of every refshade run (render alone and whole process).
    pub bvh: BuildQuality,
    pub vs_mitsuba: bool,
    /// Skip the whole-process timings.
    pub no_process: bool,
    /// The refshade executable for the whole-process runs.
    pub exe: PathBuf,
    /// Time this scene instead of the fixed set.
    pub custom: Option<Custom>,
}

/// Median, min and max of some timings, seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timing {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Timing {
    pub fn of(mut s: Vec<f64>) -> Timing {
        if s.is_empty() {
            return Timing::default();
        }
        s.sort_by(f64::total_cmp);
        let n = s.len();
        let median = if n % 2 == 1 {
            s[n / 2]
        } else {
            0.5 * (s[n / 2 - 1] + s[n / 2])
        };
        Timing {
            median,
            min: s[0],
            max: s[n - 1],
        }
    }

    fn cell(&self) -> String {
        format!("{:.3} ({:.3}-{:.3})", self.median, self.min, self.max)
    }

    /// [`Timing::cell`] for ratios.
    fn cell_ratio(&self) -> String {
        format!("{:.2} ({:.2}-{:.2})", self.median, self.min, self.max)
    }
}

/// Renders timed in pairs with Mitsuba's (bench/mitsuba.rs).
struct Paired {
    /// Mitsuba's render alone.
    theirs: Timing,
    /// Mitsuba's time over refshade's, pair by pair (> 1: refshade is faster).
    ratio: Timing,
}

/// The pause before each render timed in a pair. Mitsuba's process keeps a core busy for
/// about 20 ms after each render (its threads' CPU time from /proc/PID/task/*/schedstat in
/// 20 ms windows after a reply: 20.2-21.6 ms in the first window, none in the next nine), so a
/// refshade render started at once would share the machine with it. refshade's workers end
/// with the render. 100 ms lets either renderer start on a quiet machine.
const SETTLE: std::time::Duration = std::time::Duration::from_millis(100);

/// [`time_renders`] with each of the `runs` renders paired with one of `server`'s, the order
/// inside a pair alternating. When the server fails (to start or later), the error is
/// returned beside refshade's own timings, which finish alone.
fn time_pairs(
    scene: &Scene,
    opts: &RenderOptions,
    runs: usize,
    server: Result<mitsuba::Server>,
) -> Result<(Timing, Image, Result<Paired>)> {
    let (image, _) = render(scene, opts)?;
    let mut server = server;
    let (mut ours, mut theirs) = (Vec::new(), Vec::new());
    let timed = |ours: &mut Vec<f64>| -> Result<()> {
        std::thread::sleep(SETTLE);
        let start = Instant::now();
        render(scene, opts)?;
        ours.push(start.elapsed().as_secs_f64());
        Ok(())
    };
    for i in 0..runs {
        let Ok(s) = server.as_mut() else {
            timed(&mut ours)?;
            continue;
        };
        let first_theirs = i % 2 == 1;
        let mut theirs_once = || {
            std::thread::sleep(SETTLE);
            s.render().map(|t| theirs.push(t))
        };
        let outcome = if first_theirs {
            let r = theirs_once();
            timed(&mut ours)?;
            r
        } else {
            timed(&mut ours)?;
            theirs_once()
        };
        if let Err(e) = outcome {
            server = Err(e);
        }
    }
    let paired = server.map(|_| Paired {
        ratio: Timing::of(theirs.iter().zip(&ours).map(|(t, o)| t / o).collect()),
        theirs: Timing::of(theirs),
    });
    Ok((Timing::of(ours), image, paired))
}

/// A table cell: `f` of the figure, or "-" when it was not measured (`--no-process`).
fn cell<T>(x: Option<T>, f: impl Fn(T) -> String) -> String {
    x.map_or_else(|| "-".to_string(), f)
}

/// One finished child process: wall seconds and peak resident set, bytes.
#[derive(Clone, Copy, Debug)]
pub struct ProcessRun {
    pub seconds: f64,
    pub peak_bytes: u64,
    pub success: bool,
}

/// Runs `cmd` to completion and reads its own resource usage with `wait4` (so the peak is this
/// child's, not the largest of all children so far as `getrusage(RUSAGE_CHILDREN)` reports).
pub fn run_process(cmd: &mut Command) -> std::io::Result<ProcessRun> {
    cmd.stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    let start = Instant::now();
    let child = cmd.spawn()?;
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value; wait4 fills it in.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our unreaped child; status and usage point to live locals. The Child is
    // forgotten afterwards so it never waits on the reaped pid.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let seconds = start.elapsed().as_secs_f64();
    std::mem::forget(child);
    if r != pid {
        return Err(std::io::Error::last_os_error());
    }
    Ok(ProcessRun {
        seconds,
        // Linux reports ru_maxrss in kilobytes.
        peak_bytes: usage.ru_maxrss as u64 * 1024,
        success: libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
    })
}

/// Peak resident memory of this process so far (VmHWM), bytes; 0 where /proc is missing.
pub fn own_peak_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// Loads `path` with `spp` samples (a centre-sampled scene becomes jittered, as `--spp` does on
/// the command line) and the size given.
pub fn load(
    path: &Path,
    spp: u32,
    size: (Option<u32>, Option<u32>),
    bvh: BuildQuality,
) -> Result<Scene> {
    let mut scene = Scene::load_with(path, bvh)?;
    if size.0.is_some() || size.1.is_some() {
        let c = &scene.camera;
        scene.camera = c
            .with_size(size.0.unwrap_or(c.width), size.1.unwrap_or(c.height))
            .map_err(Error::usage)?;
    }
    let s = &mut scene.settings;
    s.spp = spp;
    if spp > 1 && s.sampler == SamplerKind::Center {
        s.sampler = SamplerKind::Jittered;
    }
    s.sampler
        .check_spp(spp)
        .map_err(|e| Error::usage(format!("{}: {e}", path.display())))?;
    Ok(scene)
}

/// `runs` renders after one warm-up; the render times and the warm-up's image.
pub fn time_renders(scene: &Scene, opts: &RenderOptions, runs: usize) -> Result<(Timing, Image)> {
    let (image, _) = render(scene, opts)?;
    let mut t = Vec::new();
    for _ in 0..runs {
        let start = Instant::now();
        render(scene, opts)?;
        t.push(start.elapsed().as_secs_f64());
    }
    Ok((Timing::of(t), image))
}

/// A render's error against a reference of the same size: RMSE and the largest difference
/// over the premultiplied linear RGB channels of every pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageError {
    pub rmse: f64,
    pub max_abs: f64,
}

impl ImageError {
    pub fn between(image: &Image, reference: &Image) -> std::result::Result<ImageError, String> {
        if (image.width, image.height) != (reference.width, reference.height) {
            return Err(format!(
                "reference is {}x{}, the render {}x{}",
                reference.width, reference.height, image.width, image.height
            ));
        }
        let (mut sq, mut max_abs) = (0.0f64, 0.0f64);
        for (a, b) in image.pixels.iter().zip(&reference.pixels) {
            for c in 0..3 {
                let d = f64::from(a[c]) - f64::from(b[c]);
                sq += d * d;
                max_abs = max_abs.max(d.abs());
            }
        }
        let n = 3.0 * image.pixels.len() as f64;
        Ok(ImageError {
            rmse: (sq / n).sqrt(),
            max_abs,
        })
    }
}

/// `runs` whole-process runs of `cmd()` after one warm-up: wall times and the largest peak.
fn time_processes(mut cmd: impl FnMut() -> Command, runs: usize) -> Result<(Timing, u64)> {
    let mut t = Vec::new();
    let mut peak = 0;
    for i in 0..=runs {
        let mut c = cmd();
        let r = run_process(&mut c)
            .map_err(|e| Error::runtime(None, format!("cannot run {c:?}: {e}")))?;
        if !r.success {
            return Err(Error::runtime(None, format!("{c:?} failed")));
        }
        if i > 0 {
            t.push(r.seconds);
            peak = peak.max(r.peak_bytes);
        }
    }
    Ok((Timing::of(t), peak))
}

/// What one table row renders: name, scene path, spp, width, height (None: the scene's).
/// Name, scene file, spp, width, height and reference image of one row.
type Row = (
    String,
    PathBuf,
    Option<u32>,
    Option<u32>,
    Option<u32>,
    Option<PathBuf>,
);

/// Runs the benchmark and returns the Markdown report.
pub fn run(opts: &BenchOptions) -> Result<String> {
    // The kernels that run here (one the CPU lacks replaced), which the report and the child
    // processes name.
    let kernels = Kernels {
        traversal: opts.traversal,
        shading: opts.shading,
    }
    .runnable();
    let shading = kernels.shading;
    let ropts = RenderOptions {
        threads: opts.threads,
        kernels,
        ..RenderOptions::default()
    };
    let mut report = String::new();
    report.push_str(&format!(
        "traversal: {}, shading: {}, BVH preset: {}, threads: {}, runs: {} \
         (after one warm-up)\n\n",
        opts.traversal.resolve().name(),
        shading.name(),
        opts.bvh.name(),
        opts.threads.map_or_else(
            || rayon::current_num_threads().to_string(),
            |n| n.to_string()
        ),
        opts.runs
    ));
    let mut header = "| scene | resolution | spp | triangles | load + build s | render s, median (range) | M samples/s | process s, median (range) | peak MB | error vs reference, RMSE / max |".to_string();
    let mut rule = "|---|---|---|---|---|---|---|---|---|---|".to_string();
    if opts.vs_mitsuba {
        header.push_str(
            " Mitsuba render s | Mitsuba process s | render ratio | process ratio | \
             render ratio per pair, median (range) |",
        );
        rule.push_str("---|---|---|---|---|");
    }
    report.push_str(&header);
    report.push('\n');
    report.push_str(&rule);
    report.push('\n');
    eprintln!("{header}");
    let cases: Vec<Row> = match &opts.custom {
        Some(c) => vec![(
            c.scene
                .file_stem()
                .map_or("scene".into(), |s| s.to_string_lossy().into_owned()),
            c.scene.clone(),
            c.spp,
            c.width,
            c.height,
            None,
        )],
        None => CASES
            .iter()
            .filter(|c| {
                opts.only
                    .as_ref()
                    .is_none_or(|o| c.name.contains(o.as_str()))
            })
            .map(|c| {
                (
                    c.name.to_string(),
                    opts.root.join(c.scene),
                    Some(c.spp),
                    None,
                    None,
                    c.reference.map(|r| opts.root.join(r)),
                )
            })
            .collect(),
    };
    if cases.is_empty() {
        let mut names: Vec<&str> = CASES.iter().map(|c| c.name).collect();
        names.dedup();
        return Err(Error::usage(format!(
            "--only {}: no benchmark scene's name contains it; the scenes are: {}",
            opts.only.as_deref().unwrap_or(""),
            names.join(", ")
        )));
    }
    if let Some((_, missing, ..)) = cases.iter().find(|c| !c.1.is_file()) {
        return Err(Error::usage(format!(
            "{}: no such scene file: give --root the directory of the refshade repository \
             (where benches/scenes/ and scenes/ are; default: {})",
            missing.display(),
            env!("CARGO_MANIFEST_DIR")
        )));
    }
    let tmp = std::env::temp_dir().join(format!("refshade-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)
        .map_err(|e| Error::runtime(Some(&tmp), format!("cannot create: {e}")))?;
    // Phase 1, before this process has loaded any scene: every child process. A child's
    // ru_maxrss starts from its parent's high-water mark (Linux carries it over exec), so the
    // parent must stay small while the children run.
    let mut children = Vec::new();
    for (name, path, spp, width, height, _) in &cases {
        let spp = match spp {
            Some(n) => *n,
            None => refshade::scene::scene_file::parse(
                &std::fs::read_to_string(path)
                    .map_err(|e| Error::input(path, format!("cannot read: {e}")))?,
            )
            .map_err(|e| Error::input(path, e))?
            .render
            .spp
            .unwrap_or(1),
        };
        let png = tmp.join(format!("{name}-{spp}.png"));
        let size_args = |c: &mut Command| {
            if let Some(w) = width {
                c.args(["--width", &w.to_string()]);
            }
            if let Some(h) = height {
                c.args(["--height", &h.to_string()]);
            }
        };
        let (process, peak) = if opts.no_process {
            (None, None)
        } else {
            time_processes(
                || {
                    let mut c = Command::new(&opts.exe);
                    c.arg("render").arg(path).arg("-o").arg(&png).args([
                        "--spp",
                        &spp.to_string(),
                        "--quiet",
                        "--bvh",
                        opts.bvh.name(),
                        "--shading",
                        shading.name(),
                    ]);
                    if let Some(n) = opts.threads {
                        c.args(["--threads", &n.to_string()]);
                    }
                    size_args(&mut c);
                    c
                },
                opts.runs,
            )
            .map(|(t, p)| (Some(t), Some(p)))?
        };
        let mitsuba_result = if opts.vs_mitsuba {
            let json = tmp.join(format!("{name}.json"));
            let out = Command::new(&opts.exe)
                .arg("export")
                .arg(path)
                .arg("-o")
                .arg(&json)
                .status();
            if !matches!(out, Ok(s) if s.success()) {
                return Err(Error::runtime(Some(path), "refshade export failed"));
            }
            // Mitsuba renders HDR only (tests/mitsuba/README.md): time it unclamped (the clamp
            // itself costs refshade nothing measurable). Edited by a child, so this process
            // stays small.
            let mut hdr = Command::new("python3");
            hdr.arg(opts.root.join("benches/mitsuba_time.py"))
                .arg(&json)
                .arg("--hdr")
                .arg(&json);
            if let Some(w) = width {
                hdr.args(["--width", &w.to_string()]);
            }
            if let Some(h) = height {
                hdr.args(["--height", &h.to_string()]);
            }
            if !matches!(hdr.status(), Ok(s) if s.success()) {
                return Err(Error::runtime(Some(&json), "mitsuba_time.py --hdr failed"));
            }
            let exr = tmp.join(format!("{name}-{spp}-mitsuba.exr"));
            let process = if opts.no_process {
                Ok(None)
            } else {
                mitsuba::process(&opts.root, &json, &exr, spp, opts.runs).map(Some)
            };
            Some((json, process))
        } else {
            None
        };
        children.push((spp, process, peak, mitsuba_result));
    }
    let floor = own_peak_bytes();

    // Phase 2: the renders in this process.
    for ((name, path, _, width, height, reference), (spp, process, peak, m)) in
        cases.iter().zip(children)
    {
        let start = Instant::now();
        let scene = load(path, spp, (*width, *height), opts.bvh)?;
        let load_s = start.elapsed().as_secs_f64();
        let cam = &scene.camera;
        let samples = cam.width as f64 * cam.height as f64 * spp as f64;
        // Mitsuba's render alone, alternated with refshade's (bench/mitsuba.rs).
        let (r, image, theirs) = match m {
            None => {
                let (r, image) = time_renders(&scene, &ropts, opts.runs)?;
                (r, image, None)
            }
            Some((json, process)) => {
                let log = tmp.join(format!("{name}-{spp}-mitsuba.log"));
                let server = mitsuba::Server::start(&opts.root, &json, spp, log);
                let (r, image, paired) = time_pairs(&scene, &ropts, opts.runs, server)?;
                (r, image, Some(paired.and_then(|p| Ok((p, process?)))))
            }
        };
        let error = match reference {
            None => "-".to_string(),
            Some(file) => {
                let e = refshade::film::output::read_exr_rgba(file).and_then(|reference| {
                    ImageError::between(&image, &reference)
                        .map_err(|e| Error::runtime(Some(file), e))
                })?;
                format!("{:.2e} / {:.2e}", e.rmse, e.max_abs)
            }
        };
        let mut row = format!(
            "| {} | {}x{} | {} | {} | {:.3} | {} | {:.1} | {} | {} | {} |",
            name,
            cam.width,
            cam.height,
            spp,
            scene.geometry.triangle_count(),
            load_s,
            r.cell(),
            samples / r.median / 1e6,
            cell(process, |t| t.cell()),
            cell(peak, |p| format!("{:.0}", p as f64 / (1 << 20) as f64)),
            error
        );
        match theirs {
            Some(Ok((p, process_m))) => row.push_str(&format!(
                " {} | {} | {:.2} | {} | {} |",
                p.theirs.cell(),
                cell(process_m, |t| t.cell()),
                p.theirs.median / r.median,
                cell(process_m.zip(process), |(theirs, ours)| format!(
                    "{:.2}",
                    theirs.median / ours.median
                )),
                p.ratio.cell_ratio(),
            )),
            Some(Err(e)) => {
                let e = e.to_string();
                let last = e.lines().last().unwrap_or("").to_string();
                row.push_str(&format!(" not measured: {last} | | | | |"));
            }
            None => {}
        }
        eprintln!("{row}");
        report.push_str(&row);
        report.push('\n');
    }
    report.push_str(&format!(
        "
peak MB: the child's ru_maxrss; it cannot read below this process's own peak while \
         the children ran, {:.0} MB.\n",
        floor as f64 / (1 << 20) as f64
    ));
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_error_is_rmse_and_max_over_rgb() {
        // Two pixels; differences in RGB 0.3, 0, 0 and 0, 0, 0.4 (alpha differs and is
        // ignored): RMSE = sqrt((0.09 + 0.16) / 6), max 0.4.
        let mut a = Image::new(2, 1);
        let mut b = Image::new(2, 1);
        a.pixels = vec![[0.5, 0.2, 0.1, 1.0], [0.0, 0.0, 0.6, 1.0]];
        b.pixels = vec![[0.2, 0.2, 0.1, 0.0], [0.0, 0.0, 0.2, 1.0]];
        let e = ImageError::between(&a, &b).unwrap();
        // f32 inputs: their differences carry f32 rounding of the stored values (~3e-8).
        const F32_INPUTS: f64 = 1e-7;
        assert!(
            (e.rmse - (0.25f64 / 6.0).sqrt()).abs() < F32_INPUTS,
            "{e:?}"
        );
        assert!((e.max_abs - 0.4).abs() < F32_INPUTS, "{e:?}");
        assert!(ImageError::between(&a, &Image::new(1, 2)).is_err());
    }
}
