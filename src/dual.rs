//! Dual resolution (DESIGN.md §5): the expensive part of AO (large radius, every layer) at half
//! resolution, the near-field detail (small radius, layer 0) at full resolution, joined by a
//! joint bilateral upsample. Shaders `downsample.comp` and `upsample.comp`.
//!
//! AO is low-frequency at the large radius, so a quarter of the pixels resolve it; what half
//! resolution loses is contact detail in creases, which the small-radius full-resolution term
//! restores. The two terms are combined by their minimum (see [`Combine`]).

use crate::ao::{AoError, AoMethod, AoOutput, AoPass, AoSettings, AoTargets, Preset, OUTPUT_USAGE};
use crate::camera::Camera;
use crate::peel::{Layer, LayeredGBuffer, DEPTH_FORMAT, MAX_LAYERS, NORMAL_FORMAT};
use crate::vk::ash::vk;
use crate::vk::{
    Access, BindingKind, Bound, ComputePipeline, Gpu, GpuTimer, Image, ImageDesc, Recorder, Use,
};

/// How the half-resolution (large radius) and full-resolution (small radius) terms combine.
///
/// Measured with ssao-normal high, K = 4, 161x121, reference 256 rays (RMSE, full resolution /
/// min / product): cornell 0.038 / 0.042 / 0.063, halo 0.011 / 0.008 / 0.008, thin 0.039 /
/// 0.034 / 0.039. hbao high (the k_U form before issue 5), K = 4, 640x480, 256 rays (dual/full RMSE, min / product): cornell
/// 0.995 / 1.084, halo 0.997 / 0.997, spheres 0.971 / 0.955, thin 0.947 / 0.956. Both terms
/// already count the near field (the large radius contains the small one), so the product
/// counts contact occlusion twice; the minimum does not.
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
    /// Directions and steps of the full-resolution small-radius term; `None` takes
    /// [`small_term_samples`] for the method.
    pub small_directions: Option<u32>,
    pub small_steps: Option<u32>,
    /// Directions and steps of the half-resolution large-radius term; `None` takes
    /// [`large_term_directions`] and the method's steps.
    pub large_directions: Option<u32>,
    pub large_steps: Option<u32>,
}

impl Default for DualSettings {
    fn default() -> Self {
        Self {
            small_radius_fraction: 0.25,
            combine: Combine::Min,
            depth_tolerance: 0.02,
            normal_power: 8.0,
            small_layers: MAX_LAYERS,
            small_directions: None,
            small_steps: None,
            large_directions: None,
            large_steps: None,
        }
    }
}

impl DualSettings {
    pub fn validate(&self) -> Result<(), AoError> {
        if !(self.small_radius_fraction > 0.0 && self.small_radius_fraction <= 1.0) {
            return Err(AoError::InvalidSettings(format!(
                "small_radius_fraction {} outside (0, 1]",
                self.small_radius_fraction
            )));
        }
        let upsample_ok = self.depth_tolerance > 0.0
            && self.depth_tolerance.is_finite()
            && self.normal_power >= 0.0
            && self.normal_power.is_finite();
        if !upsample_ok {
            return Err(AoError::InvalidSettings(format!(
                "upsample depth_tolerance {} / normal_power {}: must be finite, > 0 / >= 0",
                self.depth_tolerance, self.normal_power
            )));
        }
        Ok(())
    }

    /// The settings of the half-resolution large-radius term for the method's `settings`.
    pub fn large_settings(&self, settings: &AoSettings) -> AoSettings {
        let mut large = *settings;
        let directions = large_term_directions(settings.method, settings.directions);
        large.directions = self.large_directions.unwrap_or(directions);
        large.steps = self.large_steps.unwrap_or(settings.steps);
        large
    }

    /// The settings of the full-resolution small-radius term for the method's `settings`.
    pub fn small_settings(&self, settings: &AoSettings) -> AoSettings {
        let mut small = AoSettings::new(settings.method, Preset::Low, settings.radius);
        small.radius = settings.radius * self.small_radius_fraction;
        small.intensity = settings.intensity;
        small.thickness = settings.thickness;
        small.frame_index = settings.frame_index;
        let (directions, steps) = small_term_samples(settings.method);
        small.directions = self.small_directions.unwrap_or(directions);
        small.steps = self.small_steps.unwrap_or(steps);
        small
    }
}

/// Default directions of the half-resolution large-radius term, for a method run with
/// `directions` at full resolution.
///
/// hbao: three quarters of them (high: 6 instead of 8). The upsample blends up to four
/// half-resolution texels, each with its own rotation, into every pixel, so a pixel's large
/// term already sees more directions than one texel marches. Measured (hbao high, K = 4,
/// 640x480, 256 reference rays, 5 timed frames, 2-core lavapipe; dual/full AO time and RMSE,
/// geometric means over cornell, halo, spheres, thin): 8 directions 0.402x the time at 0.974x
/// the RMSE, 6 directions 0.312x at 0.977x (per scene the RMSE moved by at most +0.005 of
/// itself). That was the k_U form of hbao; with the k_A form (issue 5) 8 directions did not
/// bring cornell back either (dual/full RMSE 1.185 against 6 directions' 1.225 with the 2 x 2
/// small term; the small term's directions did, see [`small_term_samples`]). The other methods
/// keep their directions (not measured yet).
pub fn large_term_directions(method: AoMethod, directions: u32) -> u32 {
    match method {
        AoMethod::Hbao => (3 * directions).div_ceil(4).max(1),
        _ => directions,
    }
}

/// Default sample counts (directions, steps) of the small-radius full-resolution term.
///
/// hbao: 3 directions x 1 step. Its radius is a quarter of the large one, a few pixels, and
/// the one step lands at a jittered distance in it (the kernel dithers the step position per
/// pixel), so directions, not steps, resolve the crease detail this term adds. Measured
/// (hbao high, K = 4, 640x480, 256 reference rays, 3 timed frames, 2-core lavapipe, 2026-12-17;
/// dual/full RMSE per scene cornell / halo / spheres / thin and their geometric mean):
/// 3 x 2 1.013 / 0.973 / 0.907 / 0.883, 0.942; 3 x 1 0.963 / 0.973 / 0.895 / 0.903, 0.933;
/// 4 x 1 0.905 / 0.973 / 0.883 / 0.902, 0.915; 2 x 1 1.092 / 0.973 / 0.917 / 0.928, 0.975.
/// In process CPU time of the whole dual chain over full resolution (steadier than GPU time on
/// a shared machine; two interleaved runs each, same scenes) 3 x 1 cost 0.349 and 0.390
/// against 3 x 2's 0.387 and 0.440, and 4 x 1 the same as 3 x 2. So 3 x 1 is cheaper than the
/// previous 3 x 2 and no less accurate in the mean; 2 x 1 saves more but puts cornell at the
/// edge of the 10% allowance. The other methods keep their low preset's counts (not measured
/// yet).
pub fn small_term_samples(method: AoMethod) -> (u32, u32) {
    match method {
        AoMethod::Hbao => (3, 1),
        other => {
            let low = AoSettings::new(other, Preset::Low, 1.0);
            (low.directions, low.steps)
        }
    }
}

/// The downsample and upsample pipelines.
pub struct DualPass {
    downsample: ComputePipeline,
    upsample: ComputePipeline,
}

const UPSAMPLE_PUSH_BYTES: u32 = 32;
const DOWNSAMPLE_PUSH_BYTES: u32 = 32;
/// Storage bindings of downsample.comp for the half-resolution depth layers.
const DOWNSAMPLE_DEPTH_SLOTS: usize = MAX_LAYERS as usize;

/// Half of a size, rounded up, so an odd last row or column keeps a texel.
pub fn half_size(full: u32) -> u32 {
    full.div_ceil(2)
}

const HALF_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::STORAGE.as_raw()
        | vk::ImageUsageFlags::SAMPLED.as_raw()
        | vk::ImageUsageFlags::TRANSFER_SRC.as_raw(),
);

/// Everything dual resolution writes, created once for a size and reused frame after frame:
/// the half-resolution G-buffer (every layer's depth, layer 0's normal), the targets of the
/// half-resolution (large radius) and full-resolution (small radius) AO, and the combined
/// output [`DualTargets::image`].
pub struct DualTargets {
    /// The result: R32F k_A at full resolution.
    pub image: Image,
    half: LayeredGBuffer,
    /// Bound to downsample.comp's normal slot when the G-buffer has no normals.
    normal_placeholder: Option<Image>,
    large: AoTargets,
    small: AoTargets,
}

impl DualTargets {
    /// Targets for a `width` x `height` G-buffer of at most `layers` layers. `has_normals`
    /// must match the G-buffers recorded with them; `with_blur` makes room for the blur of the
    /// half-resolution term (the AO settings' `blur`).
    pub fn new(
        gpu: &Gpu,
        width: u32,
        height: u32,
        layers: u32,
        has_normals: bool,
        with_blur: bool,
    ) -> Result<Self, AoError> {
        if width == 0 || height == 0 || !(1..=MAX_LAYERS).contains(&layers) {
            return Err(AoError::InvalidSettings(format!(
                "dual targets {width}x{height} with {layers} layers (1..={MAX_LAYERS})"
            )));
        }
        let (hw, hh) = (half_size(width), half_size(height));
        let image = |format, w, h, usage, name: &str| {
            Image::new(gpu, &ImageDesc::single_layer(format, w, h, usage), name)
        };
        let mut half_layers = Vec::with_capacity(layers as usize);
        for k in 0..layers {
            half_layers.push(Layer {
                depth: image(DEPTH_FORMAT, hw, hh, HALF_USAGE, "half depth")?,
                // Only layer 0's normal is read (by the kernels and the upsample).
                normal: match has_normals && k == 0 {
                    true => Some(image(NORMAL_FORMAT, hw, hh, HALF_USAGE, "half normal")?),
                    false => None,
                },
            });
        }
        let normal_placeholder = match has_normals {
            true => None,
            // The smallest image that satisfies the binding; the shader never touches it.
            false => Some(image(NORMAL_FORMAT, 1, 1, HALF_USAGE, "half normal placeholder")?),
        };
        Ok(Self {
            image: image(vk::Format::R32_SFLOAT, width, height, OUTPUT_USAGE, "dual ao")?,
            half: LayeredGBuffer {
                width: hw,
                height: hh,
                layers: half_layers,
                coverage_px: Vec::new(),
                gbuffer_ms: 0.0,
            },
            normal_placeholder,
            large: AoTargets::new(gpu, hw, hh, with_blur)?,
            small: AoTargets::new(gpu, width, height, false)?,
        })
    }

    pub fn width(&self) -> u32 {
        self.image.width
    }

    pub fn height(&self) -> u32 {
        self.image.height
    }

    /// The most layers these targets hold.
    pub fn layers(&self) -> u32 {
        self.half.layers.len() as u32
    }

    fn has_normals(&self) -> bool {
        self.normal_placeholder.is_none()
    }

    /// Whether a G-buffer and settings fit these targets (size, layer count, normals, blur).
    fn check(&self, gbuffer: &LayeredGBuffer, settings: &AoSettings) -> Result<(), AoError> {
        let g_normals = gbuffer.layers.first().is_none_or(|l| l.normal.is_some());
        let fits = (self.width(), self.height()) == (gbuffer.width, gbuffer.height)
            && gbuffer.layers.len() as u32 <= self.layers()
            && (gbuffer.layers.is_empty() || g_normals == self.has_normals())
            && (settings.blur.is_none() || self.large.has_blur());
        match fits {
            true => Ok(()),
            false => Err(AoError::InvalidSettings(format!(
                "dual targets ({}x{}, {} layers, normals {}, blur {}) do not fit a {}x{} G-buffer of \
                 {} layers (normals {g_normals}, blur {})",
                self.width(),
                self.height(),
                self.layers(),
                self.has_normals(),
                self.large.has_blur(),
                gbuffer.width,
                gbuffer.height,
                gbuffer.layers.len(),
                settings.blur.is_some()
            ))),
        }
    }
}

/// GPU time of each stage of one dual-resolution run, milliseconds ([`DualPass::run_stages`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DualStageTimes {
    pub downsample_ms: f64,
    /// Half resolution, large radius, every layer (blur included when configured).
    pub large_ms: f64,
    /// Full resolution, small radius.
    pub small_ms: f64,
    /// Joint bilateral upsample fused with the combination.
    pub upsample_ms: f64,
}

impl DualStageTimes {
    pub fn total_ms(&self) -> f64 {
        self.downsample_ms + self.large_ms + self.small_ms + self.upsample_ms
    }
}

const STAGES: [&str; 4] = ["downsample", "large", "small", "upsample"];

impl DualPass {
    pub fn new(gpu: &Gpu) -> Result<Self, AoError> {
        use BindingKind::{SampledImage as S, StorageImage as St};
        let mut down = vec![BindingKind::SampledImageArray(MAX_LAYERS), S];
        down.extend([St; DOWNSAMPLE_DEPTH_SLOTS]);
        down.push(St);
        Ok(Self {
            downsample: ComputePipeline::new(gpu, "downsample.comp", &down, DOWNSAMPLE_PUSH_BYTES)?,
            upsample: ComputePipeline::new(
                gpu,
                "upsample.comp",
                &[S, S, S, S, S, S, St],
                UPSAMPLE_PUSH_BYTES,
            )?,
        })
    }

    /// Dual-resolution AO of layer 0 of `gbuffer`: makes targets, records the whole chain into
    /// one command buffer, submits and waits. `ao_ms` is the GPU time of everything after the
    /// peel (downsample, both AO terms, upsample). A renderer that runs every frame keeps
    /// [`DualTargets`] and calls [`DualPass::record`].
    pub fn run(
        &self,
        gpu: &Gpu,
        pass: &AoPass,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
        dual: &DualSettings,
    ) -> Result<AoOutput, AoError> {
        let (out, times) = self.run_timed(gpu, pass, gbuffer, camera, settings, dual, false)?;
        Ok(AoOutput {
            image: out,
            ao_ms: times.first().copied().unwrap_or(0.0),
        })
    }

    /// As [`DualPass::run`], with every stage in a timing region of its own (each region ends
    /// with an execution barrier, so the stages' sum is slightly above `run`'s time).
    pub fn run_stages(
        &self,
        gpu: &Gpu,
        pass: &AoPass,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
        dual: &DualSettings,
    ) -> Result<(AoOutput, DualStageTimes), AoError> {
        let (out, t) = self.run_timed(gpu, pass, gbuffer, camera, settings, dual, true)?;
        let at = |i: usize| t.get(i).copied().unwrap_or(0.0);
        let times = DualStageTimes {
            downsample_ms: at(0),
            large_ms: at(1),
            small_ms: at(2),
            upsample_ms: at(3),
        };
        Ok((
            AoOutput {
                image: out,
                ao_ms: times.total_ms(),
            },
            times,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    fn run_timed(
        &self,
        gpu: &Gpu,
        pass: &AoPass,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
        dual: &DualSettings,
        per_stage: bool,
    ) -> Result<(Image, Vec<f64>), AoError> {
        settings.validate()?;
        dual.validate()?;
        let has_normals = gbuffer.layers.first().is_none_or(|l| l.normal.is_some());
        let layers = (gbuffer.layers.len() as u32).clamp(1, MAX_LAYERS);
        let (w, h) = (gbuffer.width, gbuffer.height);
        let targets = DualTargets::new(gpu, w, h, layers, has_normals, settings.blur.is_some())?;
        let timer = GpuTimer::new(gpu, STAGES.len() as u32)?;
        // `record` checks everything before it records a command, so a refusal leaves an empty
        // timing region behind, never half a chain.
        let mut refused = None;
        gpu.submit_once(|rec| {
            if !per_stage {
                rec.begin_region(&timer, "ao")?;
            }
            let stage_timer = per_stage.then_some(&timer);
            match self.record_chain(rec, pass, gbuffer, camera, settings, dual, &targets, stage_timer) {
                Err(AoError::Vk(e)) => return Err(e),
                Err(other) => refused = Some(other),
                Ok(()) => {}
            }
            if !per_stage {
                rec.end_region(&timer, "ao")?;
            }
            Ok(())
        })?;
        if let Some(e) = refused {
            return Err(e);
        }
        let times = timer.read()?.iter().map(|t| t.ms).collect();
        Ok((targets.image, times))
    }

    /// Records dual-resolution AO of layer 0 of `gbuffer` into `targets.image` (downsample,
    /// large-radius AO at half resolution, small-radius AO at full resolution, upsample and
    /// combination) into a command buffer being recorded. Declares every use, so the recorder
    /// places the barriers; submits nothing. `targets` must have been made for the G-buffer's
    /// size, at least its layer count, its normals and the settings' blur.
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        rec: &mut Recorder<'_>,
        pass: &AoPass,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
        dual: &DualSettings,
        targets: &DualTargets,
    ) -> Result<(), AoError> {
        self.record_chain(rec, pass, gbuffer, camera, settings, dual, targets, None)
    }

    #[allow(clippy::too_many_arguments)]
    fn record_chain(
        &self,
        rec: &mut Recorder<'_>,
        pass: &AoPass,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
        dual: &DualSettings,
        targets: &DualTargets,
        timer: Option<&GpuTimer>,
    ) -> Result<(), AoError> {
        settings.validate()?;
        dual.validate()?;
        targets.check(gbuffer, settings)?;
        let small_settings = dual.small_settings(settings);
        small_settings.validate()?;
        let large_settings = dual.large_settings(settings);
        large_settings.validate()?;
        let Some(first) = gbuffer.layers.first() else {
            // All sky: AO 1 everywhere, and no kernel runs.
            rec.clear_color(&targets.image, [1.0; 4]);
            return Ok(());
        };
        let begin = |rec: &mut Recorder<'_>, i: usize| match timer {
            Some(t) => rec.begin_region(t, STAGES[i]),
            None => Ok(()),
        };
        let end = |rec: &mut Recorder<'_>, i: usize| match timer {
            Some(t) => rec.end_region(t, STAGES[i]),
            None => Ok(()),
        };
        begin(rec, 0)?;
        self.record_downsample(rec, gbuffer, &targets.half, targets.normal_placeholder.as_ref())?;
        end(rec, 0)?;
        begin(rec, 1)?;
        // The half-resolution G-buffer holds the targets' layer count; only this frame's
        // layers are read (the rest hold EMPTY).
        let layers = gbuffer.layers.len() as u32;
        pass.record(
            rec,
            &targets.half,
            camera,
            &large_settings,
            layers,
            &targets.large,
        )?;
        end(rec, 1)?;
        begin(rec, 2)?;
        pass.record(
            rec,
            gbuffer,
            camera,
            &small_settings,
            dual.small_layers,
            &targets.small,
        )?;
        end(rec, 2)?;
        begin(rec, 3)?;
        let half0 = &targets.half.layers[0];
        self.record_upsample(
            rec,
            first,
            half0,
            &targets.large.image,
            &targets.small.image,
            &targets.image,
            dual,
        )?;
        end(rec, 3)?;
        Ok(())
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
        let out = Image::new(
            gpu,
            &ImageDesc::single_layer(
                vk::Format::R32_SFLOAT,
                first.depth.width,
                first.depth.height,
                OUTPUT_USAGE,
            ),
            "dual ao",
        )?;
        let timer = GpuTimer::new(gpu, 1)?;
        let mut refused = None;
        gpu.submit_once(|rec| {
            rec.begin_region(&timer, "upsample")?;
            match self.record_upsample(rec, first, half, half_ao, small_ao, &out, dual) {
                Err(AoError::Vk(e)) => return Err(e),
                Err(other) => refused = Some(other),
                Ok(()) => {}
            }
            rec.end_region(&timer, "upsample")
        })?;
        if let Some(e) = refused {
            return Err(e);
        }
        let ms = timer.read()?.first().map_or(0.0, |t| t.ms);
        Ok((out, ms))
    }

    #[allow(clippy::too_many_arguments)]
    fn record_upsample(
        &self,
        rec: &mut Recorder<'_>,
        first: &Layer,
        half: &Layer,
        half_ao: &Image,
        small_ao: &Image,
        out: &Image,
        dual: &DualSettings,
    ) -> Result<(), AoError> {
        let (fw, fh) = (first.depth.width, first.depth.height);
        let (hw, hh) = (half.depth.width, half.depth.height);
        if (hw, hh) != (half_size(fw), half_size(fh))
            || (half_ao.width, half_ao.height) != (hw, hh)
            || (small_ao.width, small_ao.height) != (fw, fh)
            || (out.width, out.height) != (fw, fh)
        {
            return Err(AoError::InvalidSettings(
                "upsample: inconsistent image sizes".into(),
            ));
        }
        let has_normals = first.normal.is_some() && half.normal.is_some();
        let full_normal = first.normal.as_ref().unwrap_or(&first.depth);
        let half_normal = half.normal.as_ref().unwrap_or(&half.depth);
        let set = self.upsample.descriptor_set(&[
            Bound::SampledImage(&first.depth),
            Bound::SampledImage(full_normal),
            Bound::SampledImage(&half.depth),
            Bound::SampledImage(half_normal),
            Bound::SampledImage(half_ao),
            Bound::SampledImage(small_ao),
            Bound::StorageImage(out),
        ])?;
        let mut push = Vec::with_capacity(UPSAMPLE_PUSH_BYTES as usize);
        for v in [fw as i32, fh as i32, hw as i32, hh as i32] {
            push.extend_from_slice(&v.to_le_bytes());
        }
        push.extend_from_slice(&dual.depth_tolerance.to_le_bytes());
        push.extend_from_slice(&dual.normal_power.to_le_bytes());
        push.extend_from_slice(&((dual.combine == Combine::Min) as i32).to_le_bytes());
        push.extend_from_slice(&(has_normals as i32).to_le_bytes());
        let mut inputs = vec![
            &first.depth,
            full_normal,
            &half.depth,
            half_normal,
            half_ao,
            small_ao,
        ];
        inputs.sort_by_key(|i| i.handle());
        inputs.dedup_by_key(|i| i.handle());
        for img in inputs {
            rec.declare(&[Use::Image(img, Access::COMPUTE_SAMPLED_READ)]);
        }
        rec.declare(&[Use::Image(out, Access::COMPUTE_STORAGE_WRITE)]);
        rec.dispatch(&self.upsample, &set, &push, [fw.div_ceil(8), fh.div_ceil(8), 1])?;
        Ok(())
    }

    /// Every layer at half resolution, by the rule in downsample.comp, into new images (the
    /// stand-alone form of the first stage, for tests and tools); `ms` gets its GPU time added.
    pub fn downsample_layers(
        &self,
        gpu: &Gpu,
        gbuffer: &LayeredGBuffer,
        hw: u32,
        hh: u32,
        has_normals: bool,
        ms: &mut f64,
    ) -> Result<LayeredGBuffer, AoError> {
        if (hw, hh) != (half_size(gbuffer.width), half_size(gbuffer.height)) {
            return Err(AoError::InvalidSettings(format!(
                "downsample of {}x{} to {hw}x{hh}: expected half the size, rounded up",
                gbuffer.width, gbuffer.height
            )));
        }
        let g_normals = gbuffer.layers.first().is_none_or(|l| l.normal.is_some());
        if has_normals != g_normals {
            return Err(AoError::InvalidSettings(format!(
                "downsample: has_normals {has_normals}, the G-buffer's normals {g_normals}"
            )));
        }
        let layers = (gbuffer.layers.len() as u32).clamp(1, MAX_LAYERS);
        let targets = DualTargets::new(gpu, gbuffer.width, gbuffer.height, layers, has_normals, false)?;
        if gbuffer.layers.is_empty() {
            return Ok(LayeredGBuffer {
                layers: Vec::new(),
                ..targets.half
            });
        }
        let timer = GpuTimer::new(gpu, 1)?;
        let mut refused = None;
        gpu.submit_once(|rec| {
            rec.begin_region(&timer, "downsample")?;
            let placeholder = targets.normal_placeholder.as_ref();
            match self.record_downsample(rec, gbuffer, &targets.half, placeholder) {
                Err(AoError::Vk(e)) => return Err(e),
                Err(other) => refused = Some(other),
                Ok(()) => {}
            }
            rec.end_region(&timer, "downsample")
        })?;
        if let Some(e) = refused {
            return Err(e);
        }
        *ms += timer.read()?.first().map_or(0.0, |t| t.ms);
        Ok(LayeredGBuffer {
            coverage_px: gbuffer.coverage_px.clone(),
            ..targets.half
        })
    }

    /// One dispatch writes every layer of `half` (layers past the G-buffer's get EMPTY).
    fn record_downsample(
        &self,
        rec: &mut Recorder<'_>,
        gbuffer: &LayeredGBuffer,
        half: &LayeredGBuffer,
        normal_placeholder: Option<&Image>,
    ) -> Result<(), AoError> {
        let (Some(first), Some(half0)) = (gbuffer.layers.first(), half.layers.first()) else {
            return Err(AoError::MissingInput("downsample: no layer".into()));
        };
        if half.layers.len() < gbuffer.layers.len() || half.layers.len() > DOWNSAMPLE_DEPTH_SLOTS {
            return Err(AoError::InvalidSettings(format!(
                "downsample: {} half-resolution layers for {}",
                half.layers.len(),
                gbuffer.layers.len()
            )));
        }
        let has_normals = first.normal.is_some();
        let full_normal = first.normal.as_ref().unwrap_or(&first.depth);
        let half_normal = match (&half0.normal, normal_placeholder) {
            (Some(n), _) if has_normals => n,
            (_, Some(p)) if !has_normals => p,
            _ => {
                return Err(AoError::InvalidSettings(
                    "downsample: the half-resolution normals do not match the G-buffer's".into(),
                ))
            }
        };
        let full_depths = crate::ao::layer_depth_slots(gbuffer).unwrap_or_default();
        let mut bound = vec![
            Bound::SampledImages(&full_depths),
            Bound::SampledImage(full_normal),
        ];
        for k in 0..DOWNSAMPLE_DEPTH_SLOTS {
            bound.push(Bound::StorageImage(&half.layers.get(k).unwrap_or(half0).depth));
        }
        bound.push(Bound::StorageImage(half_normal));
        let set = self.downsample.descriptor_set(&bound)?;
        let mut push = Vec::with_capacity(DOWNSAMPLE_PUSH_BYTES as usize);
        for v in [
            gbuffer.width as i32,
            gbuffer.height as i32,
            half.width as i32,
            half.height as i32,
            has_normals as i32,
            gbuffer.layers.len() as i32,
            half.layers.len() as i32,
            0,
        ] {
            push.extend_from_slice(&v.to_le_bytes());
        }
        for layer in &gbuffer.layers {
            rec.declare(&[Use::Image(&layer.depth, Access::COMPUTE_SAMPLED_READ)]);
        }
        if let Some(n) = &first.normal {
            rec.declare(&[Use::Image(n, Access::COMPUTE_SAMPLED_READ)]);
        }
        for layer in &half.layers {
            rec.declare(&[Use::Image(&layer.depth, Access::COMPUTE_STORAGE_WRITE)]);
        }
        rec.declare(&[Use::Image(half_normal, Access::COMPUTE_STORAGE_WRITE)]);
        let (hw, hh) = (half.width, half.height);
        rec.dispatch(&self.downsample, &set, &push, [hw.div_ceil(8), hh.div_ceil(8), 1])?;
        Ok(())
    }
}
