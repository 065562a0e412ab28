//! Image files: one-channel 32-bit float EXR for AO and reference values, 8-bit PNG previews.
//!
//! All images are row-major with row 0 at the top (docs/conventions.md), which is also the order of
//! scan lines in both file formats, so no flipping happens anywhere.
//!
//! The EXR files hold a single channel named `Y` (OpenEXR's name for a luminance-only image),
//! 32-bit float, lossless ZIP compression, increasing line order. The `image` crate only
//! writes RGB/RGBA EXR, so EXR goes through the `exr` crate directly.

use std::fmt;
use std::path::{Path, PathBuf};

/// The channel name of one-channel EXR files.
pub const EXR_CHANNEL: &str = "Y";

/// Why an image could not be written or read. Every variant names the file.
#[derive(Debug)]
#[non_exhaustive]
pub enum ImageIoError {
    /// The file could not be created, written or opened.
    Io { path: PathBuf, source: std::io::Error },
    /// The pixel count does not match width x height (or a dimension is zero).
    Size {
        path: PathBuf,
        width: u32,
        height: u32,
        len: usize,
    },
    /// The encoder failed.
    Encode { path: PathBuf, reason: String },
    /// The file is not a readable image of the expected kind.
    Decode { path: PathBuf, reason: String },
}

impl ImageIoError {
    pub fn path(&self) -> &Path {
        match self {
            ImageIoError::Io { path, .. }
            | ImageIoError::Size { path, .. }
            | ImageIoError::Encode { path, .. }
            | ImageIoError::Decode { path, .. } => path,
        }
    }
}

impl fmt::Display for ImageIoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = self.path().display();
        match self {
            ImageIoError::Io { source, .. } => write!(f, "{path}: {source}"),
            ImageIoError::Size {
                width, height, len, ..
            } => write!(
                f,
                "{path}: {len} values do not make a {width} x {height} image (or a size is zero)"
            ),
            ImageIoError::Encode { reason, .. } => write!(f, "{path}: cannot encode: {reason}"),
            ImageIoError::Decode { reason, .. } => write!(f, "{path}: cannot decode: {reason}"),
        }
    }
}

impl std::error::Error for ImageIoError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ImageIoError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Checks that `len` values fill a non-empty `width` x `height` image.
fn check_size(path: &Path, width: u32, height: u32, len: usize) -> Result<(), ImageIoError> {
    let expected = (width as usize).checked_mul(height as usize);
    if width == 0 || height == 0 || expected != Some(len) {
        return Err(ImageIoError::Size {
            path: path.to_path_buf(),
            width,
            height,
            len,
        });
    }
    Ok(())
}

fn exr_error(path: &Path, e: exr::error::Error, writing: bool) -> ImageIoError {
    let path = path.to_path_buf();
    match e {
        exr::error::Error::Io(source) => ImageIoError::Io { path, source },
        other if writing => ImageIoError::Encode {
            path,
            reason: other.to_string(),
        },
        other => ImageIoError::Decode {
            path,
            reason: other.to_string(),
        },
    }
}

/// Writes a one-channel 32-bit float EXR (channel [`EXR_CHANNEL`]); `values` is row-major,
/// row 0 at the top. Values are stored bit-exactly, NaN and infinities included.
pub fn write_exr_gray_f32(path: &Path, width: u32, height: u32, values: &[f32]) -> Result<(), ImageIoError> {
    check_size(path, width, height, values.len())?;
    write_exr_f32_channels(path, width, height, vec![(EXR_CHANNEL, values.to_vec())])
}

/// Writes a three-channel (R, G, B) 32-bit float EXR of `values` (row-major, row 0 at the
/// top), bit-exactly: bent normals, radiance.
pub fn write_exr_rgb_f32(
    path: &Path,
    width: u32,
    height: u32,
    values: &[[f32; 3]],
) -> Result<(), ImageIoError> {
    check_size(path, width, height, values.len())?;
    let channel = |name, c: usize| (name, values.iter().map(|v| v[c]).collect());
    write_exr_f32_channels(
        path,
        width,
        height,
        vec![channel("R", 0), channel("G", 1), channel("B", 2)],
    )
}

/// Writes named f32 channels of `width` x `height` values each (sizes already checked).
fn write_exr_f32_channels(
    path: &Path,
    width: u32,
    height: u32,
    channels: Vec<(&str, Vec<f32>)>,
) -> Result<(), ImageIoError> {
    use exr::prelude::*;
    let channels: Vec<AnyChannel<FlatSamples>> = channels
        .into_iter()
        .map(|(name, values)| AnyChannel::new(name, FlatSamples::F32(values)))
        .collect();
    // ZIP over scan lines: lossless (the round trip is exact), small, read by every tool.
    let encoding = Encoding {
        compression: Compression::ZIP16,
        blocks: Blocks::ScanLines,
        // Increasing: row 0, the top row, is stored first.
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        (width as usize, height as usize),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    Image::from_layer(layer)
        .write()
        .to_file(path)
        .map_err(|e| exr_error(path, e, true))
}

/// Reads a one-channel EXR written by [`write_exr_gray_f32`] (or any EXR whose first layer
/// has a `Y` channel, or exactly one channel): `(width, height, values)`, row 0 at the top.
pub fn read_exr_gray_f32(path: &Path) -> Result<(u32, u32, Vec<f32>), ImageIoError> {
    let image = exr::prelude::read_first_flat_layer_from_file(path).map_err(|e| exr_error(path, e, false))?;
    let layer = image.layer_data;
    let list = &layer.channel_data.list;
    let channel = list
        .iter()
        .find(|c| c.name.eq(EXR_CHANNEL))
        .or(if list.len() == 1 { list.first() } else { None })
        .ok_or_else(|| ImageIoError::Decode {
            path: path.to_path_buf(),
            reason: format!(
                "no channel {EXR_CHANNEL:?} and {} channels to choose from",
                list.len()
            ),
        })?;
    let values: Vec<f32> = channel.sample_data.values_as_f32().collect();
    let (width, height) = (layer.size.width(), layer.size.height());
    let too_big = |_| ImageIoError::Decode {
        path: path.to_path_buf(),
        reason: format!("{width} x {height} is too large"),
    };
    let width = u32::try_from(width).map_err(too_big)?;
    let height = u32::try_from(height).map_err(too_big)?;
    check_size(path, width, height, values.len())?;
    Ok((width, height, values))
}

fn image_error(path: &Path, e: image::ImageError) -> ImageIoError {
    let path = path.to_path_buf();
    match e {
        image::ImageError::IoError(source) => ImageIoError::Io { path, source },
        other => ImageIoError::Encode {
            path,
            reason: other.to_string(),
        },
    }
}

fn save_png(
    path: &Path,
    width: u32,
    height: u32,
    bytes: &[u8],
    color: image::ExtendedColorType,
) -> Result<(), ImageIoError> {
    image::save_buffer_with_format(path, bytes, width, height, color, image::ImageFormat::Png)
        .map_err(|e| image_error(path, e))
}

/// A value in 0..1 as an 8-bit level: clamped, rounded to nearest, NaN -> 0.
fn unit_to_u8(v: f32) -> u8 {
    if v.is_nan() {
        0
    } else {
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    }
}

/// Writes an 8-bit grey PNG of values in 0..1 (clamped; NaN -> 0), row 0 at the top.
pub fn write_png_gray8(path: &Path, width: u32, height: u32, values: &[f32]) -> Result<(), ImageIoError> {
    check_size(path, width, height, values.len())?;
    let bytes: Vec<u8> = values.iter().map(|&v| unit_to_u8(v)).collect();
    save_png(path, width, height, &bytes, image::ExtendedColorType::L8)
}

/// Writes an 8-bit RGBA PNG; `rgba` holds 4 bytes per pixel, row 0 at the top.
pub fn write_png_rgba8(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<(), ImageIoError> {
    if !rgba.len().is_multiple_of(4) {
        return Err(ImageIoError::Size {
            path: path.to_path_buf(),
            width,
            height,
            len: rgba.len(),
        });
    }
    check_size(path, width, height, rgba.len() / 4)?;
    save_png(path, width, height, rgba, image::ExtendedColorType::Rgba8)
}

/// Whether a depth value means "no surface": NaN, non-positive, infinite, or at least 1e30
/// (covers `f32::INFINITY` and `f32::MAX`-style sentinels; no scene is 1e30 units deep).
pub fn is_empty_depth(depth: f32) -> bool {
    !(depth > 0.0 && depth < 1e30)
}

/// Grey level of the farthest surface: dark but distinct from the black of empty pixels.
const FARTHEST_GREY: f32 = 0.15;

/// Writes an 8-bit grey PNG preview of linear view depths: the nearest surface white, the
/// farthest grey 0.15, linear in between; empty texels (see [`is_empty_depth`]) black.
pub fn write_png_depth_preview(
    path: &Path,
    width: u32,
    height: u32,
    depths: &[f32],
) -> Result<(), ImageIoError> {
    check_size(path, width, height, depths.len())?;
    let finite = depths.iter().copied().filter(|&d| !is_empty_depth(d));
    let (near, far) = finite.fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), d| {
        (lo.min(d), hi.max(d))
    });
    let span = far - near;
    let grey = |d: f32| -> f32 {
        if is_empty_depth(d) {
            0.0
        } else if span > 0.0 {
            1.0 - (1.0 - FARTHEST_GREY) * (d - near) / span
        } else {
            // A single depth: everything is "nearest".
            1.0
        }
    };
    let values: Vec<f32> = depths.iter().map(|&d| grey(d)).collect();
    write_png_gray8(path, width, height, &values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_to_u8_clamps_and_maps_nan_to_zero() {
        assert_eq!(unit_to_u8(f32::NAN), 0);
        assert_eq!(unit_to_u8(-1.0), 0);
        assert_eq!(unit_to_u8(2.0), 255);
        assert_eq!(unit_to_u8(0.5), 128);
        assert_eq!(unit_to_u8(f32::INFINITY), 255);
    }

    #[test]
    fn empty_depths() {
        for d in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, -1.0, f32::MAX] {
            assert!(is_empty_depth(d), "{d}");
        }
        assert!(!is_empty_depth(1e-3));
        assert!(!is_empty_depth(300.0));
    }
}
