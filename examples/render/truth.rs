//! The ground truth for `--reference N`: one cached reference per camera, and the error of an
//! AO image against it. Runs after the GPU context is gone (the CPU work can take minutes, and
//! the device is not held through it).

use crate::cli::Options;
use crate::error::RenderError;
use crate::output::ReferenceSummary;
use crate::sequence::FrameRun;
use crate::setup::Setup;
use layered_ao::camera::Camera;

/// The reference of `camera` and the error of `ao` against it, with `reference.exr` and
/// `error.png` written; `None` for `--reference 0`.
pub fn single(
    setup: &Setup,
    options: &Options,
    radius: f32,
    camera: &Camera,
    ao: &[f32],
) -> Result<Option<ReferenceSummary>, RenderError> {
    imp::single(setup, options, radius, camera, ao)
}

/// A reference for every frame of a multi-frame run (each frame's camera is its own cache
/// entry): fills each frame's [`FrameErrors`] for its unfiltered and filtered AO, and returns
/// the summary of the last frame's result `last_ao` (what `ao.exr` holds), with
/// `reference.exr` and `error.png` of that frame written. `None` for `--reference 0`.
pub fn per_frame(
    setup: &Setup,
    options: &Options,
    radius: f32,
    frames: &mut [FrameRun],
    last_ao: &[f32],
) -> Result<Option<ReferenceSummary>, RenderError> {
    imp::per_frame(setup, options, radius, frames, last_ao)
}

#[cfg(feature = "reference")]
mod imp {
    use super::*;
    use crate::output::{self, ErrorPair, FrameErrors};
    use crate::warn;
    use layered_ao::raycast::RayCaster;
    use layered_ao::reference::{
        compute_reference, error_heatmap_rgba8, error_metrics, noise_floor_warning, CacheKey, CacheOutcome,
        ReferenceCache, ReferenceImage, ReferenceSettings, DEFAULT_HEATMAP_SCALE,
    };
    use std::cell::OnceCell;

    /// The cache and the ray caster, built once for all frames (the BVH only when a frame
    /// misses the cache).
    struct Truth<'a> {
        setup: &'a Setup,
        width_px: u32,
        height_px: u32,
        settings: ReferenceSettings,
        cache: ReferenceCache,
        caster: OnceCell<RayCaster>,
    }

    impl<'a> Truth<'a> {
        fn new(setup: &'a Setup, options: &Options, radius: f32) -> Option<Self> {
            let rays_per_pixel = options.ao.reference_rays;
            (rays_per_pixel > 0).then(|| Truth {
                setup,
                width_px: options.width_px,
                height_px: options.height_px,
                // The reference integrates over the same radius the kernel used.
                settings: ReferenceSettings::new(radius, rays_per_pixel),
                cache: ReferenceCache::new(&options.ao.cache_dir),
                caster: OnceCell::new(),
            })
        }

        /// The reference of `camera` and how the cache answered ("hit", "computed",
        /// "recomputed (why)").
        fn reference(&self, camera: &Camera) -> Result<(ReferenceImage, String), RenderError> {
            let (w, h) = (self.width_px, self.height_px);
            let flat = &self.setup.flat;
            let key = CacheKey::new(flat, camera, w, h, &self.settings);
            let (reference, outcome) = self.cache.get_or_compute(&key, || {
                warn(&format!(
                    "ray-tracing the reference: {w} x {h} px, {} rays per pixel, radius {}",
                    self.settings.rays_per_pixel, self.settings.radius
                ));
                let caster = self.caster.get_or_init(|| RayCaster::new(flat));
                compute_reference(flat, caster, camera, w, h, &self.settings)
            })?;
            let store_error = match &outcome {
                CacheOutcome::Hit => None,
                CacheOutcome::Miss { store_error } => store_error.as_ref(),
                CacheOutcome::Recomputed { reason, store_error } => {
                    warn(&format!(
                        "reference cache entry {} was not used ({reason}); recomputed it",
                        self.cache.path_for(&key).display()
                    ));
                    store_error.as_ref()
                }
            };
            if let Some(e) = store_error {
                // The image is still good; only the next run pays for it again.
                warn(&e.to_string());
            }
            let note = match &outcome {
                CacheOutcome::Hit => "hit".to_string(),
                CacheOutcome::Miss { .. } => "computed".to_string(),
                CacheOutcome::Recomputed { reason, .. } => format!("recomputed ({reason})"),
            };
            Ok((reference, note))
        }

        /// Every metric of `ao` against `reference`, the noise-floor warning printed, and
        /// `reference.exr` / `error.png` written.
        fn summary(
            &self,
            options: &Options,
            ao: &[f32],
            reference: &ReferenceImage,
            cache: String,
        ) -> Result<ReferenceSummary, RenderError> {
            let m = error_metrics(ao, reference)?;
            let noise_warning = noise_floor_warning(m.rmse, f64::from(reference.mean_stderr));
            if let Some(text) = &noise_warning {
                warn(&format!("warning: {text}"));
            }
            let heatmap = error_heatmap_rgba8(ao, reference, DEFAULT_HEATMAP_SCALE)?;
            output::write_reference(
                &options.out_dir,
                self.width_px,
                self.height_px,
                &reference.ao,
                &heatmap,
            )?;
            Ok(ReferenceSummary {
                rays_per_pixel: self.settings.rays_per_pixel,
                mean_stderr: reference.mean_stderr,
                rays_per_second: reference.rays_per_second,
                seconds: reference.seconds,
                cache,
                rmse: m.rmse,
                mae: m.mae,
                bias: m.bias,
                psnr: m.psnr,
                p95: m.p95,
                edge_rmse: m.edge_rmse,
                pixels: m.pixels,
                edge_pixels: m.edge_pixels,
                heatmap_scale: DEFAULT_HEATMAP_SCALE,
                noise_floor_warning: noise_warning,
            })
        }
    }

    fn pair(ao: &[f32], reference: &ReferenceImage) -> Result<ErrorPair, RenderError> {
        let m = error_metrics(ao, reference)?;
        Ok(ErrorPair {
            rmse: m.rmse,
            edge_rmse: m.edge_rmse,
        })
    }

    pub fn single(
        setup: &Setup,
        options: &Options,
        radius: f32,
        camera: &Camera,
        ao: &[f32],
    ) -> Result<Option<ReferenceSummary>, RenderError> {
        let Some(truth) = Truth::new(setup, options, radius) else {
            return Ok(None);
        };
        let (reference, cache) = truth.reference(camera)?;
        truth.summary(options, ao, &reference, cache).map(Some)
    }

    pub fn per_frame(
        setup: &Setup,
        options: &Options,
        radius: f32,
        frames: &mut [FrameRun],
        last_ao: &[f32],
    ) -> Result<Option<ReferenceSummary>, RenderError> {
        let Some(truth) = Truth::new(setup, options, radius) else {
            return Ok(None);
        };
        let count = frames.len();
        let mut last = None;
        for (k, run) in frames.iter_mut().enumerate() {
            let (reference, cache) = truth.reference(&run.camera)?;
            // The sequence keeps every frame's host copies when a reference is asked for; they
            // are freed as soon as their errors are known.
            if let Some(images) = run.images.take() {
                run.errors = Some(FrameErrors {
                    unfiltered: pair(&images.unfiltered, &reference)?,
                    filtered: images
                        .filtered
                        .as_deref()
                        .map(|f| pair(f, &reference))
                        .transpose()?,
                    mean_stderr: reference.mean_stderr,
                    cache: cache.clone(),
                });
            }
            if k + 1 == count {
                last = Some(truth.summary(options, last_ao, &reference, cache)?);
            }
        }
        Ok(last)
    }
}

/// Without the `reference` feature there is no ground truth; `--reference N > 0` was refused
/// before any work (`main::refuse_unavailable`).
#[cfg(not(feature = "reference"))]
mod imp {
    use super::*;

    pub fn single(
        _setup: &Setup,
        _options: &Options,
        _radius: f32,
        _camera: &Camera,
        _ao: &[f32],
    ) -> Result<Option<ReferenceSummary>, RenderError> {
        Ok(None)
    }

    pub fn per_frame(
        _setup: &Setup,
        _options: &Options,
        _radius: f32,
        _frames: &mut [FrameRun],
        _last_ao: &[f32],
    ) -> Result<Option<ReferenceSummary>, RenderError> {
        Ok(None)
    }
}
