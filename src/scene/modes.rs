//! The scene's closed sets of modes, as the scene file names them: how each object is shaded,
//! how back faces are lit, where colours are clamped, which specular form the lighting model
//! uses and which sampler places the camera samples. The scene holds these choices; the stages
//! after it (shade/, sample/) say what each one does.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShadingMode {
    Flat,
    Faceted,
    Gouraud,
    Phong,
}

impl ShadingMode {
    pub const NAMES: [(&'static str, ShadingMode); 4] = [
        ("flat", ShadingMode::Flat),
        ("faceted", ShadingMode::Faceted),
        ("gouraud", ShadingMode::Gouraud),
        ("phong", ShadingMode::Phong),
    ];
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackFaces {
    OneSided,
    TwoSided,
    Cull,
}

impl BackFaces {
    pub const NAMES: [(&'static str, BackFaces); 3] = [
        ("one_sided", BackFaces::OneSided),
        ("two_sided", BackFaces::TwoSided),
        ("cull", BackFaces::Cull),
    ];
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClampMode {
    Lit,
    Output,
    None,
}

impl ClampMode {
    pub const NAMES: [(&'static str, ClampMode); 3] = [
        ("lit", ClampMode::Lit),
        ("output", ClampMode::Output),
        ("none", ClampMode::None),
    ];
}

/// The specular term's form.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpecularModel {
    Blinn,
    Phong,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplerKind {
    /// One sample exactly at the pixel centre; spp must be 1.
    Center,
    /// A regular n x n grid at the cell centres ((k + 1/2)/n, (l + 1/2)/n); spp = n^2. The same
    /// points as Mitsuba's `stratified` sampler with `jitter = false`.
    Grid,
    /// One uniformly random point in each cell of the n x n grid (stratified); spp = n^2.
    Jittered,
    /// Independent uniform points, any spp.
    Random,
}

impl SamplerKind {
    pub const NAMES: [(&'static str, SamplerKind); 4] = [
        ("center", SamplerKind::Center),
        ("grid", SamplerKind::Grid),
        ("jittered", SamplerKind::Jittered),
        ("random", SamplerKind::Random),
    ];

    pub fn name(self) -> &'static str {
        Self::NAMES.iter().find(|(_, k)| *k == self).unwrap().0
    }

    /// Whether `spp` samples per pixel are possible; the message says what is allowed.
    pub fn check_spp(self, spp: u32) -> Result<(), String> {
        if spp == 0 {
            return Err("spp must be at least 1".into());
        }
        match self {
            SamplerKind::Center if spp != 1 => Err(format!(
                "sampler \"center\" takes exactly 1 sample per pixel, not {spp}"
            )),
            SamplerKind::Grid | SamplerKind::Jittered if grid_side(spp).is_none() => Err(format!(
                "sampler \"{}\" needs a square spp (1, 4, 9, 16, ...), not {spp}",
                self.name()
            )),
            _ => Ok(()),
        }
    }
}

/// n with n * n = spp, if there is one.
pub fn grid_side(spp: u32) -> Option<u32> {
    let n = (spp as f64).sqrt().round() as u32;
    (n * n == spp).then_some(n)
}
