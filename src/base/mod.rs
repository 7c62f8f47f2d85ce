//! Plain types and arithmetic every stage uses: errors, the instruction sets, f64 SIMD lanes, integer powers, transforms, memory estimates.

pub mod error;
pub mod isa;
pub mod wide;
pub mod power;
pub mod transform;
pub mod memory;
