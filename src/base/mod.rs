//! Plain types and arithmetic every stage uses: errors, the instruction sets, f64 SIMD lanes, integer powers, transforms, memory estimates.

pub mod error;
pub mod isa;
pub mod memory;
pub mod power;
pub mod transform;
pub mod wide;
