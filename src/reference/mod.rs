//! The CPU ray-traced ground truth of k_A, its disk cache, and the error metrics that compare
//! a GPU result against it; and, from the same rays, the references of bent normals and
//! directional occlusion ([`compute_directional_reference`]).
//!
//! [`compute_reference`] renders the reference for a camera: for each pixel the exact primary
//! ray through its centre finds the visible surface; N rays over the hemisphere around its
//! camera-facing normal (cosine-weighted for k_A, uniform for k_U) count how many leave the
//! near field of radius R unoccluded. Primary rays are clipped to the camera's view volume
//! (view depth in [near, far]) as the rasteriser clips them. Rows run in parallel on rayon;
//! the result is a pure function of the inputs and the seed, bit-identical for any thread
//! count.

mod cache;
mod directional;
mod heatmap;
mod integrate;
mod metrics;
pub mod progress;
pub use progress::{RowProgress, Silent};
mod sampling;

pub use crate::lighting::{Lighting, LightingField};
pub use cache::{CacheError, CacheKey, CacheOutcome, InvalidReason, ReferenceCache};
pub use directional::{
    ao_baseline, ao_baseline_radiance, bent_normal_metrics, compute_directional_reference,
    compute_directional_reference_with_progress, compute_directional_reference_with_threads, ssdo_metrics,
    view_to_world_directions, world_to_view_directions, BentNormalMetrics, DirectionalImage, DirectionalKey,
    DirectionalSettings, SsdoMetrics, BENT_NORMAL_MIN_AO, DIRECTIONAL_FORMAT_VERSION,
};
pub use heatmap::{error_heatmap_rgba8, DEFAULT_HEATMAP_SCALE};
pub use integrate::PixelSurface;
pub use metrics::{error_metrics, noise_floor_warning, rmse_below_noise_floor, ErrorMetrics, MetricsError};

use crate::camera::Camera;
use crate::raycast::RayCaster;
use crate::scene::FlatMesh;
use glam::Vec3;
use integrate::{Integrator, PixelResult};
use rayon::prelude::*;
use std::fmt;
use std::time::Instant;

/// Which hemisphere integral the reference estimates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum AoVariant {
    /// k_A = (1/pi) ∫ v_R cos(theta) dw: what every kernel outputs and errors are reported
    /// against.
    #[default]
    CosineWeighted,
    /// k_U = (1/2pi) ∫ v_R dw, the uniform-weighted variant older SSAO descriptions use.
    Uniform,
}

/// How to compute the reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceSettings {
    /// Near-field radius R, world units: an occluder counts when hit at 0 < t <= R. Must be
    /// positive (infinity is allowed and means unbounded visibility).
    pub radius: f32,
    /// N, rays per non-sky pixel; at least 1. The standard error falls as 1/sqrt(N).
    pub rays_per_pixel: u32,
    /// Picks the per-pixel sample rotations; the same seed gives the same image.
    pub seed: u64,
    pub variant: AoVariant,
}

impl ReferenceSettings {
    /// k_A with seed 0.
    pub fn new(radius: f32, rays_per_pixel: u32) -> Self {
        Self {
            radius,
            rays_per_pixel,
            seed: 0,
            variant: AoVariant::CosineWeighted,
        }
    }

    /// Checks the settings the estimator cannot work with.
    pub fn validate(&self) -> Result<(), ReferenceError> {
        if self.radius.is_nan() || self.radius <= 0.0 {
            return Err(ReferenceError::InvalidRadius { radius: self.radius });
        }
        if self.rays_per_pixel == 0 {
            return Err(ReferenceError::ZeroRaysPerPixel);
        }
        Ok(())
    }
}

/// The ground truth for one camera. Images are row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceImage {
    pub width: u32,
    pub height: u32,
    /// Estimated AO per pixel in [0, 1], 1 = fully visible; 1.0 for sky.
    pub ao: Vec<f32>,
    /// True where the primary ray hit nothing inside the view volume.
    pub sky: Vec<bool>,
    /// Layer-0 linear view depth (distance along view -Z), world units; `f32::INFINITY` for sky.
    pub view_depth: Vec<f32>,
    /// Per-pixel binomial standard error sqrt(k (1 - k) / N); 0 for sky.
    pub stderr: Vec<f32>,
    /// Mean of `stderr` over non-sky pixels (0 when there are none).
    pub mean_stderr: f32,
    /// Rays cast: one primary ray per pixel plus N AO rays per non-sky pixel.
    pub rays_cast: u64,
    /// Wall-clock time of the computation, seconds. A cache hit returns the stored value.
    pub seconds: f64,
    /// `rays_cast / seconds` (0 when no time was measured).
    pub rays_per_second: f64,
}

/// Why a reference could not be computed.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ReferenceError {
    InvalidRadius {
        radius: f32,
    },
    ZeroRaysPerPixel,
    /// The ray caster was built from another mesh than the one passed.
    CasterMeshMismatch,
    /// The thread pool for [`compute_reference_with_threads`] could not be created.
    ThreadPool(String),
    /// A [`Lighting`] field is negative, not finite, or (the sun direction) zero.
    InvalidLighting {
        field: LightingField,
    },
    /// A vertex albedo of the mesh is outside 0..=1 or not finite.
    InvalidAlbedo {
        vertex: usize,
    },
}

impl fmt::Display for ReferenceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidRadius { radius } => {
                write!(f, "AO radius must be positive, got {radius}")
            }
            Self::ZeroRaysPerPixel => write!(f, "the reference needs at least one ray per pixel"),
            Self::CasterMeshMismatch => {
                write!(f, "the ray caster was built from a different mesh")
            }
            Self::ThreadPool(e) => write!(f, "cannot create the reference's thread pool: {e}"),
            Self::InvalidLighting { field } => write!(
                f,
                "lighting field `{}` must be finite and non-negative (the sun direction non-zero)",
                field.name()
            ),
            Self::InvalidAlbedo { vertex } => {
                write!(f, "albedo of vertex {vertex} is not within 0..=1")
            }
        }
    }
}

impl std::error::Error for ReferenceError {}

/// Computes the reference on rayon's current pool (the global one unless called inside
/// `ThreadPool::install`). `mesh` must be the geometry `caster` was built from (checked by
/// content hash, so a caster can never be paired with another mesh's cache key).
pub fn compute_reference(
    mesh: &FlatMesh,
    caster: &RayCaster,
    camera: &Camera,
    width: u32,
    height: u32,
    settings: &ReferenceSettings,
) -> Result<ReferenceImage, ReferenceError> {
    compute_reference_with_progress(mesh, caster, camera, width, height, settings, &progress::Silent)
}

/// [`compute_reference`], telling `progress` of every finished row.
pub fn compute_reference_with_progress(
    mesh: &FlatMesh,
    caster: &RayCaster,
    camera: &Camera,
    width: u32,
    height: u32,
    settings: &ReferenceSettings,
    progress: &dyn RowProgress,
) -> Result<ReferenceImage, ReferenceError> {
    settings.validate()?;
    if caster.geometry_hash() != mesh.content_hash() {
        return Err(ReferenceError::CasterMeshMismatch);
    }
    let start = Instant::now();
    let integrator = Integrator::new(caster, camera, width, height, settings);
    progress.started("reference", height);
    let rows: Vec<Vec<PixelResult>> = (0..height)
        .into_par_iter()
        .map(|y| {
            let row = (0..width).map(|x| integrator.pixel(x, y)).collect();
            progress.row_done();
            row
        })
        .collect();
    progress.finished();
    Ok(assemble(width, height, rows, start.elapsed().as_secs_f64()))
}

/// [`compute_reference`] on a pool of its own with `threads` threads (0 = rayon's default,
/// one per core). The image is bit-identical for every thread count.
pub fn compute_reference_with_threads(
    mesh: &FlatMesh,
    caster: &RayCaster,
    camera: &Camera,
    width: u32,
    height: u32,
    settings: &ReferenceSettings,
    threads: usize,
) -> Result<ReferenceImage, ReferenceError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ReferenceError::ThreadPool(e.to_string()))?;
    pool.install(|| compute_reference(mesh, caster, camera, width, height, settings))
}

/// The AO rays the reference casts for pixel (x, y): where they start, their directions, and
/// the radius they are tested against. `None` for sky. For debugging and for feeding the same
/// rays to another ray tracer.
pub fn pixel_ao_rays(
    caster: &RayCaster,
    camera: &Camera,
    (x, y): (u32, u32),
    (width, height): (u32, u32),
    settings: &ReferenceSettings,
) -> Result<Option<(PixelSurface, Vec<Vec3>)>, ReferenceError> {
    settings.validate()?;
    let integrator = Integrator::new(caster, camera, width, height, settings);
    let Some(surface) = integrator.surface(x, y) else {
        return Ok(None);
    };
    let frame = sampling::Frame::around(surface.normal);
    let dirs = (0..settings.rays_per_pixel as usize)
        .map(|i| integrator.ray_direction(x, y, &frame, i))
        .collect();
    Ok(Some((surface, dirs)))
}

/// Joins the rows in order; the sums run serially in pixel order so that they are the same
/// for every thread count.
fn assemble(width: u32, height: u32, rows: Vec<Vec<PixelResult>>, seconds: f64) -> ReferenceImage {
    let n = width as usize * height as usize;
    let mut img = ReferenceImage {
        width,
        height,
        ao: Vec::with_capacity(n),
        sky: Vec::with_capacity(n),
        view_depth: Vec::with_capacity(n),
        stderr: Vec::with_capacity(n),
        mean_stderr: 0.0,
        rays_cast: 0,
        seconds,
        rays_per_second: 0.0,
    };
    let (mut stderr_sum, mut surfaces) = (0.0f64, 0usize);
    for p in rows.into_iter().flatten() {
        img.ao.push(p.ao);
        img.sky.push(p.surface.is_none());
        img.view_depth
            .push(p.surface.map_or(f32::INFINITY, |s| s.view_depth));
        img.stderr.push(p.stderr);
        img.rays_cast += p.rays;
        if p.surface.is_some() {
            stderr_sum += p.stderr as f64;
            surfaces += 1;
        }
    }
    if surfaces > 0 {
        img.mean_stderr = (stderr_sum / surfaces as f64) as f32;
    }
    if seconds > 0.0 {
        img.rays_per_second = img.rays_cast as f64 / seconds;
    }
    img
}
