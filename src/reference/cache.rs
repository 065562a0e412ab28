//! On-disk cache of reference images.
//!
//! An entry is keyed by everything the image depends on (geometry content hash, camera view
//! matrix and projection bits, resolution, R, N, seed, variant, format version) and stored in
//! a little-endian binary file of our own, framed as [`envelope`] describes (magic
//! `"LAOREF\r\n"`), whose payload is
//!
//! ```text
//! width u32, height u32, ao f32 x n, sky u8 x n, view_depth f32 x n,
//! stderr f32 x n, mean_stderr f32, rays_cast u64, seconds f64, rays_per_second f64
//! ```
//!
//! A file that is truncated, corrupt, of another format version or for another key is never
//! trusted: it is reported in [`CacheOutcome::Recomputed`] and replaced. Writes go to a
//! temporary file in the same folder that is then renamed over the entry, so a reader never
//! sees a half-written file and concurrent writers cannot interleave. The directional
//! references (bent normals, SSDO) keep their entries in the same folder, next to these
//! (`super::directional`).

pub(super) mod envelope;

use super::{AoVariant, ReferenceImage, ReferenceSettings};
use crate::camera::{Camera, DepthMode, Projection};
use crate::scene::{FlatMesh, Fnv1a};
use envelope::{Format, Reader, Writer};
use std::fmt;
use std::path::PathBuf;

/// Bump whenever the file layout or the estimator changes what an image means.
pub const FORMAT_VERSION: u32 = 1;
const FORMAT: Format = Format {
    magic: b"LAOREF\r\n",
    version: FORMAT_VERSION,
};

/// Everything a reference image depends on, in canonical byte form.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct CacheKey {
    pub(super) bytes: Vec<u8>,
    pub(super) width: u32,
    pub(super) height: u32,
}

impl CacheKey {
    /// The key for a reference of `mesh` seen by `camera`.
    pub fn new(
        mesh: &FlatMesh,
        camera: &Camera,
        width: u32,
        height: u32,
        settings: &ReferenceSettings,
    ) -> Self {
        Self::from_geometry_hash(mesh.content_hash(), camera, width, height, settings)
    }

    /// The same key from a precomputed [`FlatMesh::content_hash`] (or
    /// [`crate::raycast::RayCaster::geometry_hash`]).
    pub fn from_geometry_hash(
        geometry_hash: u64,
        camera: &Camera,
        width: u32,
        height: u32,
        settings: &ReferenceSettings,
    ) -> Self {
        let mut b = Vec::with_capacity(128);
        b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        b.extend_from_slice(&geometry_hash.to_le_bytes());
        for v in camera.view_from_world.to_cols_array() {
            b.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        for v in projection_words(&camera.projection) {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [width, height, settings.radius.to_bits(), settings.rays_per_pixel] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&settings.seed.to_le_bytes());
        let variant: u32 = match settings.variant {
            AoVariant::CosineWeighted => 0,
            AoVariant::Uniform => 1,
        };
        b.extend_from_slice(&variant.to_le_bytes());
        Self {
            bytes: b,
            width,
            height,
        }
    }

    /// File name of the entry: a hash of the key (collisions are harmless, the file holds the
    /// full key and a colliding entry is recomputed).
    pub fn file_name(&self) -> String {
        let mut h = Fnv1a::default();
        h.write(&self.bytes);
        format!("reference-{:016x}.bin", h.finish())
    }
}

/// The projection as five words: kind, then its parameters' bits.
fn projection_words(p: &Projection) -> [u32; 5] {
    match *p {
        Projection::Perspective {
            fov_y_rad,
            near,
            far,
            depth,
        } => {
            let mode = match depth {
                DepthMode::Standard => 0,
                DepthMode::Reversed => 1,
                DepthMode::ReversedInfinite => 2,
            };
            [1, fov_y_rad.to_bits(), near.to_bits(), far.to_bits(), mode]
        }
        Projection::Orthographic { height, near, far } => {
            [2, height.to_bits(), near.to_bits(), far.to_bits(), 0]
        }
    }
}

/// Why a cache file was not used.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InvalidReason {
    /// The file ends before its header or payload does.
    Truncated,
    /// Not a reference cache file.
    BadMagic,
    /// Written by another format version.
    UnsupportedVersion { found: u32 },
    /// Written for another key (a file-name hash collision, or a renamed file).
    KeyMismatch,
    /// The payload's checksum does not match: the file is corrupt.
    ChecksumMismatch,
    /// The payload passed the checksum but does not describe a valid image.
    Malformed(&'static str),
    /// The file exists but could not be read.
    Unreadable(String),
}

impl fmt::Display for InvalidReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated => write!(f, "the file is truncated"),
            Self::BadMagic => write!(f, "not a reference cache file"),
            Self::UnsupportedVersion { found } => {
                write!(f, "format version {found}, not the one this build reads")
            }
            Self::KeyMismatch => write!(f, "the file belongs to another key"),
            Self::ChecksumMismatch => write!(f, "checksum mismatch: the file is corrupt"),
            Self::Malformed(what) => write!(f, "malformed payload: {what}"),
            Self::Unreadable(e) => write!(f, "cannot read the file: {e}"),
        }
    }
}

/// A cache entry could not be written (the computed image is still returned).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CacheError {
    pub path: PathBuf,
    pub message: String,
}

impl fmt::Display for CacheError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "cannot write reference cache entry {}: {}",
            self.path.display(),
            self.message
        )
    }
}

impl std::error::Error for CacheError {}

/// What [`ReferenceCache::get_or_compute`] did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CacheOutcome {
    /// A valid entry was loaded; nothing was computed.
    Hit,
    /// There was no entry; the image was computed and (unless `store_error`) stored.
    Miss { store_error: Option<CacheError> },
    /// An entry existed but was not trusted, for `reason`; the image was computed and (unless
    /// `store_error`) replaced it.
    Recomputed {
        reason: InvalidReason,
        store_error: Option<CacheError>,
    },
}

/// A folder of cached reference images.
#[derive(Clone, Debug)]
pub struct ReferenceCache {
    dir: PathBuf,
}

impl ReferenceCache {
    /// A cache in `dir`; the folder is created on the first write.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    /// Where the entry for `key` lives.
    pub fn path_for(&self, key: &CacheKey) -> PathBuf {
        self.dir.join(key.file_name())
    }

    /// The cached image for `key`, or else `compute()`'s, which is then stored. Errors of
    /// `compute` are passed through; a failed store is reported in the outcome, not an error.
    pub fn get_or_compute<E>(
        &self,
        key: &CacheKey,
        compute: impl FnOnce() -> Result<ReferenceImage, E>,
    ) -> Result<(ReferenceImage, CacheOutcome), E> {
        let invalid = match self.load(key) {
            Ok(Some(image)) => return Ok((image, CacheOutcome::Hit)),
            Ok(None) => None,
            Err(reason) => Some(reason),
        };
        let image = compute()?;
        let store_error = self.store(key, &image).err();
        let outcome = match invalid {
            None => CacheOutcome::Miss { store_error },
            Some(reason) => CacheOutcome::Recomputed { reason, store_error },
        };
        Ok((image, outcome))
    }

    /// The entry for `key`: `Ok(None)` when there is none, `Err` when there is one that must
    /// not be trusted.
    pub fn load(&self, key: &CacheKey) -> Result<Option<ReferenceImage>, InvalidReason> {
        match envelope::read(&self.path_for(key))? {
            None => Ok(None),
            Some(bytes) => decode(&bytes, key).map(Some),
        }
    }

    /// Writes the entry for `key` atomically (temporary file, then rename); returns its path.
    pub fn store(&self, key: &CacheKey, image: &ReferenceImage) -> Result<PathBuf, CacheError> {
        envelope::write_atomically(&self.dir, &key.file_name(), &encode(key, image))
    }

    /// The cache's folder.
    pub fn dir(&self) -> &std::path::Path {
        &self.dir
    }
}

fn encode(key: &CacheKey, img: &ReferenceImage) -> Vec<u8> {
    let mut payload = Writer(Vec::with_capacity(8 + 13 * img.ao.len() + 28));
    encode_payload(&mut payload, img);
    FORMAT.seal(&key.bytes, &payload.0)
}

/// The payload of a k_A entry; directional entries embed the same bytes.
pub(super) fn encode_payload(w: &mut Writer, img: &ReferenceImage) {
    w.u32(img.width);
    w.u32(img.height);
    w.f32s(&img.ao);
    img.sky.iter().for_each(|&s| w.bytes(&[s as u8]));
    w.f32s(&img.view_depth);
    w.f32s(&img.stderr);
    w.f32(img.mean_stderr);
    w.u64(img.rays_cast);
    w.f64(img.seconds);
    w.f64(img.rays_per_second);
}

/// Bytes of a k_A payload of n pixels: 13 per pixel, 8 of size and 28 of trailer.
pub(super) fn payload_len(n: usize) -> Option<usize> {
    n.checked_mul(13).and_then(|b| b.checked_add(8 + 28))
}

fn decode(bytes: &[u8], key: &CacheKey) -> Result<ReferenceImage, InvalidReason> {
    let payload = FORMAT.open(bytes, &key.bytes)?;
    if payload_len(key.width as usize * key.height as usize) != Some(payload.len()) {
        // Checked before anything of the image's size is allocated.
        let mut r = Reader(payload);
        if (r.u32()?, r.u32()?) != (key.width, key.height) {
            return Err(InvalidReason::Malformed("image size differs from the key"));
        }
        return Err(InvalidReason::Malformed(
            "payload length does not match the image size",
        ));
    }
    decode_payload(&mut Reader(payload), key.width, key.height)
}

/// A k_A payload of a `width` x `height` image, from `r`'s position on (its length checked by
/// the caller with [`payload_len`]).
pub(super) fn decode_payload(
    r: &mut Reader<'_>,
    width: u32,
    height: u32,
) -> Result<ReferenceImage, InvalidReason> {
    if (r.u32()?, r.u32()?) != (width, height) {
        return Err(InvalidReason::Malformed("image size differs from the key"));
    }
    let n = width as usize * height as usize;
    let ao = r.f32s(n)?;
    let sky = r
        .take(n)?
        .iter()
        .map(|&b| match b {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(InvalidReason::Malformed("sky flag is neither 0 nor 1")),
        })
        .collect::<Result<Vec<bool>, _>>()?;
    let view_depth = r.f32s(n)?;
    let stderr = r.f32s(n)?;
    let mean_stderr = r.f32()?;
    let rays_cast = r.u64()?;
    let seconds = r.f64()?;
    let rays_per_second = r.f64()?;
    Ok(ReferenceImage {
        width,
        height,
        ao,
        sky,
        view_depth,
        stderr,
        mean_stderr,
        rays_cast,
        seconds,
        rays_per_second,
    })
}

#[cfg(test)]
mod tests;
