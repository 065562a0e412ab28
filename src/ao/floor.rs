//! The fetch floor (shaders-glsl/fetch_floor.comp, DESIGN.md §10): a kernel that makes the
//! same depth fetches per pixel as an AO configuration and does no AO math. A method's AO time
//! divided by its floor's time says how far it is from being fetch-bound.

use super::{AoError, AoMethod, AoParams, AoSettings, OUTPUT_USAGE, PARAMS_USAGE};
use crate::camera::Camera;
use crate::peel::GBufferView;
use crate::vk::ash::vk;
use crate::vk::{Bound, Buffer, ComputePipeline, Gpu, Image, ImageDesc, MemoryLocation, Recorder};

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

/// What the floor writes: an R32F image the size of the G-buffer and its parameter block.
pub struct FloorTargets {
    pub image: Image,
    params: Buffer,
}

impl FloorTargets {
    pub fn new(gpu: &Gpu, width: u32, height: u32) -> Result<Self, AoError> {
        let desc = ImageDesc::single_layer(vk::Format::R32_SFLOAT, width, height, OUTPUT_USAGE);
        Ok(Self {
            image: Image::new(gpu, &desc, "fetch floor")?,
            params: Buffer::new(
                gpu,
                AoParams::SIZE_BYTES as u64,
                PARAMS_USAGE,
                MemoryLocation::GpuOnly,
                "fetch floor params",
            )?,
        })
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
        gbuffer: &GBufferView<'_>,
        camera: &Camera,
        settings: &AoSettings,
        targets: &FloorTargets,
    ) -> Result<(), AoError> {
        settings.validate()?;
        let (width, height) = gbuffer.image_size();
        if (targets.image.width, targets.image.height) != (width, height) {
            return Err(AoError::InvalidSettings(format!(
                "floor targets are {}x{}, the G-buffer {width}x{height}",
                targets.image.width, targets.image.height
            )));
        }
        let Some(depths) = super::layer_depth_slots(gbuffer) else {
            rec.clear_color(&targets.image, [1.0; 4]);
            return Ok(());
        };
        let mut params = AoParams::for_frame(camera, width, height, gbuffer.layers.len() as u32, settings)
            .in_gbuffer(gbuffer);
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
    /// and one submission; a benchmark keeps [`FloorTargets`] and calls [`FetchFloor::record`]).
    pub fn time_ms(
        &self,
        gpu: &Gpu,
        gbuffer: &GBufferView<'_>,
        camera: &Camera,
        settings: &AoSettings,
    ) -> Result<f64, AoError> {
        let (width, height) = gbuffer.image_size();
        let targets = FloorTargets::new(gpu, width, height)?;
        crate::timing::record_frames(gpu, 0, 1, |rec, _| {
            self.record(rec, gbuffer, camera, settings, &targets)
        })
    }
}
