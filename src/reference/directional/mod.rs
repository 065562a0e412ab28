//! Ray-traced references of the directional quantities: bent normals and screen-space
//! directional occlusion (SSDO), with the AO-only baseline and layer 0's direct light.
//!
//! For the visible surface point x of a pixel (the primary hit, camera-facing normal n and
//! ray origin of the k_A reference), radius R and visibility v_R:
//!
//! - bent normal `b(x) = normalize(Integral of v_R(x, w) w cos(theta) dw)` over the
//!   hemisphere of n, and `b = n` where every direction is blocked;
//! - `L_ssdo(x) = rho_x / pi (E_sky(x) + E_bounce(x))`, the indirect light only, with
//!   `E_sky = Integral of v_R L_sky(w) cos(theta) dw` and
//!   `E_bounce = Integral of (1 - v_R) L_direct(h(x, w)) cos(theta) dw`, h being the first
//!   surface within R ([`Lighting`] defines `L_sky` and `L_direct`);
//! - the AO-only baseline `L_ao(x) = rho_x / pi k_A(x) E_open(n)` ([`ao_baseline`]);
//! - layer 0's unshadowed direct light `L_direct(x)`, an input of screen-space SSDO.
//!
//! Everything comes from one pass of k_A's rays: the same cosine-weighted directions, the
//! same occlusion decisions (k_A's any-hit query), plus a nearest-hit query for each occluded
//! ray to find the surface that bounces light. So [`DirectionalImage::ao`] is bit for bit the
//! k_A reference of [`DirectionalSettings::ao_settings`], and a cached directional reference
//! also provides k_A. Vectors are world space (world up +Y), radiance linear RGB; every
//! directional value of a sky pixel is 0 (its k_A stays 1, as for the k_A reference).

mod baseline;
mod cache;
mod estimate;
mod metrics;
mod space;

pub use baseline::{ao_baseline, ao_baseline_radiance};
pub use cache::{DirectionalKey, DIRECTIONAL_FORMAT_VERSION};
pub use metrics::{bent_normal_metrics, ssdo_metrics, BentNormalMetrics, SsdoMetrics, BENT_NORMAL_MIN_AO};
pub use space::{view_to_world_directions, world_to_view_directions};

use super::integrate::{Integrator, PixelResult};
use super::{
    assemble, AoVariant, MetricsError, ReferenceError, ReferenceImage, ReferenceSettings, RowProgress, Silent,
};
use crate::camera::Camera;
use crate::lighting::Lighting;
use crate::raycast::RayCaster;
use crate::scene::FlatMesh;
use estimate::{DirectionalPixel, Shading};
use glam::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// How to compute a directional reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalSettings {
    /// Near-field radius R, world units (as [`ReferenceSettings::radius`]).
    pub radius: f32,
    /// N, rays per non-sky pixel; at least 1. Standard errors fall as 1/sqrt(N).
    pub rays_per_pixel: u32,
    /// Picks the per-pixel sample rotations, as for k_A; the same seed gives the same image.
    pub seed: u64,
    /// The sky and the sun.
    pub lighting: Lighting,
}

impl DirectionalSettings {
    /// Seed 0 and the default lighting.
    pub fn new(radius: f32, rays_per_pixel: u32) -> Self {
        Self {
            radius,
            rays_per_pixel,
            seed: 0,
            lighting: Lighting::default(),
        }
    }

    /// The k_A reference settings whose rays these are (cosine-weighted; same R, N, seed).
    pub fn ao_settings(&self) -> ReferenceSettings {
        ReferenceSettings {
            radius: self.radius,
            rays_per_pixel: self.rays_per_pixel,
            seed: self.seed,
            variant: AoVariant::CosineWeighted,
        }
    }

    /// Checks the settings the estimator cannot work with.
    pub fn validate(&self) -> Result<(), ReferenceError> {
        self.ao_settings().validate()?;
        self.lighting
            .validate()
            .map_err(|field| ReferenceError::InvalidLighting { field })
    }
}

/// The directional ground truth for one camera. Arrays are row-major, row 0 at the top, one
/// entry per pixel; every directional value of a sky pixel is 0.
#[derive(Clone, Debug, PartialEq)]
pub struct DirectionalImage {
    /// What it was computed with.
    pub settings: DirectionalSettings,
    /// The k_A reference of the same rays (its size, sky mask, depth and timing are this
    /// image's).
    pub ao: ReferenceImage,
    /// n, the camera-facing shading normal of the primary hit, world space, unit.
    pub normal: Vec<Vec3>,
    /// rho_x, the albedo at the primary hit, linear RGB.
    pub albedo: Vec<Vec3>,
    /// b, world space, unit length.
    pub bent_normal: Vec<Vec3>,
    /// Root-mean-square angle by which the estimate of `b` is expected to be off, radians:
    /// the standard error of the mean of v w across b, over its length (0 where every ray is
    /// blocked, since b = n there by definition).
    pub bent_normal_stderr_rad: Vec<f32>,
    /// E_sky, irradiance.
    pub sky_irradiance: Vec<Vec3>,
    pub sky_irradiance_stderr: Vec<Vec3>,
    /// E_bounce, irradiance.
    pub bounce_irradiance: Vec<Vec3>,
    pub bounce_irradiance_stderr: Vec<Vec3>,
    /// L_ssdo = rho / pi (E_sky + E_bounce), radiance towards the camera.
    pub ssdo: Vec<Vec3>,
    pub ssdo_stderr: Vec<Vec3>,
    /// L_ao = rho / pi k_A E_open(n) with the reference's k_A, radiance.
    pub baseline: Vec<Vec3>,
    /// L_direct of the primary hit (its normal facing the camera), radiance.
    pub direct: Vec<Vec3>,
    /// Mean of `bent_normal_stderr_rad` over non-sky pixels, degrees.
    pub mean_bent_normal_stderr_deg: f32,
    /// Mean of `ssdo_stderr` over non-sky pixels and the three channels.
    pub mean_ssdo_stderr: f32,
    /// Occluded rays whose nearest-hit query found no surface, so that their bounce was left
    /// out. The two queries agree exactly by construction; this counts what would show if
    /// they ever did not, and is 0 in every test.
    pub unresolved_bounce_rays: u64,
}

impl DirectionalImage {
    pub fn width(&self) -> u32 {
        self.ao.width
    }

    pub fn height(&self) -> u32 {
        self.ao.height
    }

    pub fn pixel_count(&self) -> usize {
        self.ao.width as usize * self.ao.height as usize
    }

    /// True where the primary ray hit nothing inside the view volume.
    pub fn sky(&self) -> &[bool] {
        &self.ao.sky
    }

    /// The bent normals in `camera`'s view space (the camera the image was computed for).
    pub fn bent_normals_view(&self, camera: &Camera) -> Vec<Vec3> {
        world_to_view_directions(&self.bent_normal, camera)
    }

    /// Checks that every array has width x height entries (an image built or edited by hand
    /// might not).
    pub(crate) fn check_lengths(&self) -> Result<(), MetricsError> {
        let expected = self.pixel_count();
        let lengths = [
            ("ao", self.ao.ao.len()),
            ("sky", self.ao.sky.len()),
            ("normal", self.normal.len()),
            ("albedo", self.albedo.len()),
            ("bent_normal", self.bent_normal.len()),
            ("ssdo", self.ssdo.len()),
        ];
        for (field, len) in lengths {
            if len != expected {
                return Err(MetricsError::MalformedReference { field, len, expected });
            }
        }
        Ok(())
    }
}

/// Computes the directional reference (and with it the k_A reference) on rayon's current
/// pool. `mesh` must be the geometry `caster` was built from (checked by content hash); its
/// albedos must lie in 0..=1.
pub fn compute_directional_reference(
    mesh: &FlatMesh,
    caster: &RayCaster,
    camera: &Camera,
    width: u32,
    height: u32,
    settings: &DirectionalSettings,
) -> Result<DirectionalImage, ReferenceError> {
    compute_directional_reference_with_progress(mesh, caster, camera, width, height, settings, &Silent)
}

/// [`compute_directional_reference`], telling `progress` of every finished row.
pub fn compute_directional_reference_with_progress(
    mesh: &FlatMesh,
    caster: &RayCaster,
    camera: &Camera,
    width: u32,
    height: u32,
    settings: &DirectionalSettings,
    progress: &dyn RowProgress,
) -> Result<DirectionalImage, ReferenceError> {
    settings.validate()?;
    if caster.geometry_hash() != mesh.content_hash() {
        return Err(ReferenceError::CasterMeshMismatch);
    }
    let in_unit_range = |a: &Vec3| a.is_finite() && a.min_element() >= 0.0 && a.max_element() <= 1.0;
    if let Some(vertex) = mesh.albedo.iter().position(|a| !in_unit_range(a)) {
        return Err(ReferenceError::InvalidAlbedo { vertex });
    }
    let start = Instant::now();
    let ao_settings = settings.ao_settings();
    let integrator = Integrator::new(caster, camera, width, height, &ao_settings);
    let shading = Shading {
        mesh,
        lighting: &settings.lighting,
    };
    progress.started("directional reference", height);
    let rows: Vec<Vec<(PixelResult, DirectionalPixel)>> = (0..height)
        .into_par_iter()
        .map(|y| {
            let row = (0..width)
                .map(|x| estimate::pixel(&integrator, &shading, x, y))
                .collect();
            progress.row_done();
            row
        })
        .collect();
    progress.finished();
    let seconds = start.elapsed().as_secs_f64();
    Ok(assemble_directional(*settings, width, height, rows, seconds))
}

/// [`compute_directional_reference`] on a pool of its own with `threads` threads (0 = one
/// per core). The image is bit-identical for every thread count.
pub fn compute_directional_reference_with_threads(
    mesh: &FlatMesh,
    caster: &RayCaster,
    camera: &Camera,
    width: u32,
    height: u32,
    settings: &DirectionalSettings,
    threads: usize,
) -> Result<DirectionalImage, ReferenceError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ReferenceError::ThreadPool(e.to_string()))?;
    pool.install(|| compute_directional_reference(mesh, caster, camera, width, height, settings))
}

/// Joins the rows in order; the means run serially in pixel order, the same for every
/// thread count.
fn assemble_directional(
    settings: DirectionalSettings,
    width: u32,
    height: u32,
    rows: Vec<Vec<(PixelResult, DirectionalPixel)>>,
    seconds: f64,
) -> DirectionalImage {
    let n = width as usize * height as usize;
    let mut ao_rows = Vec::with_capacity(rows.len());
    let mut pixels: Vec<DirectionalPixel> = Vec::with_capacity(n);
    for row in rows {
        let (ao, directional): (Vec<PixelResult>, Vec<DirectionalPixel>) = row.into_iter().unzip();
        ao_rows.push(ao);
        pixels.extend(directional);
    }
    let ao = assemble(width, height, ao_rows, seconds);
    let (mut bent_sum, mut ssdo_sum, mut surfaces) = (0.0f64, 0.0f64, 0usize);
    for (p, &sky) in pixels.iter().zip(&ao.sky) {
        if !sky {
            bent_sum += (p.bent_normal_stderr_rad as f64).to_degrees();
            ssdo_sum += p.ssdo_stderr.as_dvec3().element_sum() / 3.0;
            surfaces += 1;
        }
    }
    let mean = |sum: f64| {
        if surfaces > 0 {
            (sum / surfaces as f64) as f32
        } else {
            0.0
        }
    };
    let field = |f: fn(&DirectionalPixel) -> Vec3| pixels.iter().map(f).collect::<Vec<Vec3>>();
    DirectionalImage {
        settings,
        normal: field(|p| p.normal),
        albedo: field(|p| p.albedo),
        bent_normal: field(|p| p.bent_normal),
        bent_normal_stderr_rad: pixels.iter().map(|p| p.bent_normal_stderr_rad).collect(),
        sky_irradiance: field(|p| p.sky_irradiance),
        sky_irradiance_stderr: field(|p| p.sky_irradiance_stderr),
        bounce_irradiance: field(|p| p.bounce_irradiance),
        bounce_irradiance_stderr: field(|p| p.bounce_irradiance_stderr),
        ssdo: field(|p| p.ssdo),
        ssdo_stderr: field(|p| p.ssdo_stderr),
        baseline: field(|p| p.baseline),
        direct: field(|p| p.direct),
        mean_bent_normal_stderr_deg: mean(bent_sum),
        mean_ssdo_stderr: mean(ssdo_sum),
        unresolved_bounce_rays: pixels.iter().map(|p| p.unresolved).sum(),
        ao,
    }
}

#[cfg(test)]
mod tests;
