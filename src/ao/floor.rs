//! The fetch floor (shaders-glsl/fetch_floor.comp, DESIGN.md §10): a kernel that makes the
//! same depth fetches per pixel as an AO configuration and does no AO math. A method's AO time
//! divided by its floor's time says how far it is from being fetch-bound.

use super::{AoError, AoMethod, AoParams, AoSettings};
use crate::camera::Camera;
use crate::peel::{LayeredGBuffer, MAX_LAYERS};
use crate::vk::ash::vk;
use crate::vk::{Access, BindingKind, Bound, ComputePipeline, Gpu, GpuTimer, Image, ImageDesc, Use};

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
        let bindings = [
            BindingKind::UniformBuffer,
            BindingKind::StorageImage,
            BindingKind::SampledImageArray(MAX_LAYERS),
        ];
        Ok(Self {
            pipeline: ComputePipeline::new(gpu, "fetch_floor.comp", &bindings, 0)?,
        })
    }

    /// GPU milliseconds of one floor dispatch matching `settings` on `gbuffer`.
    pub fn time_ms(
        &self,
        gpu: &Gpu,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
    ) -> Result<f64, AoError> {
        settings.validate()?;
        let Some(depths) = super::layer_depth_slots(gbuffer) else {
            return Ok(0.0);
        };
        let (width, height) = (gbuffer.width, gbuffer.height);
        let mut params = AoParams::for_frame(camera, width, height, gbuffer.layers.len() as u32, settings);
        params.directions = samples_per_pixel(settings) as i32;
        params.steps = 1;
        let ubo = params.upload(gpu, "floor params")?;
        let out = Image::new(
            gpu,
            &ImageDesc {
                format: vk::Format::R32_SFLOAT,
                width,
                height,
                layers: 1,
                usage: vk::ImageUsageFlags::STORAGE,
            },
            "floor output",
        )?;
        let set = self.pipeline.descriptor_set(&[
            Bound::UniformBuffer(&ubo),
            Bound::StorageImage(&out),
            Bound::SampledImages(&depths),
        ])?;
        let timer = GpuTimer::new(gpu, 1)?;
        gpu.submit_once(|rec| {
            for layer in &gbuffer.layers {
                rec.declare(&[Use::Image(&layer.depth, Access::COMPUTE_SAMPLED_READ)]);
            }
            rec.declare(&[Use::Image(&out, Access::COMPUTE_STORAGE_WRITE)]);
            rec.begin_region(&timer, "floor")?;
            rec.dispatch(
                &self.pipeline,
                &set,
                &[],
                [width.div_ceil(8), height.div_ceil(8), 1],
            )?;
            rec.end_region(&timer, "floor")
        })?;
        Ok(timer.read()?.first().map_or(0.0, |t| t.ms))
    }
}
