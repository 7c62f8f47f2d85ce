//! Image files: OpenEXR (float32, linear, premultiplied RGBA plus the requested layers) or PNG
//! (8-bit sRGB, straight alpha), chosen by the file extension.
//!
//! Files are written to a temporary name beside the target and renamed on success, so a failed
//! or interrupted render never leaves a half-written file and never overwrites a good one.
//!
//! PNG encoding (IEC 61966-2-1): 12.92 x for x <= 0.0031308, else 1.055 x^(1/2.4) - 0.055,
//! then round(255 v) with v clamped to [0, 1], NaN written as 0 (hard-cases F1). Straight alpha:
//! the premultiplied colour is divided by alpha where alpha > 0.

use crate::base::error::{Error, Result};
use crate::film::image::{Channel, Image};
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Exr,
    Png,
}

/// How 8-bit values are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding8 {
    /// sRGB transfer function (what a PNG viewer expects).
    Srgb,
    /// Linear values, as a non-sRGB (UNORM) OpenGL framebuffer stores them: round(255 x).
    Linear,
}

pub fn format_of(path: &Path) -> Result<Format> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("exr") => Ok(Format::Exr),
        Some("png") => Ok(Format::Png),
        _ => Err(Error::usage(format!(
            "{}: the output file must end in .exr or .png",
            path.display()
        ))),
    }
}

/// Checks, before any work, that an image can be written to `path`: a known extension
/// ([`format_of`]) and [`check_creatable`].
pub fn check_writable(path: &Path) -> Result<Format> {
    let format = format_of(path)?;
    check_creatable(path)?;
    Ok(format)
}

/// Checks, before any work, that a file can be created at `path` (bad input otherwise): its
/// directory exists, the name is not a directory, and a file can be created there (tried
/// with the temporary name the writers use, then removed), so a long render or benchmark
/// never ends in "cannot write".
pub fn check_creatable(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        let why = if dir.exists() {
            "is not a directory"
        } else {
            "does not exist"
        };
        return Err(Error::input(
            path,
            format!("cannot create the output: {} {why}", dir.display()),
        ));
    }
    if path.is_dir() {
        return Err(Error::input(
            path,
            "is a directory: the output must be a file name",
        ));
    }
    let probe = temp_path(path);
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|e| {
            Error::input(
                path,
                format!("cannot create the output in {}: {e}", dir.display()),
            )
        })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// sRGB encoding of a linear value in [0, 1] (IEC 61966-2-1).
pub fn srgb_encode(x: f64) -> f64 {
    if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// A linear value to an 8-bit code: clamp, encode, round to nearest.
pub fn to_u8(x: f32, enc: Encoding8) -> u8 {
    if x.is_nan() {
        return 0;
    }
    let x = (x as f64).clamp(0.0, 1.0);
    let v = match enc {
        Encoding8::Srgb => srgb_encode(x),
        Encoding8::Linear => x,
    };
    (255.0 * v).round() as u8
}

/// The 8-bit RGBA bytes of an image (straight alpha).
pub fn rgba8(image: &Image, enc: Encoding8) -> Vec<u8> {
    let mut out = Vec::with_capacity(image.pixels.len() * 4);
    for p in &image.pixels {
        let a = p[3];
        let un = |c: f32| if a > 0.0 { c / a } else { 0.0 };
        out.extend([un(p[0]), un(p[1]), un(p[2])].map(|c| to_u8(c, enc)));
        out.push(to_u8(a, Encoding8::Linear));
    }
    out
}

pub fn write(image: &Image, path: &Path, enc: Encoding8) -> Result<()> {
    let format = format_of(path)?;
    let tmp = temp_path(path);
    let result = match format {
        Format::Png => write_png(image, &tmp, enc),
        Format::Exr => write_exr(image, &tmp),
    };
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::runtime(
            Some(path),
            format!("cannot write the image: {e}"),
        ));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::runtime(
            Some(path),
            format!("cannot move the finished image into place: {e}"),
        )
    })
}

fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.partial", std::process::id()))
}

fn write_png(image: &Image, path: &Path, enc: Encoding8) -> std::result::Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), image.width, image.height);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    // PNG 3rd edition 11.3.2.5: an sRGB image carries sRGB, and beside it the gAMA and cHRM
    // values that stand for sRGB, for decoders that know only those. The linear values keep
    // sRGB's primaries (they are the same colours before encoding) with a gamma of 1.
    encoder.set_source_chromaticities(srgb_chromaticities());
    match enc {
        Encoding8::Srgb => {
            encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
            encoder.set_source_gamma(png::ScaledFloat::from_scaled(PNG_GAMMA_SRGB));
        }
        Encoding8::Linear => {
            encoder.set_source_gamma(png::ScaledFloat::from_scaled(PNG_GAMMA_LINEAR));
        }
    }
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer
        .write_image_data(&rgba8(image, enc))
        .map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())
}

/// gAMA of an sRGB image: 1/2.2 times 100000, rounded (PNG 3rd edition 11.3.2.5).
pub const PNG_GAMMA_SRGB: u32 = 45455;
/// gAMA of linear values: 1.0 times 100000.
pub const PNG_GAMMA_LINEAR: u32 = 100_000;

/// cHRM of sRGB (ITU-R BT.709 primaries, D65 white) times 100000 (PNG 3rd edition 11.3.2.5).
fn srgb_chromaticities() -> png::SourceChromaticities {
    let xy = |x, y| {
        (
            png::ScaledFloat::from_scaled(x),
            png::ScaledFloat::from_scaled(y),
        )
    };
    png::SourceChromaticities {
        white: xy(31270, 32900),
        red: xy(64000, 33000),
        green: xy(30000, 60000),
        blue: xy(15000, 6000),
    }
}

fn write_exr(image: &Image, path: &Path) -> std::result::Result<(), String> {
    use exr::prelude::*;
    let n = image.pixels.len();
    let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
    for (c, name) in ["R", "G", "B", "A"].into_iter().enumerate() {
        let v: Vec<f32> = image.pixels.iter().map(|p| p[c]).collect();
        list.push(AnyChannel::new(name, FlatSamples::F32(v)));
    }
    for layer in &image.layers {
        for (ch, data) in &layer.channels {
            let name = format!("{}.{}", layer.name, ch);
            let samples = match data {
                Channel::F32(v) => FlatSamples::F32(v.clone()),
                Channel::U32(v) => FlatSamples::U32(v.clone()),
            };
            debug_assert_eq!(samples.len(), n);
            list.push(AnyChannel::new(name.as_str(), samples));
        }
    }
    let layer = exr::image::Layer::new(
        (image.width as usize, image.height as usize),
        LayerAttributes::named("refshade"),
        exr::image::Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(list),
    );
    exr::image::Image::from_layer(layer)
        .write()
        .to_file(path)
        .map_err(|e| e.to_string())
}

/// Reads the RGBA channels of an EXR file (alpha 1 where the file has none).
pub fn read_exr_rgba(path: &Path) -> Result<Image> {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| {
            (
                res.width(),
                res.height(),
                vec![[0f32; 4]; res.width() * res.height()],
            )
        },
        |(w, _, px), pos, (r, g, b, a): (f32, f32, f32, f32)| {
            px[pos.y() * *w + pos.x()] = [r, g, b, a];
        },
    )
    .map_err(|e| Error::input(path, format!("cannot read the EXR file: {e}")))?;
    let (w, h, pixels) = img.layer_data.channel_data.pixels;
    Ok(Image {
        width: w as u32,
        height: h as u32,
        pixels,
        layers: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_codes_round_as_iec_61966_2_1() {
        // hard-cases F1: enc(0.5) * 255 = 187.516 -> 188; 1.0 -> 255 (truncation gives 254).
        assert_eq!(to_u8(0.5, Encoding8::Srgb), 188);
        assert_eq!(to_u8(1.0, Encoding8::Srgb), 255);
        assert_eq!(to_u8(f32::NAN, Encoding8::Srgb), 0);
        assert_eq!(to_u8(-1.0, Encoding8::Srgb), 0);
        assert_eq!(to_u8(7.0, Encoding8::Srgb), 255);
        // Every code survives decode-then-encode.
        for code in 0..=255u8 {
            let v = code as f64 / 255.0;
            let lin = if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            };
            assert_eq!(to_u8(lin as f32, Encoding8::Srgb), code);
        }
    }

    #[test]
    fn the_two_pieces_of_srgb_meet() {
        let a = 12.92 * 0.0031308;
        let b = 1.055 * 0.0031308f64.powf(1.0 / 2.4) - 0.055;
        assert!((a - b).abs() < 1e-7, "{a} {b}");
    }
}
