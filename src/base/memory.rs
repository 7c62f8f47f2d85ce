//! Memory: what the process may still allocate, and what a mesh or an image will need, so that
//! what cannot fit is refused with a message before it is allocated (a failed allocation in
//! Rust aborts the process). The estimates come from peak memory measured for two sizes; the
//! largest buffers are also reserved fallibly ([`try_vec`]), so an estimate that is a little
//! off still ends in an error rather than an abort.

use std::path::Path;

/// Peak memory per triangle of a mesh, all stages together (the mesh in object and world
/// space, vertex normals, the accelerator's triangle table and its BVH). Measured with
/// `/usr/bin/time -v refshade render` on the teapot at 64 x 64 pixels and 1 spp: tessellation
/// 128 (1,048,576 triangles) peaked at 428,040 kB, 256 (4,194,304 triangles) at 1,513,220 kB,
/// so 353 bytes per triangle, rounded up.
pub const BYTES_PER_TRIANGLE: u64 = 360;

/// Peak memory per pixel of the image without layers (the film, the tiles' results and the copy
/// the encoder writes). Measured as above on the unit sphere at 1 spp: 1024 x 1024 and
/// 2048 x 2048 pixels peaked at 39,056 and 138,772 kB for PNG (32.5 bytes per pixel), at
/// 42,512 and 144,428 kB for EXR (33.2 bytes per pixel); rounded up.
pub const BYTES_PER_PIXEL: u64 = 34;

/// Peak memory per pixel added by the EXR layers, whichever are asked for (every pixel's first
/// surface is kept until the layers are made). Measured as above with all six layers: 379,264
/// and 1,498,780 kB (364 bytes per pixel), less [`BYTES_PER_PIXEL`].
pub const LAYER_BYTES_PER_PIXEL: u64 = 331;

/// How much more memory the process may use, and which limit says so.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Available {
    pub bytes: u64,
    pub limit: &'static str,
}

/// The lowest headroom among the address-space and data-segment limits (`ulimit -v`,
/// `ulimit -d`), the cgroup's memory.max and the system's MemAvailable; None where none of
/// them can be read (not Linux).
pub fn available() -> Option<Available> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let mut candidates = Vec::new();
    for (resource, field, limit) in [
        (
            libc::RLIMIT_AS,
            "VmSize",
            "the address-space limit (ulimit -v)",
        ),
        (
            libc::RLIMIT_DATA,
            "VmData",
            "the data-segment limit (ulimit -d)",
        ),
    ] {
        if let (Some(max), Some(used)) = (rlimit(resource), status_kb(&status, field)) {
            candidates.push(Available {
                bytes: max.saturating_sub(used * 1024),
                limit,
            });
        }
    }
    if let Some(bytes) = cgroup_headroom() {
        candidates.push(Available {
            bytes,
            limit: "the cgroup's memory.max",
        });
    }
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    if let Some(kb) = status_kb(&meminfo, "MemAvailable") {
        candidates.push(Available {
            bytes: kb * 1024,
            limit: "the system's available memory (MemAvailable)",
        });
    }
    candidates.into_iter().min_by_key(|a| a.bytes)
}

/// Checks that `need` bytes fit in what [`available`] reports; the error says how much is
/// needed, how much is available and which limit binds.
pub fn check(need: u64) -> std::result::Result<(), String> {
    match available() {
        Some(a) if need > a.bytes => Err(format!(
            "needs about {} of memory, but about {} is available ({})",
            size(need),
            size(a.bytes),
            a.limit
        )),
        _ => Ok(()),
    }
}

/// A vector of `len` copies of `value`, or an error naming `what` when the memory cannot be had.
pub fn try_vec<T: Clone>(len: usize, value: T, what: &str) -> std::result::Result<Vec<T>, String> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| {
        format!(
            "cannot allocate {} for {what}: not enough memory",
            size(len as u64 * std::mem::size_of::<T>() as u64)
        )
    })?;
    v.resize(len, value);
    Ok(v)
}

/// Bytes for people: decimal megabytes or gigabytes.
pub fn size(bytes: u64) -> String {
    if bytes >= 1_000_000_000 {
        format!("{:.1} GB", bytes as f64 / 1e9)
    } else {
        format!("{:.0} MB", bytes as f64 / 1e6)
    }
}

fn rlimit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes the struct it is given and nothing else.
    let ok = unsafe { libc::getrlimit(resource, &mut r) } == 0;
    (ok && r.rlim_cur != libc::RLIM_INFINITY).then_some(r.rlim_cur)
}

/// A `Name:   1234 kB` field of /proc/self/status or /proc/meminfo, in kB.
fn status_kb(text: &str, field: &str) -> Option<u64> {
    text.lines().find_map(|l| {
        let rest = l.strip_prefix(field)?.strip_prefix(':')?;
        rest.split_whitespace().next()?.parse().ok()
    })
}

/// memory.max less memory.current of this process's cgroup (v2), when it sets a maximum.
fn cgroup_headroom() -> Option<u64> {
    let cgroups = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let rel = cgroups.lines().find_map(|l| l.strip_prefix("0::"))?;
    let dir = Path::new("/sys/fs/cgroup").join(rel.trim_start_matches('/'));
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).ok();
    let max: u64 = read("memory.max")?.trim().parse().ok()?;
    let current: u64 = read("memory.current")?.trim().parse().ok()?;
    Some(max.saturating_sub(current))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_fields_are_read_in_kilobytes() {
        let text = "Name:\trefshade\nVmPeak:\t  20000 kB\nVmSize:\t   18432 kB\nVmData:\t 512 kB\n";
        assert_eq!(status_kb(text, "VmSize"), Some(18432));
        assert_eq!(status_kb(text, "VmData"), Some(512));
        assert_eq!(status_kb(text, "VmSwap"), None);
        assert_eq!(
            status_kb("MemAvailable:   123 kB\n", "MemAvailable"),
            Some(123)
        );
    }

    #[test]
    fn this_process_has_some_memory_available_on_linux() {
        if cfg!(target_os = "linux") {
            let a = available().expect("MemAvailable is readable on Linux");
            assert!(a.bytes > 0, "{a:?}");
        }
    }

    #[test]
    fn what_cannot_be_had_is_an_error_not_an_abort() {
        let e = try_vec(usize::MAX / 16, 0u64, "a test").unwrap_err();
        assert!(
            e.contains("a test") && e.contains("not enough memory"),
            "{e}"
        );
        assert_eq!(try_vec(3, 7u8, "three bytes").unwrap(), [7, 7, 7]);
        if cfg!(target_os = "linux") {
            assert!(check(u64::MAX).unwrap_err().contains("is available"));
        }
    }
}
