//! From hit to colour: the surface record, the shading modes, the lighting model, and the same in f64 lanes for sixteen hits at once (shading and shadow rays).

pub(crate) mod gather;
pub mod lighting;
pub mod shade_lanes;
pub mod shading;
pub mod shadow;
pub mod shadow_lanes;
pub mod surface;
