//! On-disk cache of reference images.
//!
//! An entry is keyed by everything the image depends on (geometry content hash, camera view
//! matrix and projection bits, resolution, R, N, seed, variant, format version) and stored in
//! a little-endian binary file of our own:
//!
//! ```text
//! magic    8 bytes  "LAOREF\r\n"   (\r\n catches text-mode mangling)
//! version  u32      FORMAT_VERSION
//! key_len  u32, key bytes          (the full key, compared byte for byte)
//! pay_len  u64, checksum u64       (FNV-1a 64 over the payload)
//! payload  width u32, height u32, ao f32 x n, sky u8 x n, view_depth f32 x n,
//!          stderr f32 x n, mean_stderr f32, rays_cast u64, seconds f64, rays_per_second f64
//! ```
//!
//! A file that is truncated, corrupt, of another format version or for another key is never
//! trusted: it is reported in [`CacheOutcome::Recomputed`] and replaced. Writes go to a
//! temporary file in the same folder that is then renamed over the entry, so a reader never
//! sees a half-written file and concurrent writers cannot interleave.

use super::{AoVariant, ReferenceImage, ReferenceSettings};
use crate::camera::{Camera, DepthMode, Projection};
use crate::scene::{FlatMesh, Fnv1a};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"LAOREF\r\n";
/// Bump whenever the file layout or the estimator changes what an image means.
pub const FORMAT_VERSION: u32 = 1;

/// Everything a reference image depends on, in canonical byte form.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct CacheKey {
    bytes: Vec<u8>,
    width: u32,
    height: u32,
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
            Self::UnsupportedVersion { found } => write!(
                f,
                "format version {found}, this build reads version {FORMAT_VERSION}"
            ),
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
        let bytes = match std::fs::read(self.path_for(key)) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(InvalidReason::Unreadable(e.to_string())),
        };
        decode(&bytes, key).map(Some)
    }

    /// Writes the entry for `key` atomically (temporary file, then rename); returns its path.
    pub fn store(&self, key: &CacheKey, image: &ReferenceImage) -> Result<PathBuf, CacheError> {
        let path = self.path_for(key);
        let err = |e: std::io::Error| CacheError {
            path: path.clone(),
            message: e.to_string(),
        };
        std::fs::create_dir_all(&self.dir).map_err(err)?;
        // Unique per process and call, so concurrent writers never share a temporary file.
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let tmp = self
            .dir
            .join(format!(".{}.{}.{nanos}.tmp", key.file_name(), std::process::id()));
        let written = write_synced(&tmp, &encode(key, image)).and_then(|()| std::fs::rename(&tmp, &path));
        if let Err(e) = written {
            // Best effort: a stray temporary file is harmless, the error is what matters.
            let _ = std::fs::remove_file(&tmp);
            return Err(err(e));
        }
        Ok(path)
    }
}

fn write_synced(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut f = std::fs::File::create(path)?;
    f.write_all(bytes)?;
    f.sync_all()
}

fn encode(key: &CacheKey, img: &ReferenceImage) -> Vec<u8> {
    let mut payload = Vec::with_capacity(8 + 13 * img.ao.len() + 28);
    payload.extend_from_slice(&img.width.to_le_bytes());
    payload.extend_from_slice(&img.height.to_le_bytes());
    img.ao
        .iter()
        .for_each(|v| payload.extend_from_slice(&v.to_le_bytes()));
    payload.extend(img.sky.iter().map(|&s| s as u8));
    img.view_depth
        .iter()
        .for_each(|v| payload.extend_from_slice(&v.to_le_bytes()));
    img.stderr
        .iter()
        .for_each(|v| payload.extend_from_slice(&v.to_le_bytes()));
    payload.extend_from_slice(&img.mean_stderr.to_le_bytes());
    payload.extend_from_slice(&img.rays_cast.to_le_bytes());
    payload.extend_from_slice(&img.seconds.to_le_bytes());
    payload.extend_from_slice(&img.rays_per_second.to_le_bytes());

    let mut checksum = Fnv1a::default();
    checksum.write(&payload);
    let mut out = Vec::with_capacity(payload.len() + key.bytes.len() + 40);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(key.bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(&key.bytes);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&checksum.finish().to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// Reads little-endian values off a byte slice; running out is [`InvalidReason::Truncated`].
struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], InvalidReason> {
        if self.0.len() < n {
            return Err(InvalidReason::Truncated);
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], InvalidReason> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    fn u32(&mut self) -> Result<u32, InvalidReason> {
        self.array().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> Result<u64, InvalidReason> {
        self.array().map(u64::from_le_bytes)
    }
    fn f32s(&mut self, n: usize) -> Result<Vec<f32>, InvalidReason> {
        let bytes = self.take(4 * n)?;
        Ok(bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}

fn decode(bytes: &[u8], key: &CacheKey) -> Result<ReferenceImage, InvalidReason> {
    let mut r = Reader(bytes);
    if r.take(MAGIC.len()).map_err(|_| InvalidReason::BadMagic)? != MAGIC {
        return Err(InvalidReason::BadMagic);
    }
    let version = r.u32()?;
    if version != FORMAT_VERSION {
        return Err(InvalidReason::UnsupportedVersion { found: version });
    }
    let key_len = r.u32()? as usize;
    if r.take(key_len)? != key.bytes.as_slice() {
        return Err(InvalidReason::KeyMismatch);
    }
    let payload_len = usize::try_from(r.u64()?).map_err(|_| InvalidReason::Truncated)?;
    let checksum = r.u64()?;
    let payload = r.take(payload_len)?;
    if !r.0.is_empty() {
        return Err(InvalidReason::Malformed("trailing bytes after the payload"));
    }
    let mut h = Fnv1a::default();
    h.write(payload);
    if h.finish() != checksum {
        return Err(InvalidReason::ChecksumMismatch);
    }
    decode_payload(payload, key)
}

fn decode_payload(payload: &[u8], key: &CacheKey) -> Result<ReferenceImage, InvalidReason> {
    let mut r = Reader(payload);
    let (width, height) = (r.u32()?, r.u32()?);
    if (width, height) != (key.width, key.height) {
        return Err(InvalidReason::Malformed("image size differs from the key"));
    }
    let n = width as usize * height as usize;
    // 13 bytes per pixel and 28 of trailer: check before allocating anything of size n.
    let expected = n.checked_mul(13).and_then(|b| b.checked_add(8 + 28));
    if expected != Some(payload.len()) {
        return Err(InvalidReason::Malformed(
            "payload length does not match the image size",
        ));
    }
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
    let mean_stderr = f32::from_le_bytes(r.array()?);
    let rays_cast = r.u64()?;
    let seconds = f64::from_le_bytes(r.array()?);
    let rays_per_second = f64::from_le_bytes(r.array()?);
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
