//! Mitsuba 3 beside `refshade bench`: its whole process (`tests/mitsuba/render.py`, timed in
//! phase 1 with refshade's own children) and its render alone, from a `benches/mitsuba_time.py
//! --serve` child that renders once per request, so the bench can alternate one refshade render
//! with one Mitsuba render.
//!
//! Why in pairs: this machine's load drifts within seconds (another tenant's work, which the
//! guest cannot see). Timed one block after the other, minutes apart, the two medians meet
//! different loads, and their ratio swings widely from run to run (results/performance.md).
//! Alternated, each pair meets the same load, and the median of the pair ratios is the
//! comparison; the order inside a pair alternates too, so neither renderer always runs first
//! after the other one has filled the caches.

use super::{Timing, time_processes};
use refshade::base::error::{Error, Result};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

/// Mitsuba's whole process for one case, `runs` times after a warm-up.
pub(super) fn process(
    root: &Path,
    json: &Path,
    exr: &Path,
    spp: u32,
    runs: usize,
) -> Result<Timing> {
    let (t, _) = time_processes(
        || {
            let mut c = Command::new("python3");
            c.arg(root.join("tests/mitsuba/render.py"))
                .arg(json)
                .arg("-o")
                .arg(exr)
                .args(["--spp", &spp.to_string(), "--sampler", "independent"]);
            c
        },
        runs,
    )?;
    Ok(t)
}

/// A `mitsuba_time.py --serve` child with its scene built and warmed up.
pub(super) struct Server {
    child: Child,
    /// Closed (None) on drop, which ends the child's loop.
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    /// The child's standard error, for the message when it fails.
    log: PathBuf,
}

impl Server {
    /// Starts the server for the exported scene `json` at `spp` and waits until it has
    /// rendered its warm-up (which also compiles Mitsuba's kernels).
    pub(super) fn start(root: &Path, json: &Path, spp: u32, log: PathBuf) -> Result<Server> {
        let err = std::fs::File::create(&log)
            .map_err(|e| Error::runtime(Some(&log), format!("cannot create: {e}")))?;
        let mut child = Command::new("python3")
            .arg(root.join("benches/mitsuba_time.py"))
            .arg(json)
            .args(["--spp", &spp.to_string(), "--serve"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(err)
            .spawn()
            .map_err(|e| Error::runtime(None, format!("cannot run python3: {e}")))?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            return Err(Error::runtime(None, "mitsuba_time.py: no pipes"));
        };
        let mut server = Server {
            child,
            stdin: Some(stdin),
            stdout: BufReader::new(stdout),
            log,
        };
        let ready = server.reply()?;
        if ready["ready"].as_bool() != Some(true) {
            return Err(server.failed(&format!("expected ready, got {ready}")));
        }
        Ok(server)
    }

    /// Seconds of one Mitsuba render alone.
    pub(super) fn render(&mut self) -> Result<f64> {
        let sent = self
            .stdin
            .as_mut()
            .map(|s| s.write_all(b"render\n").and_then(|()| s.flush()));
        if !matches!(sent, Some(Ok(()))) {
            return Err(self.failed("cannot send a request"));
        }
        let reply = self.reply()?;
        match reply["seconds"].as_f64() {
            Some(s) if s.is_finite() && s > 0.0 => Ok(s),
            _ => Err(self.failed(&format!("expected seconds, got {reply}"))),
        }
    }

    /// The child's next line, as JSON.
    fn reply(&mut self) -> Result<serde_json::Value> {
        let mut line = String::new();
        match self.stdout.read_line(&mut line) {
            Ok(n) if n > 0 => serde_json::from_str(&line)
                .map_err(|e| self.failed(&format!("unreadable reply {line:?}: {e}"))),
            _ => Err(self.failed("ended without a reply")),
        }
    }

    /// An error naming what went wrong and the last line the child wrote to its stderr.
    fn failed(&self, what: &str) -> Error {
        let log = std::fs::read_to_string(&self.log).unwrap_or_default();
        let last = log
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("");
        Error::runtime(
            None,
            format!("benches/mitsuba_time.py --serve: {what}; its stderr ends: {last}"),
        )
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        // End of input ends the serve loop.
        self.stdin = None;
        let _ = self.child.wait();
    }
}
