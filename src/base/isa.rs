//! The instruction sets the f64 lane kernels are compiled for (camera rays, `raygen.rs`; the
//! shading lanes, `shade_lanes.rs`), detected at run time, never chosen by build flags, so no
//! image depends on the build. (The packet kernels, `packet.rs`, also use AVX-512 BW for their
//! k-mask arithmetic and keep their own list.)

/// An instruction set a lane kernel runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// The build's baseline (SSE2 on x86-64).
    Portable,
    /// AVX2: ymm registers.
    Avx2,
    /// AVX-512 F, VL and DQ: zmm registers, 64-bit integer products.
    Avx512,
}

impl Isa {
    pub const ALL: [Isa; 3] = [Isa::Portable, Isa::Avx2, Isa::Avx512];

    /// Whether this CPU runs it.
    pub fn available(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The widest one this CPU runs.
    pub fn best() -> Isa {
        [Isa::Avx512, Isa::Avx2]
            .into_iter()
            .find(|k| k.available())
            .unwrap_or(Isa::Portable)
    }

    /// The CPU features it needs, as a user reads them ("" for the baseline).
    pub fn features(self) -> &'static str {
        match self {
            Isa::Portable => "",
            Isa::Avx2 => "AVX2",
            Isa::Avx512 => "AVX-512 F/VL/DQ",
        }
    }
}

/// A kernel of one family (camera rays, packet traversal, shading lanes) as the command line
/// and the tests name it, and what it needs of the CPU.
pub trait CpuKernel: Copy {
    /// The name on the command line.
    fn name(self) -> &'static str;
    /// The features it needs that this CPU lacks ("AVX-512 F/VL/DQ"); None: it runs here.
    fn lacking(self) -> Option<&'static str>;
}

impl CpuKernel for Isa {
    fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    fn lacking(self) -> Option<&'static str> {
        (!self.available()).then(|| self.features())
    }
}

/// `kernel` if this CPU runs it; else a message naming what it lacks and which of `family`
/// it runs instead ("this CPU has no AVX-512 F/VL/DQ; it runs: scalar, portable, avx2"). A
/// kernel asked for by name is never replaced by another behind the user's back.
pub fn require<K: CpuKernel>(kernel: K, family: &[K]) -> Result<K, String> {
    match kernel.lacking() {
        None => Ok(kernel),
        Some(features) => Err(format!(
            "this CPU has no {features}; it runs: {}",
            runs(family).join(", ")
        )),
    }
}

/// The names of the kernels of `family` this CPU runs, in the family's order.
pub fn runs<K: CpuKernel>(family: &[K]) -> Vec<&'static str> {
    family
        .iter()
        .filter(|k| k.lacking().is_none())
        .map(|k| k.name())
        .collect()
}

/// For the tests that loop over a family of kernels: the ones this CPU runs, after writing
/// once per `test` a line naming those exercised and those skipped and why, so a run on a
/// CPU without AVX-512 says what it did not test. The line goes to the process's stderr
/// directly: the test harness captures `eprintln!` of a passing test, not this.
pub fn exercised<K: CpuKernel>(test: &str, family: &[K]) -> Vec<K> {
    use std::io::Write;
    use std::sync::Mutex;
    static SAID: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let skipped: Vec<String> = family
        .iter()
        .filter_map(|k| Some(format!("{} (no {})", k.name(), k.lacking()?)))
        .collect();
    let list = |names: Vec<String>| match names.is_empty() {
        true => "none".to_string(),
        false => names.join(", "),
    };
    let ran = runs(family).into_iter().map(String::from).collect();
    let line = format!("{test}: exercised {}; skipped {}", list(ran), list(skipped));
    let mut said = SAID.lock().unwrap_or_else(|e| e.into_inner());
    if !said.contains(&line) {
        let _ = writeln!(std::io::stderr(), "kernels: {line}");
        said.push(line);
    }
    family
        .iter()
        .copied()
        .filter(|k| k.lacking().is_none())
        .collect()
}
