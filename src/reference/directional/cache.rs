//! Cache entries of directional references, in the same folder as the k_A entries and framed
//! the same way (magic `"LAODIR\r\n"`).
//!
//! The key is the k_A key of the same rays (geometry hash, camera, resolution, R, N, seed,
//! cosine-weighted variant, k_A format version) followed by everything colour adds: the
//! albedo hash and the lighting's bits. The payload is the embedded k_A payload, then the
//! directional arrays:
//!
//! ```text
//! k_A payload (see the k_A cache)
//! normal, albedo, bent_normal       vec3 f32 x n each
//! bent_normal_stderr_rad            f32 x n
//! sky_irradiance, its stderr, bounce_irradiance, its stderr, ssdo, its stderr,
//! baseline, direct                  vec3 f32 x n each
//! mean_bent_normal_stderr_deg f32, mean_ssdo_stderr f32, unresolved_bounce_rays u64
//! ```
//!
//! [`ReferenceCache::get_or_compute_directional`] also stores the embedded k_A image under
//! its own key when that entry is missing, so a later k_A request for the same rays is a hit.

use super::{DirectionalImage, DirectionalSettings};
use crate::camera::Camera;
use crate::reference::cache::envelope::{self, Format, Reader, Writer};
use crate::reference::cache::{decode_payload, encode_payload, payload_len};
use crate::reference::{CacheError, CacheKey, CacheOutcome, InvalidReason, ReferenceCache};
use crate::scene::{FlatMesh, Fnv1a};
use glam::Vec3;
use std::path::PathBuf;

/// Bump whenever the directional file layout or estimator changes what an entry means.
pub const DIRECTIONAL_FORMAT_VERSION: u32 = 1;
const FORMAT: Format = Format {
    magic: b"LAODIR\r\n",
    version: DIRECTIONAL_FORMAT_VERSION,
};
/// vec3 arrays per pixel in the payload (see the module docs).
const VEC3_ARRAYS: usize = 11;
/// Bytes of the directional part per pixel and of its trailer.
const BYTES_PER_PIXEL: usize = 4 * (3 * VEC3_ARRAYS + 1);
const TRAILER: usize = 4 + 4 + 8;

/// Everything a directional reference depends on, in canonical byte form.
#[derive(Clone, Debug, PartialEq)]
pub struct DirectionalKey {
    ao: CacheKey,
    bytes: Vec<u8>,
    settings: DirectionalSettings,
}

impl DirectionalKey {
    /// The key for a directional reference of `mesh` seen by `camera`.
    pub fn new(
        mesh: &FlatMesh,
        camera: &Camera,
        width: u32,
        height: u32,
        settings: &DirectionalSettings,
    ) -> Self {
        Self::from_hashes(
            mesh.content_hash(),
            mesh.albedo_hash(),
            camera,
            width,
            height,
            settings,
        )
    }

    /// The same key from precomputed [`FlatMesh::content_hash`] and [`FlatMesh::albedo_hash`].
    pub fn from_hashes(
        geometry_hash: u64,
        albedo_hash: u64,
        camera: &Camera,
        width: u32,
        height: u32,
        settings: &DirectionalSettings,
    ) -> Self {
        let ao = CacheKey::from_geometry_hash(geometry_hash, camera, width, height, &settings.ao_settings());
        let mut w = Writer::default();
        w.u32(DIRECTIONAL_FORMAT_VERSION);
        w.bytes(&ao.bytes);
        w.u64(albedo_hash);
        settings.lighting.key_bits().iter().for_each(|&b| w.u32(b));
        Self {
            ao,
            bytes: w.0,
            settings: *settings,
        }
    }

    /// The key of the k_A reference these rays also give.
    pub fn ao_key(&self) -> &CacheKey {
        &self.ao
    }

    /// File name of the entry: a hash of the key (a collision only costs a recomputation).
    pub fn file_name(&self) -> String {
        let mut h = Fnv1a::default();
        h.write(&self.bytes);
        format!("directional-{:016x}.bin", h.finish())
    }
}

impl ReferenceCache {
    /// Where the directional entry for `key` lives.
    pub fn directional_path_for(&self, key: &DirectionalKey) -> PathBuf {
        self.dir().join(key.file_name())
    }

    /// The directional entry for `key`: `Ok(None)` when there is none, `Err` when there is one
    /// that must not be trusted.
    pub fn load_directional(&self, key: &DirectionalKey) -> Result<Option<DirectionalImage>, InvalidReason> {
        match envelope::read(&self.directional_path_for(key))? {
            None => Ok(None),
            Some(bytes) => decode(&bytes, key).map(Some),
        }
    }

    /// Writes the directional entry for `key` atomically; returns its path.
    pub fn store_directional(
        &self,
        key: &DirectionalKey,
        image: &DirectionalImage,
    ) -> Result<PathBuf, CacheError> {
        envelope::write_atomically(self.dir(), &key.file_name(), &encode(key, image))
    }

    /// The cached directional image for `key`, or else `compute()`'s, which is then stored,
    /// together with its k_A image under [`DirectionalKey::ao_key`] unless a valid k_A entry
    /// exists. Errors of `compute` pass through; a failed store is reported in the outcome.
    pub fn get_or_compute_directional<E>(
        &self,
        key: &DirectionalKey,
        compute: impl FnOnce() -> Result<DirectionalImage, E>,
    ) -> Result<(DirectionalImage, CacheOutcome), E> {
        let invalid = match self.load_directional(key) {
            Ok(Some(image)) => return Ok((image, CacheOutcome::Hit)),
            Ok(None) => None,
            Err(reason) => Some(reason),
        };
        let image = compute()?;
        let mut store_error = self.store_directional(key, &image).err();
        if !matches!(self.load(key.ao_key()), Ok(Some(_))) {
            let ao_error = self.store(key.ao_key(), &image.ao).err();
            store_error = store_error.or(ao_error);
        }
        let outcome = match invalid {
            None => CacheOutcome::Miss { store_error },
            Some(reason) => CacheOutcome::Recomputed { reason, store_error },
        };
        Ok((image, outcome))
    }
}

fn vec3s(w: &mut Writer, v: &[Vec3]) {
    v.iter().for_each(|c| w.f32s(&c.to_array()));
}

fn read_vec3s(r: &mut Reader<'_>, n: usize) -> Result<Vec<Vec3>, InvalidReason> {
    Ok(r.f32s(3 * n)?.chunks_exact(3).map(Vec3::from_slice).collect())
}

pub(super) fn encode(key: &DirectionalKey, img: &DirectionalImage) -> Vec<u8> {
    let n = img.pixel_count();
    let mut w = Writer(Vec::with_capacity(
        payload_len(n).unwrap_or(0) + BYTES_PER_PIXEL * n + TRAILER,
    ));
    encode_payload(&mut w, &img.ao);
    vec3s(&mut w, &img.normal);
    vec3s(&mut w, &img.albedo);
    vec3s(&mut w, &img.bent_normal);
    w.f32s(&img.bent_normal_stderr_rad);
    for v in [
        &img.sky_irradiance,
        &img.sky_irradiance_stderr,
        &img.bounce_irradiance,
        &img.bounce_irradiance_stderr,
        &img.ssdo,
        &img.ssdo_stderr,
        &img.baseline,
        &img.direct,
    ] {
        vec3s(&mut w, v);
    }
    w.f32(img.mean_bent_normal_stderr_deg);
    w.f32(img.mean_ssdo_stderr);
    w.u64(img.unresolved_bounce_rays);
    FORMAT.seal(&key.bytes, &w.0)
}

fn decode(bytes: &[u8], key: &DirectionalKey) -> Result<DirectionalImage, InvalidReason> {
    let payload = FORMAT.open(bytes, &key.bytes)?;
    let (width, height) = (key.ao.width, key.ao.height);
    let n = width as usize * height as usize;
    // Checked before anything of the image's size is allocated.
    let expected = payload_len(n).and_then(|ao| {
        n.checked_mul(BYTES_PER_PIXEL)
            .and_then(|d| d.checked_add(ao + TRAILER))
    });
    if expected != Some(payload.len()) {
        return Err(InvalidReason::Malformed(
            "payload length does not match the image size",
        ));
    }
    let mut r = Reader(payload);
    let ao = decode_payload(&mut r, width, height)?;
    let normal = read_vec3s(&mut r, n)?;
    let albedo = read_vec3s(&mut r, n)?;
    let bent_normal = read_vec3s(&mut r, n)?;
    let bent_normal_stderr_rad = r.f32s(n)?;
    let mut next = || read_vec3s(&mut r, n);
    let (sky_irradiance, sky_irradiance_stderr) = (next()?, next()?);
    let (bounce_irradiance, bounce_irradiance_stderr) = (next()?, next()?);
    let (ssdo, ssdo_stderr) = (next()?, next()?);
    let (baseline, direct) = (next()?, next()?);
    let mean_bent_normal_stderr_deg = r.f32()?;
    let mean_ssdo_stderr = r.f32()?;
    let unresolved_bounce_rays = r.u64()?;
    debug_assert!(r.is_empty(), "the length check covers the whole payload");
    Ok(DirectionalImage {
        settings: key.settings,
        ao,
        normal,
        albedo,
        bent_normal,
        bent_normal_stderr_rad,
        sky_irradiance,
        sky_irradiance_stderr,
        bounce_irradiance,
        bounce_irradiance_stderr,
        ssdo,
        ssdo_stderr,
        baseline,
        direct,
        mean_bent_normal_stderr_deg,
        mean_ssdo_stderr,
        unresolved_bounce_rays,
    })
}
