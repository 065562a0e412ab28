//! Bent normals and SSDO of a run (`--outputs bent-normals,ssdo`): read back from the
//! pipeline, written as `bent_normal.exr` (world-space unit vectors), `ssdo.exr` (indirect
//! radiance) and `direct.exr` (layer 0's unshadowed sunlight), sky pixels 0; with
//! `--reference N` also the directional reference (`bent_normal_reference.exr`,
//! `ssdo_reference.exr`) and the AO-only baseline of this run's own k_A (`ssdo_baseline.exr`),
//! and the errors of both quantities.

use crate::error::RenderError;
use glam::Vec3;
use layered_ao::camera::Camera;
use layered_ao::image_io::write_exr_rgb_f32;
use std::path::Path;

/// What `--outputs` writes.
pub const FILES: [&str; 3] = ["bent_normal.exr", "ssdo.exr", "direct.exr"];
/// What `--outputs` writes with `--reference N`.
pub const REFERENCE_FILES: [&str; 3] = [
    "bent_normal_reference.exr",
    "ssdo_reference.exr",
    "ssdo_baseline.exr",
];

/// The pipeline's directional images of the last frame, on the host.
pub use crate::common::directional::DirectionalImages as GpuDirectional;

/// Writes the files of what `images` holds; returns how many.
pub fn write(images: &GpuDirectional, dir: &Path) -> Result<usize, RenderError> {
    let values = [&images.bent_world, &images.ssdo, &images.direct];
    let mut written = 0;
    for (name, image) in FILES.iter().zip(values) {
        if let Some(values) = image {
            write_rgb(&dir.join(name), images.width, images.height, values)?;
            written += 1;
        }
    }
    Ok(written)
}

pub fn write_rgb(path: &Path, width: u32, height: u32, values: &[Vec3]) -> Result<(), RenderError> {
    let texels: Vec<[f32; 3]> = values.iter().map(|v| v.to_array()).collect();
    Ok(write_exr_rgb_f32(path, width, height, &texels)?)
}

/// The errors against the directional reference, for `metrics.json` (`error.bent_normal`,
/// `error.ssdo`).
pub struct DirectionalSummary {
    /// Mean and 95th-percentile angle (degrees) over the non-sky pixels with reference k_A at
    /// least 0.02.
    pub bent_normal: Option<(f64, f64, usize)>,
    /// RMSE and PSNR of the SSDO radiance and of the baseline `rho / pi k_A E_open(n)` with
    /// this run's k_A, against the reference's `L_ssdo`.
    pub ssdo: Option<(f64, f64, f64, f64)>,
    /// Rays per pixel, "hit" / "computed" / "recomputed (why)".
    pub rays_per_pixel: u32,
    pub cache: String,
    /// The reference's own standard errors: bent-normal angle (degrees) and radiance.
    pub mean_bent_normal_stderr_deg: f32,
    pub mean_ssdo_stderr: f32,
    /// Pixels the reference sees a surface in but the G-buffer's layer 0 does not (edge
    /// pixels; the bent normal compared there is the reference's normal, the radiance 0).
    pub sky_mismatch_px: usize,
}

pub use imp::reference;

#[cfg(feature = "reference")]
mod imp {
    use super::*;
    use crate::cli::Options;
    use crate::common::directional::errors::errors;
    use crate::setup::Setup;
    use crate::warn;
    use layered_ao::raycast::RayCaster;
    use layered_ao::reference::{compute_directional_reference, DirectionalKey, DirectionalSettings};
    use layered_ao::reference::{CacheOutcome, ReferenceCache};

    /// The directional reference of `camera` (cached beside the k_A references, which it
    /// also stores: the k_A reference of the same rays is then a cache hit), the reference
    /// files written, and the errors of `gpu` and of the baseline of `ao`. `None` for
    /// `--reference 0`.
    pub fn reference(
        setup: &Setup,
        options: &Options,
        radius: f32,
        camera: &Camera,
        ao: &[f32],
        gpu: &GpuDirectional,
    ) -> Result<Option<DirectionalSummary>, RenderError> {
        let rays = options.ao.reference_rays;
        if rays == 0 {
            return Ok(None);
        }
        let (w, h) = (options.width_px, options.height_px);
        let settings = DirectionalSettings::new(radius, rays);
        let key = DirectionalKey::new(&setup.flat, camera, w, h, &settings);
        let cache = ReferenceCache::new(&options.ao.cache_dir);
        let (reference, outcome) = cache.get_or_compute_directional(&key, || {
            warn(&format!(
                "ray-tracing the directional reference: {w} x {h} px, {rays} rays per pixel, radius {radius}"
            ));
            let caster = RayCaster::new(&setup.flat);
            compute_directional_reference(&setup.flat, &caster, camera, w, h, &settings)
        })?;
        let note = match &outcome {
            CacheOutcome::Hit => "hit".to_string(),
            CacheOutcome::Miss { .. } => "computed".to_string(),
            CacheOutcome::Recomputed { reason, .. } => format!("recomputed ({reason})"),
        };
        if let CacheOutcome::Miss { store_error: Some(e) }
        | CacheOutcome::Recomputed {
            store_error: Some(e), ..
        } = &outcome
        {
            warn(&e.to_string());
        }
        let dir = &options.out_dir;
        write_rgb(&dir.join(REFERENCE_FILES[0]), w, h, &reference.bent_normal)?;
        write_rgb(&dir.join(REFERENCE_FILES[1]), w, h, &reference.ssdo)?;
        let e = errors(gpu, ao, &reference)?;
        write_rgb(&dir.join(REFERENCE_FILES[2]), w, h, &e.baseline)?;
        let bent_normal = e.bent_normal.map(|m| (m.mean_deg, m.p95_deg, m.pixels));
        let ssdo = e.ssdo.map(|m| (m.rmse, m.psnr, m.rmse_baseline, m.psnr_baseline));
        let sky_mismatch_px = e.sky_mismatch_px;
        Ok(Some(DirectionalSummary {
            bent_normal,
            ssdo,
            rays_per_pixel: rays,
            cache: note,
            mean_bent_normal_stderr_deg: reference.mean_bent_normal_stderr_deg,
            mean_ssdo_stderr: reference.mean_ssdo_stderr,
            sky_mismatch_px,
        }))
    }
}

/// Without the `reference` feature there is no ground truth; `--reference N > 0` was refused
/// before any work.
#[cfg(not(feature = "reference"))]
mod imp {
    use super::*;

    pub fn reference(
        _setup: &crate::setup::Setup,
        _options: &crate::cli::Options,
        _radius: f32,
        _camera: &Camera,
        _ao: &[f32],
        _gpu: &GpuDirectional,
    ) -> Result<Option<DirectionalSummary>, RenderError> {
        Ok(None)
    }
}
