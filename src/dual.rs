//! Dual resolution: the expensive part of AO (large radius, every layer) at half
//! resolution, the near-field detail (small radius, layer 0) at full resolution, joined by a
//! joint bilateral upsample. Shaders `downsample.comp` and `upsample.comp`.
//!
//! AO is low-frequency at the large radius, so a quarter of the pixels resolve it; what half
//! resolution loses is contact detail in creases, which the small-radius full-resolution term
//! restores. The two terms are combined by their minimum (see [`Combine`]). Where the full
//! radius spans only a few pixels, half resolution resolves nothing of it, and the small term
//! takes the whole radius there ([`SMALL_FULL_RADIUS_BELOW_PX`]).

use crate::ao::{AoError, AoMethod, AoSettings, Preset};
use crate::peel::{GBufferView, LayerRef, MAX_LAYERS};
use crate::vk::ash::vk;
use crate::vk::{Bound, ComputePipeline, Gpu, Image, Recorder};

/// How the half-resolution (large radius) and full-resolution (small radius) terms combine.
///
/// Measured with ssao-normal high, K = 4, 161x121, reference 256 rays (RMSE, full resolution /
/// min / product): cornell 0.038 / 0.042 / 0.063, halo 0.011 / 0.008 / 0.008, thin 0.039 /
/// 0.034 / 0.039. hbao high (an earlier form that estimated k_U), K = 4, 640x480, 256 rays (dual/full RMSE, min / product): cornell
/// 0.995 / 1.084, halo 0.997 / 0.997, spheres 0.971 / 0.955, thin 0.947 / 0.956. Both terms
/// already count the near field (the large radius contains the small one), so the product
/// counts contact occlusion twice; the minimum does not.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Combine {
    /// k = k_large * k_small: independent visibility factors.
    Product,
    /// k = min(k_large, k_small): the darker term wins.
    Min,
}

/// How the two terms' bent normals and SSDO join into one (dual resolution with
/// [`crate::pipeline::Outputs`]). Both terms estimate the same integrals, the large one over
/// R at half resolution, the small one over R/4 at full resolution, and the AO takes their
/// minimum ([`Combine`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum DirectionalCombine {
    /// The large-radius term alone (upsampled).
    Large,
    /// The term with the smaller k_A gives everything (the minimum's choice).
    Darker,
    /// The large term, with the directions the AO combination takes away from its visible
    /// ones (`k_large - k`) moved from the sky to what the small term finds blocking them: the
    /// sky is scaled by `k / k_large`, the small term's mean blocked light and direction come
    /// in for that share.
    Blend,
}

impl DirectionalCombine {
    pub const ALL: [DirectionalCombine; 3] = [
        DirectionalCombine::Large,
        DirectionalCombine::Darker,
        DirectionalCombine::Blend,
    ];

    pub fn name(self) -> &'static str {
        match self {
            DirectionalCombine::Large => "large",
            DirectionalCombine::Darker => "darker",
            DirectionalCombine::Blend => "blend",
        }
    }

    /// The shader's rule number (upsample.glsl).
    fn rule(self) -> i32 {
        match self {
            DirectionalCombine::Large => 0,
            DirectionalCombine::Darker => 1,
            DirectionalCombine::Blend => 2,
        }
    }
}

/// Settings of the dual-resolution mode, on top of the method's [`AoSettings`] (whose radius
/// is the large radius).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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
    /// How bent normals and SSDO join (see [`DirectionalCombine`] for the measurement).
    pub directional_combine: DirectionalCombine,
    /// Receivers where the full radius spans fewer than this many full-resolution pixels get
    /// the full radius, and the method's own directions and steps, in the small term (0:
    /// never); default [`SMALL_FULL_RADIUS_BELOW_PX`].
    pub small_full_radius_below_px: f32,
}

/// Where the full radius spans fewer than this many pixels, the small term takes it whole.
///
/// There the half-resolution term sees the radius across a handful of texels (fewer than 1 is
/// read as open), so it misses the small occluders a full-resolution kernel still finds: in
/// wide views of large scenes (the corpus's city blocks, a radius of 3 px at 640x480 in the
/// aerial view) dual resolution came out brighter than full and 1.29x its RMSE. A
/// full-resolution kernel costs per sample, not per pixel of radius, so those receivers cost
/// what full resolution does and the rest keep dual resolution's saving. Chosen on the tuning
/// scenes (hbao and gtao high, K = 4, 640x480, 256 rays, guard band off; dual/full RMSE,
/// geometric mean over the 36 tuning views, worst family in brackets): 0 px hbao 1.062 (city
/// 1.286), gtao 1.019 (city 1.247); 4 px 1.044 (city 1.163), 1.002 (city 1.122); 8 px 1.021
/// (terrain 1.064), 0.979 (terrain 1.024); 16 px 1.006 (clutter 1.034), 0.966. 8 px is the
/// smallest that keeps every family within 10%. Its cost, on city-s2, terrain-s2 and
/// clutter-sparse-s2 (10 views, one run each on an idle machine): dual/full AO time hbao
/// 0.364x -> 0.448x (city 0.351x -> 0.589x), gtao 0.575x -> 0.657x; 16 px 0.533x and 0.735x.
pub const SMALL_FULL_RADIUS_BELOW_PX: f32 = 8.0;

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
            directional_combine: DirectionalCombine::Blend,
            small_full_radius_below_px: SMALL_FULL_RADIUS_BELOW_PX,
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
        if !(self.small_full_radius_below_px >= 0.0 && self.small_full_radius_below_px.is_finite()) {
            return Err(AoError::InvalidSettings(format!(
                "small_full_radius_below_px {} must be finite and >= 0",
                self.small_full_radius_below_px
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
        small.full_radius_below =
            (self.small_full_radius_below_px > 0.0).then_some(crate::ao::FullRadiusBelow {
                radius_world: settings.radius,
                below_px: self.small_full_radius_below_px,
                directions: settings.directions,
                steps: settings.steps,
            });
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
/// itself). That was the k_U form of hbao; with the k_A form 8 directions did not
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

crate::vk::gpu_block! {
    /// Host mirror of upsample.comp's push constants.
    struct UpsamplePush {
        full_size_px: [i32; 2],
        half_size_px: [i32; 2],
        depth_tolerance: f32,
        normal_power: f32,
        combine_min: i32,
        has_normals: i32,
        /// The image's place in the full- and half-resolution G-buffers (their guard band).
        full_origin_px: [i32; 2],
        half_origin_px: [i32; 2],
    }
}

crate::vk::gpu_block! {
    /// Host mirror of downsample.comp's push constants.
    struct DownsamplePush {
        full_size_px: [i32; 2],
        half_size_px: [i32; 2],
        has_normals: i32,
        layer_count: i32,
        out_layer_count: i32,
        reserved: i32,
    }
}

crate::vk::gpu_block! {
    /// Host mirror of upsample_directional.comp's push constants: upsample.comp's, then the
    /// directional outputs' flags, the projection and the sun.
    struct UpsampleDirectionalPush {
        full_size_px: [i32; 2],
        half_size_px: [i32; 2],
        depth_tolerance: f32,
        normal_power: f32,
        combine_min: i32,
        has_normals: i32,
        full_origin_px: [i32; 2],
        half_origin_px: [i32; 2],
        directional_flags: [i32; 4],
        half_extent: [f32; 4],
        sun_view: [f32; 4],
        sun_irradiance: [f32; 4],
    }
}

/// What the directional upsample reads and writes besides the AO's images: the two terms'
/// bent normals and irradiances (placeholders where not asked for, never read), layer 0's
/// albedo and an engine's direct light, and the full-resolution outputs.
pub struct DirectionalUpsample<'a> {
    pub half_bent: &'a Image,
    pub small_bent: &'a Image,
    pub half_sky: &'a Image,
    pub half_bounce: &'a Image,
    pub small_sky: &'a Image,
    pub small_bounce: &'a Image,
    pub albedo: &'a Image,
    pub direct0: &'a Image,
    pub out_bent: &'a Image,
    pub out_ssdo: &'a Image,
    pub out_direct: &'a Image,
    /// Write bent normals, write SSDO and direct light, layer 0's direct light from `direct0`.
    pub write_bent: bool,
    pub write_ssdo: bool,
    pub direct_from_image: bool,
    /// The camera and its lighting in view space (src/ao/directional.rs).
    pub projection: [f32; 4],
    pub sun_view: [f32; 4],
    pub sun_irradiance: [f32; 4],
}

/// The downsample and upsample pipelines.
pub struct DualPass {
    downsample: ComputePipeline<DownsamplePush>,
    upsample: ComputePipeline<UpsamplePush>,
    /// The upsample of bent normals and SSDO too, made by [`DualPass::prepare_directional`].
    upsample_directional: Option<ComputePipeline<UpsampleDirectionalPush>>,
}

/// Storage bindings of downsample.comp for the half-resolution depth layers.
const DOWNSAMPLE_DEPTH_SLOTS: usize = MAX_LAYERS as usize;

/// Half of a size, rounded up, so an odd last row or column keeps a texel.
pub fn half_size(full: u32) -> u32 {
    full.div_ceil(2)
}

/// Usage of the half-resolution layers: written by the downsample, read by the kernels and the
/// upsample, read back by tests.
pub const HALF_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::STORAGE.as_raw()
        | vk::ImageUsageFlags::SAMPLED.as_raw()
        | vk::ImageUsageFlags::TRANSFER_SRC.as_raw(),
);

impl DualPass {
    pub fn new(gpu: &Gpu) -> Result<Self, AoError> {
        Ok(Self {
            downsample: ComputePipeline::new(gpu, "downsample.comp")?,
            upsample: ComputePipeline::new(gpu, "upsample.comp")?,
            upsample_directional: None,
        })
    }

    /// Makes the directional upsample unless it exists.
    pub fn prepare_directional(&mut self, gpu: &Gpu) -> Result<(), AoError> {
        if self.upsample_directional.is_none() {
            self.upsample_directional = Some(ComputePipeline::new(gpu, "upsample_directional.comp")?);
        }
        Ok(())
    }

    /// Records the downsample of every layer of `gbuffer` into `half` (one dispatch; layers
    /// of `half` past the G-buffer's get EMPTY). `half_normal` receives layer 0's normal at
    /// half resolution; without normals it is a placeholder the shader never writes.
    pub fn record_downsample(
        &self,
        rec: &mut Recorder<'_>,
        gbuffer: &GBufferView<'_>,
        half: &GBufferView<'_>,
        half_normal: &Image,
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
        if (half.width, half.height) != (half_size(gbuffer.width), half_size(gbuffer.height)) {
            return Err(AoError::InvalidSettings(format!(
                "downsample of {}x{} to {}x{}: expected half the size, rounded up",
                gbuffer.width, gbuffer.height, half.width, half.height
            )));
        }
        let has_normals = first.normal.is_some();
        let full_normal = first.normal.unwrap_or(first.depth);
        let full_depths = crate::ao::layer_depth_slots(gbuffer).unwrap_or_default();
        let mut bound = vec![
            Bound::SampledImages(&full_depths),
            Bound::SampledImage(full_normal),
        ];
        for k in 0..DOWNSAMPLE_DEPTH_SLOTS {
            bound.push(Bound::StorageImage(half.layers.get(k).unwrap_or(half0).depth));
        }
        bound.push(Bound::StorageImage(half_normal));
        let set = self.downsample.descriptor_set(&bound)?;
        let push = DownsamplePush {
            full_size_px: [gbuffer.width as i32, gbuffer.height as i32],
            half_size_px: [half.width as i32, half.height as i32],
            has_normals: has_normals as i32,
            layer_count: gbuffer.layers.len() as i32,
            out_layer_count: half.layers.len() as i32,
            reserved: 0,
        };
        rec.dispatch(&self.downsample, &set, &push, [half.width, half.height])?;
        Ok(())
    }

    /// Records the joint bilateral upsample of `half_ao` (guided by layer 0 at both
    /// resolutions) combined with `small_ao` into `out`, and with `directional` the same for
    /// the terms' bent normals and SSDO. The G-buffers extend `guard_px` (an
    /// even count) beyond the image at full resolution, half of it at half resolution.
    #[allow(clippy::too_many_arguments)]
    pub fn record_upsample(
        &self,
        rec: &mut Recorder<'_>,
        first: LayerRef<'_>,
        half: LayerRef<'_>,
        guard_px: u32,
        half_ao: &Image,
        small_ao: &Image,
        out: &Image,
        dual: &DualSettings,
        directional: Option<&DirectionalUpsample<'_>>,
    ) -> Result<(), AoError> {
        let (fw, fh) = (out.width, out.height);
        let (hw, hh) = (half_size(fw), half_size(fh));
        let g = guard_px;
        if !g.is_multiple_of(2)
            || (first.depth.width, first.depth.height) != (fw + 2 * g, fh + 2 * g)
            || (half.depth.width, half.depth.height) != (half_size(fw + 2 * g), half_size(fh + 2 * g))
            || (half_ao.width, half_ao.height) != (hw, hh)
            || (small_ao.width, small_ao.height) != (fw, fh)
        {
            return Err(AoError::InvalidSettings(
                "upsample: inconsistent image sizes".into(),
            ));
        }
        let has_normals = first.normal.is_some() && half.normal.is_some();
        let full_normal = first.normal.unwrap_or(first.depth);
        let half_normal = half.normal.unwrap_or(half.depth);
        let mut bound = vec![
            Bound::SampledImage(first.depth),
            Bound::SampledImage(full_normal),
            Bound::SampledImage(half.depth),
            Bound::SampledImage(half_normal),
            Bound::SampledImage(half_ao),
            Bound::SampledImage(small_ao),
            Bound::StorageImage(out),
        ];
        if let Some(d) = directional {
            let pipeline = self.upsample_directional.as_ref().ok_or_else(|| {
                AoError::InvalidSettings("the directional upsample was not prepared".into())
            })?;
            bound.extend([
                Bound::SampledImage(d.half_bent),
                Bound::SampledImage(d.small_bent),
                Bound::SampledImage(d.half_sky),
                Bound::SampledImage(d.half_bounce),
                Bound::SampledImage(d.small_sky),
                Bound::SampledImage(d.small_bounce),
                Bound::SampledImage(d.albedo),
                Bound::SampledImage(d.direct0),
                Bound::StorageImage(d.out_bent),
                Bound::StorageImage(d.out_ssdo),
                Bound::StorageImage(d.out_direct),
            ]);
            let set = pipeline.descriptor_set(&bound)?;
            let push = UpsampleDirectionalPush {
                full_size_px: [fw as i32, fh as i32],
                half_size_px: [hw as i32, hh as i32],
                depth_tolerance: dual.depth_tolerance,
                normal_power: dual.normal_power,
                combine_min: (dual.combine == Combine::Min) as i32,
                has_normals: has_normals as i32,
                full_origin_px: [g as i32; 2],
                half_origin_px: [(g / 2) as i32; 2],
                directional_flags: [
                    d.write_bent as i32,
                    d.write_ssdo as i32,
                    d.direct_from_image as i32,
                    dual.directional_combine.rule(),
                ],
                half_extent: d.projection,
                sun_view: d.sun_view,
                sun_irradiance: d.sun_irradiance,
            };
            rec.dispatch(pipeline, &set, &push, [fw, fh])?;
            return Ok(());
        }
        let set = self.upsample.descriptor_set(&bound)?;
        let push = UpsamplePush {
            full_size_px: [fw as i32, fh as i32],
            half_size_px: [hw as i32, hh as i32],
            depth_tolerance: dual.depth_tolerance,
            normal_power: dual.normal_power,
            combine_min: (dual.combine == Combine::Min) as i32,
            has_normals: has_normals as i32,
            full_origin_px: [g as i32; 2],
            half_origin_px: [(g / 2) as i32; 2],
        };
        rec.dispatch(&self.upsample, &set, &push, [fw, fh])?;
        Ok(())
    }
}

/// The blocks' places in their shaders, for the crate's block test.
#[cfg(test)]
pub(crate) const BLOCKS: &[crate::vk::BlockEntry] = &[
    crate::vk::BlockEntry::push::<UpsamplePush>("UpsamplePush", &["upsample.comp"]),
    crate::vk::BlockEntry::push::<UpsampleDirectionalPush>(
        "UpsampleDirectionalPush",
        &["upsample_directional.comp"],
    ),
    crate::vk::BlockEntry::push::<DownsamplePush>("DownsamplePush", &["downsample.comp"]),
];
