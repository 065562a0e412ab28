//! The fetch floor (shaders-glsl/fetch_floor.comp, DESIGN.md §10): a kernel that makes the
//! same depth fetches per pixel as an AO configuration and does no AO math. A method's AO time
//! divided by its floor's time says how far it is from being fetch-bound.

use super::{AoError, AoMethod, AoParams, AoSettings, AoTargets};
use crate::camera::Camera;
use crate::peel::LayeredGBuffer;
use crate::vk::{Bound, ComputePipeline, Gpu, Recorder};

/// Samples per pixel a method's kernel takes for these settings; each sample reads up to every
/// layer. An upper bound: kernels stop early when a ray is blocked or leaves the screen.
pub fn samples_per_pixel(settings: &AoSettings) -> u32 {
    let (d, s) = (settings.directions, settings.steps);
    match settings.method {
        // One point per sample.
        AoMethod::Ssao => d,
        AoMethod::SsaoNormal | AoMethod::Hbao => d * s,
        // Both sides of every slice.
        AoMethod::Gtao => 2 * d * s,
    }
}

pub struct FetchFloor {
    pipeline: ComputePipeline,
}

impl FetchFloor {
    pub fn new(gpu: &Gpu) -> Result<Self, AoError> {
        Ok(Self {
            pipeline: ComputePipeline::new(gpu, "fetch_floor.comp")?,
        })
    }

    /// Records one floor dispatch matching `settings` on `gbuffer` into `targets.image` (its
    /// parameter block is rewritten in the command stream, as [`super::AoPass::record`] does),
    /// so a benchmark can record many frames into one submission. A G-buffer without layers
    /// clears the output: the kernels dispatch nothing there either.
    pub fn record(
        &self,
        rec: &mut Recorder<'_>,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
        targets: &AoTargets,
    ) -> Result<(), AoError> {
        settings.validate()?;
        let (width, height) = (gbuffer.width, gbuffer.height);
        if (targets.width(), targets.height()) != (width, height) {
            return Err(AoError::InvalidSettings(format!(
                "floor targets are {}x{}, the G-buffer {width}x{height}",
                targets.width(),
                targets.height()
            )));
        }
        let Some(depths) = super::layer_depth_slots(gbuffer) else {
            rec.clear_color(&targets.image, [1.0; 4]);
            return Ok(());
        };
        let mut params = AoParams::for_frame(camera, width, height, gbuffer.layers.len() as u32, settings);
        params.directions = samples_per_pixel(settings) as i32;
        params.steps = 1;
        rec.update_buffer(&targets.params, params.to_bytes())?;
        let set = self.pipeline.descriptor_set(&[
            Bound::UniformBuffer(&targets.params),
            Bound::StorageImage(&targets.image),
            Bound::SampledImages(&depths),
        ])?;
        rec.dispatch(&self.pipeline, &set, &(), [width, height])?;
        Ok(())
    }

    /// GPU milliseconds of one floor dispatch matching `settings` on `gbuffer` (its own targets
    /// and one submission; a benchmark keeps [`AoTargets`] and calls [`FetchFloor::record`]).
    pub fn time_ms(
        &self,
        gpu: &Gpu,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
    ) -> Result<f64, AoError> {
        let targets = AoTargets::new(gpu, gbuffer.width, gbuffer.height, false)?;
        crate::timing::record_frames(gpu, 0, 1, |rec, _| {
            self.record(rec, gbuffer, camera, settings, &targets)
        })
    }
}
