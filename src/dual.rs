//! Dual resolution (DESIGN.md §5): the expensive part of AO (large radius, every layer) at half
//! resolution, the near-field detail (small radius, layer 0) at full resolution, joined by a
//! joint bilateral upsample. Shaders `downsample.comp` and `upsample.comp`.
//!
//! AO is low-frequency at the large radius, so a quarter of the pixels resolve it; what half
//! resolution loses is contact detail in creases, which the small-radius full-resolution term
//! restores. The two terms are combined by their minimum (see [`Combine`]).

use crate::ao::{AoError, AoOutput, AoPass, AoSettings};
use crate::camera::Camera;
use crate::peel::{Layer, LayeredGBuffer, DEPTH_FORMAT, NORMAL_FORMAT};
use crate::vk::ash::vk;
use crate::vk::{Access, BindingKind, Bound, ComputePipeline, Gpu, GpuTimer, Image, ImageDesc, Use};

/// How the half-resolution (large radius) and full-resolution (small radius) terms combine.
///
/// Measured with ssao-normal high, K = 4, 161x121, reference 256 rays (RMSE, full resolution /
/// min / product): cornell 0.038 / 0.042 / 0.063, halo 0.011 / 0.008 / 0.008, thin 0.039 /
/// 0.034 / 0.039. Both terms already count the near field (the large radius contains the small
/// one), so the product counts contact occlusion twice; the minimum does not.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Combine {
    /// k = k_large * k_small: independent visibility factors.
    Product,
    /// k = min(k_large, k_small): the darker term wins.
    Min,
}

/// Settings of the dual-resolution mode, on top of the method's [`AoSettings`] (whose radius
/// is the large radius).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DualSettings {
    /// Small radius as a fraction of the large one: 1/4 keeps the full-resolution term inside a
    /// few pixels, where half resolution loses detail.
    pub small_radius_fraction: f32,
    /// The full-resolution term's sample counts are the method's low preset's.
    pub combine: Combine,
    /// Relative depth difference at which the upsample's depth weight falls to 1/e; 2% rejects
    /// every real edge of the built-in scenes while tolerating the slope across a 2x2 block.
    pub depth_tolerance: f32,
    /// Exponent of the normal weight: 8 halves the weight at about 16 degrees.
    pub normal_power: f32,
    /// Layers the full-resolution small-radius term reads. All of them by default: with layer 0
    /// alone the small term brings the single-layer halos back (thin: RMSE 0.146 instead of
    /// 0.035 in the measurement above).
    pub small_layers: u32,
}

impl Default for DualSettings {
    fn default() -> Self {
        Self {
            small_radius_fraction: 0.25,
            combine: Combine::Min,
            depth_tolerance: 0.02,
            normal_power: 8.0,
            small_layers: crate::peel::MAX_LAYERS,
        }
    }
}

/// The downsample and upsample pipelines.
pub struct DualPass {
    downsample: ComputePipeline,
    upsample: ComputePipeline,
}

const UPSAMPLE_PUSH_BYTES: u32 = 32;
const DOWNSAMPLE_PUSH_BYTES: u32 = 24;

/// Half of a size, rounded up, so an odd last row or column keeps a texel.
pub fn half_size(full: u32) -> u32 {
    full.div_ceil(2)
}

impl DualPass {
    pub fn new(gpu: &Gpu) -> Result<Self, AoError> {
        use BindingKind::{SampledImage as S, StorageImage as St};
        Ok(Self {
            downsample: ComputePipeline::new(gpu, "downsample.comp", &[S, S, St, St], DOWNSAMPLE_PUSH_BYTES)?,
            upsample: ComputePipeline::new(
                gpu,
                "upsample.comp",
                &[S, S, S, S, S, S, St],
                UPSAMPLE_PUSH_BYTES,
            )?,
        })
    }

    /// Dual-resolution AO of layer 0 of `gbuffer`. `ao_ms` is the GPU time of everything after
    /// the peel: downsample, both AO terms and the upsample.
    pub fn run(
        &self,
        gpu: &Gpu,
        pass: &AoPass,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
        dual: &DualSettings,
    ) -> Result<AoOutput, AoError> {
        settings.validate()?;
        if !(dual.small_radius_fraction > 0.0 && dual.small_radius_fraction <= 1.0) {
            return Err(AoError::InvalidSettings(format!(
                "small_radius_fraction {} outside (0, 1]",
                dual.small_radius_fraction
            )));
        }
        let (fw, fh) = (gbuffer.width, gbuffer.height);
        let (hw, hh) = (half_size(fw), half_size(fh));
        let Some(first) = gbuffer.layers.first() else {
            // All sky: the full-resolution pass writes 1 everywhere without dispatching a kernel.
            return pass.run(gpu, gbuffer, camera, settings);
        };
        let has_normals = first.normal.is_some();
        let mut ms = 0.0;
        let half = self.downsample_layers(gpu, gbuffer, hw, hh, has_normals, &mut ms)?;
        let large = pass.run(gpu, &half, camera, settings)?;
        ms += large.ao_ms;
        let mut small_settings = AoSettings::new(settings.method, crate::ao::Preset::Low, settings.radius);
        small_settings.radius = settings.radius * dual.small_radius_fraction;
        small_settings.intensity = settings.intensity;
        small_settings.frame_index = settings.frame_index;
        let small = pass.run_layers(gpu, gbuffer, camera, &small_settings, dual.small_layers)?;
        ms += small.ao_ms;

        let (out, upsample_ms) =
            self.upsample(gpu, first, &half.layers[0], &large.image, &small.image, dual)?;
        ms += upsample_ms;
        Ok(AoOutput {
            image: out,
            ao_ms: ms,
        })
    }

    /// The joint bilateral upsample of `half_ao` (guided by layer 0 at both resolutions)
    /// combined with `small_ao`; returns the full-resolution result and its GPU time.
    pub fn upsample(
        &self,
        gpu: &Gpu,
        first: &Layer,
        half: &Layer,
        half_ao: &Image,
        small_ao: &Image,
        dual: &DualSettings,
    ) -> Result<(Image, f64), AoError> {
        let (fw, fh) = (first.depth.width, first.depth.height);
        let (hw, hh) = (half.depth.width, half.depth.height);
        if (hw, hh) != (half_size(fw), half_size(fh))
            || (half_ao.width, half_ao.height) != (hw, hh)
            || (small_ao.width, small_ao.height) != (fw, fh)
        {
            return Err(AoError::InvalidSettings(
                "upsample: inconsistent image sizes".into(),
            ));
        }
        let has_normals = first.normal.is_some() && half.normal.is_some();
        let out = Image::new(
            gpu,
            &ImageDesc {
                format: vk::Format::R32_SFLOAT,
                width: fw,
                height: fh,
                layers: 1,
                usage: vk::ImageUsageFlags::STORAGE
                    | vk::ImageUsageFlags::SAMPLED
                    | vk::ImageUsageFlags::TRANSFER_SRC,
            },
            "dual ao",
        )?;
        let full_normal = first.normal.as_ref().unwrap_or(&first.depth);
        let half_normal = half.normal.as_ref().unwrap_or(&half.depth);
        let set = self.upsample.descriptor_set(&[
            Bound::SampledImage(&first.depth),
            Bound::SampledImage(full_normal),
            Bound::SampledImage(&half.depth),
            Bound::SampledImage(half_normal),
            Bound::SampledImage(half_ao),
            Bound::SampledImage(small_ao),
            Bound::StorageImage(&out),
        ])?;
        let mut push = Vec::with_capacity(UPSAMPLE_PUSH_BYTES as usize);
        for v in [fw as i32, fh as i32, hw as i32, hh as i32] {
            push.extend_from_slice(&v.to_le_bytes());
        }
        push.extend_from_slice(&dual.depth_tolerance.to_le_bytes());
        push.extend_from_slice(&dual.normal_power.to_le_bytes());
        push.extend_from_slice(&((dual.combine == Combine::Min) as i32).to_le_bytes());
        push.extend_from_slice(&(has_normals as i32).to_le_bytes());
        let timer = GpuTimer::new(gpu, 1)?;
        gpu.submit_once(|rec| {
            let mut inputs = vec![
                &first.depth,
                full_normal,
                &half.depth,
                half_normal,
                half_ao,
                small_ao,
            ];
            inputs.dedup_by(|a, b| std::ptr::eq(*a, *b));
            for img in inputs {
                rec.declare(&[Use::Image(img, Access::COMPUTE_SAMPLED_READ)]);
            }
            rec.declare(&[Use::Image(&out, Access::COMPUTE_STORAGE_WRITE)]);
            rec.begin_region(&timer, "upsample")?;
            rec.dispatch(&self.upsample, &set, &push, [fw.div_ceil(8), fh.div_ceil(8), 1])?;
            rec.end_region(&timer, "upsample")
        })?;
        let ms = timer.read()?.first().map_or(0.0, |t| t.ms);
        Ok((out, ms))
    }

    /// Every layer at half resolution, by the rule in downsample.comp.
    pub fn downsample_layers(
        &self,
        gpu: &Gpu,
        gbuffer: &LayeredGBuffer,
        hw: u32,
        hh: u32,
        has_normals: bool,
        ms: &mut f64,
    ) -> Result<LayeredGBuffer, AoError> {
        let usage =
            vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_SRC;
        let image = |format, name: &str| {
            Image::new(
                gpu,
                &ImageDesc {
                    format,
                    width: hw,
                    height: hh,
                    layers: 1,
                    usage,
                },
                name,
            )
        };
        let mut layers = Vec::new();
        for _ in &gbuffer.layers {
            layers.push(Layer {
                depth: image(DEPTH_FORMAT, "half depth")?,
                normal: if has_normals {
                    Some(image(NORMAL_FORMAT, "half normal")?)
                } else {
                    None
                },
            });
        }
        // Without normals the normal slots hold a tiny placeholder the shader never touches.
        let placeholder = if has_normals {
            None
        } else {
            Some(image(NORMAL_FORMAT, "half normal placeholder")?)
        };
        let mut sets = Vec::new();
        for (full, half) in gbuffer.layers.iter().zip(&layers) {
            let full_normal = full.normal.as_ref().unwrap_or(&full.depth);
            let half_normal = half
                .normal
                .as_ref()
                .or(placeholder.as_ref())
                .unwrap_or(&half.depth);
            sets.push(self.downsample.descriptor_set(&[
                Bound::SampledImage(&full.depth),
                Bound::SampledImage(full_normal),
                Bound::StorageImage(&half.depth),
                Bound::StorageImage(half_normal),
            ])?);
        }
        let mut push = Vec::with_capacity(DOWNSAMPLE_PUSH_BYTES as usize);
        for v in [
            gbuffer.width as i32,
            gbuffer.height as i32,
            hw as i32,
            hh as i32,
            has_normals as i32,
            0,
        ] {
            push.extend_from_slice(&v.to_le_bytes());
        }
        let timer = GpuTimer::new(gpu, 1)?;
        gpu.submit_once(|rec| {
            rec.begin_region(&timer, "downsample")?;
            for ((full, half), set) in gbuffer.layers.iter().zip(&layers).zip(&sets) {
                rec.declare(&[Use::Image(&full.depth, Access::COMPUTE_SAMPLED_READ)]);
                if let Some(n) = &full.normal {
                    rec.declare(&[Use::Image(n, Access::COMPUTE_SAMPLED_READ)]);
                }
                rec.declare(&[Use::Image(&half.depth, Access::COMPUTE_STORAGE_WRITE)]);
                if let Some(n) = half.normal.as_ref().or(placeholder.as_ref()) {
                    rec.declare(&[Use::Image(n, Access::COMPUTE_STORAGE_WRITE)]);
                }
                rec.dispatch(&self.downsample, set, &push, [hw.div_ceil(8), hh.div_ceil(8), 1])?;
            }
            rec.end_region(&timer, "downsample")
        })?;
        *ms += timer.read()?.first().map_or(0.0, |t| t.ms);
        Ok(LayeredGBuffer {
            width: hw,
            height: hh,
            layers,
            coverage_px: gbuffer.coverage_px.clone(),
            gbuffer_ms: 0.0,
        })
    }
}
