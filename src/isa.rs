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
}
