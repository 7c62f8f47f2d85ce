//! Checks of scene-file values, shared by the modules that turn raw values into scene objects.
//! Each returns an input error naming the file, the key path and what is allowed.

use crate::base::error::{Error, Result};
use glam::{DVec3, DVec4};
use std::path::Path;

/// Where a value came from: the scene file and the key path (`lights[1].spot_cutoff_deg`).
#[derive(Clone, Copy)]
pub struct Ctx<'a> {
    pub file: &'a Path,
}

impl Ctx<'_> {
    pub fn err(&self, key: &str, message: impl std::fmt::Display) -> Error {
        Error::input(self.file, format!("{key}: {message}"))
    }

    pub fn finite(&self, key: &str, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(key, format!("{v} is not allowed: must be a finite number")))
        }
    }

    pub fn finite3(&self, key: &str, v: [f64; 3]) -> Result<DVec3> {
        for (i, &c) in v.iter().enumerate() {
            self.finite(&format!("{key}[{i}]"), c)?;
        }
        Ok(DVec3::from_array(v))
    }

    /// A finite number in `[lo, hi]`.
    pub fn in_range(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
        self.finite(key, v)?;
        if v < lo || v > hi {
            return Err(self.err(key, format!("{v} is out of range: must be in [{lo}, {hi}]")));
        }
        Ok(v)
    }

    pub fn positive(&self, key: &str, v: f64) -> Result<f64> {
        self.finite(key, v)?;
        if v <= 0.0 {
            return Err(self.err(key, format!("{v} is not allowed: must be > 0")));
        }
        Ok(v)
    }

    /// An RGB or RGBA colour (alpha 1 when three numbers are given); components finite.
    /// Lighting values may exceed 1 (HDR); they must not be negative.
    pub fn color(&self, key: &str, v: Option<&Vec<f64>>, default: DVec4) -> Result<DVec4> {
        let Some(v) = v else { return Ok(default) };
        let c = match v.as_slice() {
            [r, g, b] => DVec4::new(*r, *g, *b, 1.0),
            [r, g, b, a] => DVec4::new(*r, *g, *b, *a),
            _ => {
                return Err(self.err(
                    key,
                    format!(
                        "has {} numbers: a colour is [r, g, b] or [r, g, b, a]",
                        v.len()
                    ),
                ));
            }
        };
        for (i, x) in c.to_array().into_iter().enumerate() {
            self.finite(&format!("{key}[{i}]"), x)?;
            if x < 0.0 {
                return Err(self.err(&format!("{key}[{i}]"), format!("{x}: must be >= 0")));
            }
        }
        if c.w > 1.0 {
            return Err(self.err(
                &format!("{key}[3]"),
                format!("{}: alpha must be in [0, 1]", c.w),
            ));
        }
        Ok(c)
    }

    /// One of a closed set of names.
    pub fn choice<T: Copy>(
        &self,
        key: &str,
        v: Option<&str>,
        options: &[(&str, T)],
        default: T,
    ) -> Result<T> {
        let Some(v) = v else { return Ok(default) };
        options
            .iter()
            .find(|(name, _)| *name == v)
            .map(|(_, t)| *t)
            .ok_or_else(|| {
                let names: Vec<String> = options.iter().map(|(n, _)| format!("\"{n}\"")).collect();
                self.err(key, format!("\"{v}\" is not one of {}", names.join(", ")))
            })
    }
}
