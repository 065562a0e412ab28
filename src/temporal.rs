//! Temporal filtering (DESIGN.md §5, the seed's Battlefield 3 approach); shader
//! `temporal.comp`. Last frame's filtered AO is reprojected with last frame's camera, rejected
//! where the surface changed (disocclusion: depth or normal mismatch), and blended
//! exponentially with this frame's AO, whose noise the kernels rotate every frame
//! (`AoSettings::frame_index`).
//!
//! The history is reset on the first frame, on a resize and on a camera cut.
//!
//! The filter owns two history slots (AO, layer-0 depth and normal, frame count) and
//! alternates between them: a frame reads the slot the last frame wrote and writes the other,
//! so [`TemporalFilter::record`] needs no copies and records into any command buffer.

use crate::ao::{AoError, AoMethod, AoOutput, AoParams, AoSettings, OUTPUT_USAGE};
use crate::camera::Camera;
use crate::peel::{LayeredGBuffer, DEPTH_FORMAT, NORMAL_FORMAT};
use crate::vk::ash::vk;
use crate::vk::{Bound, ComputePipeline, Gpu, GpuTimer, Image, ImageDesc, Recorder};

/// Blend settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TemporalSettings {
    /// Steady-state weight of the history in `mix(current, history, w)`. 0.9 averages about
    /// ten frames: in steady state per-pixel noise falls to sqrt((1 - w) / (1 + w)) = 0.23 of
    /// one frame's, while a change in the scene fades in within ~10 frames. A history of n
    /// frames weighs min(w, n / (n + 1)) (a running mean until it is old enough, see
    /// temporal.comp); 1 freezes the history.
    pub history_weight: f32,
    /// Distance of last frame's surface point from this pixel's tangent plane (along the
    /// normal; without normals, the depth difference), relative to the depth, that marks a
    /// different surface: 2% is above the reconstruction error of a slow camera move and below
    /// every real gap between surfaces of the scenes. Measured along the plane rather than
    /// the depth, it keeps the history of grazing surfaces (see temporal.comp).
    pub depth_tolerance: f32,
    /// Minimum cosine between the normals then and now (about 25 degrees).
    pub normal_min_cos: f32,
}

impl Default for TemporalSettings {
    fn default() -> Self {
        Self {
            history_weight: 0.9,
            depth_tolerance: 0.02,
            normal_min_cos: 0.9,
        }
    }
}

impl TemporalSettings {
    pub fn validate(&self) -> Result<(), AoError> {
        let ok = (0.0..=1.0).contains(&self.history_weight)
            && self.depth_tolerance > 0.0
            && self.depth_tolerance.is_finite()
            && (-1.0..=1.0).contains(&self.normal_min_cos);
        if ok {
            Ok(())
        } else {
            Err(AoError::InvalidSettings(format!(
                "temporal settings out of range: {self:?}"
            )))
        }
    }
}

/// The first frame that [`accumulating_settings`] rebalances. In the filter's running mean
/// frames 0, 1 and 2 weigh 1, 1/2 and 1/3 of the output, so their noise shows; from frame 3
/// on a fresh frame weighs at most 1/4. Measured (cornell, 16-frame orbit, see the README):
/// starting at frame 1 gave the same RMSE on frames 12-15 but a higher mean over the 16 frames
/// for gtao (0.058 against 0.055) and hbao (0.060 against 0.057); starting at 6 or 9 gave
/// up part of the gain on frames 12-15.
pub const FIRST_REBALANCED_FRAME: u32 = 3;

/// The AO settings for a frame that the filter blends into an older history: from
/// [`FIRST_REBALANCED_FRAME`] on, the marching kernels (gtao, hbao, ssao-normal) take half the
/// directions and twice the steps, the same samples per pixel (fewer for an odd direction
/// count); earlier frames, ssao and a single-direction setting are returned unchanged, so
/// frame 0, which the single-frame benchmarks measure, keeps its preset exactly.
///
/// Why: a kernel's error splits into noise over its directions, which the rotated noise turns
/// into variance the filter averages away, and a bias from its steps, which averaging keeps.
/// The march is a union of the occluders its samples hit (a horizon, a bitmask, a ray blocked
/// by any step), so sparse steps miss occluders between them on every frame and the mean of
/// many frames is too bright. Measured on `cornell` (K = 4, 160x120, static camera, host mean
/// of 32 unfiltered frames against 256 rays): gtao converges to RMSE 0.045 (bias +0.024) with
/// 2 or 4 directions x 4 steps alike and to 0.029 (+0.012) with 2 or 4 x 8; ssao-normal 8 x 4
/// converges to 0.039 (+0.020), 4 x 8 to 0.025 (+0.009).
pub fn accumulating_settings(ao: &AoSettings) -> AoSettings {
    let marches = matches!(ao.method, AoMethod::Gtao | AoMethod::Hbao | AoMethod::SsaoNormal);
    if ao.frame_index < FIRST_REBALANCED_FRAME || !marches || ao.directions < 2 {
        return *ao;
    }
    AoSettings {
        directions: ao.directions / 2,
        steps: ao.steps.saturating_mul(2),
        ..*ao
    }
}

/// One history slot: what a frame writes for the next one to read.
struct Slot {
    ao: Image,
    depth: Image,
    /// Layer-0 normals, or a 1x1 placeholder the shader never writes when there are none.
    normal: Image,
    /// Frames averaged into each pixel's history (R32F).
    count: Image,
}

struct Slots {
    width: u32,
    height: u32,
    has_normals: bool,
    slot: [Slot; 2],
}

impl Slots {
    fn new(gpu: &Gpu, width: u32, height: u32, has_normals: bool) -> Result<Self, AoError> {
        let usage = vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::SAMPLED;
        let image = |format, w, h, usage, name: &str| {
            Image::new(gpu, &ImageDesc::single_layer(format, w, h, usage), name)
        };
        let (nw, nh) = if has_normals { (width, height) } else { (1, 1) };
        let make = || -> Result<Slot, AoError> {
            Ok(Slot {
                // The AO slot is also what `record` hands out: the usual AO output usage.
                ao: image(vk::Format::R32_SFLOAT, width, height, OUTPUT_USAGE, "temporal ao")?,
                depth: image(DEPTH_FORMAT, width, height, usage, "temporal history depth")?,
                normal: image(NORMAL_FORMAT, nw, nh, usage, "temporal history normal")?,
                count: image(
                    vk::Format::R32_SFLOAT,
                    width,
                    height,
                    usage,
                    "temporal history count",
                )?,
            })
        };
        Ok(Self {
            width,
            height,
            has_normals,
            slot: [make()?, make()?],
        })
    }
}

crate::vk::gpu_block! {
    /// Host mirror of temporal.comp's push constants.
    struct TemporalPush {
        previous_from_current: [[f32; 4]; 4],
        current_projection: [f32; 4],
        previous_projection: [f32; 4],
        size_px: [i32; 2],
        history_weight: f32,
        depth_tolerance: f32,
        normal_min_cos: f32,
        history_valid: i32,
        has_normals: i32,
        max_count: f32,
    }
}

pub struct TemporalFilter {
    pipeline: ComputePipeline<TemporalPush>,
    slots: Option<Slots>,
    /// The slot the last frame wrote.
    latest: usize,
    /// The camera of the last frame; `None` when there is no valid history.
    history_camera: Option<Camera>,
    pub settings: TemporalSettings,
}

/// Largest frame count a history records: far past the ramp's end (9 frames at weight 0.9,
/// 99 at 0.99), and exact in R32F.
const MAX_COUNT: f32 = 1024.0;

impl TemporalFilter {
    pub fn new(gpu: &Gpu, settings: TemporalSettings) -> Result<Self, AoError> {
        settings.validate()?;
        let pipeline = ComputePipeline::new(gpu, "temporal.comp")?;
        Ok(Self {
            pipeline,
            slots: None,
            latest: 0,
            history_camera: None,
            settings,
        })
    }

    /// Forgets the history (a camera cut); the next frame is this frame's AO alone.
    pub fn reset(&mut self) {
        self.history_camera = None;
    }

    /// Whether a history exists (false after `new`, `reset` or a resize).
    pub fn has_history(&self) -> bool {
        self.history_camera.is_some()
    }

    /// Filters this frame's AO: records the pass, submits and waits, and returns a copy of the
    /// result that the caller owns. `gbuffer` is this frame's (its layer 0 is the surface the
    /// AO belongs to). `ao_ms` is the AO's time plus the filter's.
    pub fn apply(
        &mut self,
        gpu: &Gpu,
        current: &AoOutput,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
    ) -> Result<AoOutput, AoError> {
        let image = &current.image;
        let out = Image::new(
            gpu,
            &ImageDesc::single_layer(vk::Format::R32_SFLOAT, image.width, image.height, OUTPUT_USAGE),
            "temporal ao",
        )?;
        let timer = GpuTimer::new(gpu, 1)?;
        let mut refused = None;
        gpu.submit_once(|rec| {
            rec.begin_region(&timer, "temporal")?;
            match self.record(gpu, rec, image, gbuffer, camera) {
                Err(AoError::Vk(e)) => return Err(e),
                Err(other) => refused = Some(other),
                Ok(filtered) => rec.copy_image(filtered, &out)?,
            }
            rec.end_region(&timer, "temporal")
        })?;
        if let Some(e) = refused {
            return Err(e);
        }
        let ms = timer.read()?.first().map_or(0.0, |t| t.ms);
        Ok(AoOutput {
            image: out,
            ao_ms: current.ao_ms + ms,
        })
    }

    /// Records the filter of `current` (this frame's R32F AO of `gbuffer`'s layer 0) into a
    /// command buffer being recorded, and returns the image that will hold the filtered AO: one
    /// of the filter's history slots, valid until the frame after next is recorded. Declares
    /// every use, so the recorder places the barriers; submits nothing. `gpu` is needed only
    /// to make the history slots on the first frame and after a resize.
    pub fn record(
        &mut self,
        gpu: &Gpu,
        rec: &mut Recorder<'_>,
        current: &Image,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
    ) -> Result<&Image, AoError> {
        self.settings.validate()?;
        let (w, h) = (gbuffer.width, gbuffer.height);
        if (current.width, current.height) != (w, h) {
            return Err(AoError::InvalidSettings("AO and G-buffer sizes differ".into()));
        }
        let has_normals = gbuffer.layers.first().is_some_and(|l| l.normal.is_some());
        let fits = self
            .slots
            .as_ref()
            .is_some_and(|s| (s.width, s.height, s.has_normals) == (w, h, has_normals));
        if !fits {
            // A resize (or the first frame): nothing of the old history can be reprojected.
            self.slots = Some(Slots::new(gpu, w, h, has_normals)?);
            self.history_camera = None;
        }
        let push = self.push_constants(camera, w, h, has_normals);
        let Some(slots) = self.slots.as_ref() else {
            return Err(AoError::InvalidSettings("temporal history slots missing".into()));
        };
        let (read, write) = (&slots.slot[self.latest], &slots.slot[1 - self.latest]);
        let Some(layer0) = gbuffer.layers.first() else {
            // Nothing on screen: the output is this frame's AO, and nothing is remembered.
            rec.copy_image(current, &write.ao)?;
            self.history_camera = None;
            self.latest = 1 - self.latest;
            return Ok(&slots.slot[self.latest].ao);
        };
        // Without normals the normal input slot gets the depth image, which the shader then
        // never reads (has_normals = 0); any sampled image satisfies the layout.
        let normal_now = layer0.normal.as_ref().unwrap_or(&layer0.depth);
        let set = self.pipeline.descriptor_set(&[
            Bound::SampledImage(current),
            Bound::SampledImage(&layer0.depth),
            Bound::SampledImage(normal_now),
            Bound::SampledImage(&read.ao),
            Bound::SampledImage(&read.depth),
            Bound::SampledImage(&read.normal),
            Bound::SampledImage(&read.count),
            Bound::StorageImage(&write.ao),
            Bound::StorageImage(&write.depth),
            Bound::StorageImage(&write.normal),
            Bound::StorageImage(&write.count),
        ])?;
        rec.dispatch(&self.pipeline, &set, &push, [w, h])?;
        self.history_camera = Some(*camera);
        self.latest = 1 - self.latest;
        Ok(&slots.slot[self.latest].ao)
    }

    fn push_constants(&self, camera: &Camera, w: u32, h: u32, has_normals: bool) -> TemporalPush {
        let (cur_scale, cur_const) = AoParams::projection(camera, w, h);
        let (prev_cam, valid) = match &self.history_camera {
            Some(cam) => (*cam, true),
            None => (*camera, false),
        };
        let (prev_scale, prev_const) = AoParams::projection(&prev_cam, w, h);
        // Composed in f64: far from the origin the two view matrices hold large translations
        // that cancel, which f32 would not survive.
        let prev_from_cur = prev_cam.view_from_world.as_dmat4() * camera.view_from_world.as_dmat4().inverse();
        TemporalPush {
            previous_from_current: prev_from_cur.as_mat4().to_cols_array_2d(),
            current_projection: [cur_scale.x, cur_scale.y, cur_const.x, cur_const.y],
            previous_projection: [prev_scale.x, prev_scale.y, prev_const.x, prev_const.y],
            size_px: [w as i32, h as i32],
            history_weight: self.settings.history_weight,
            depth_tolerance: self.settings.depth_tolerance,
            normal_min_cos: self.settings.normal_min_cos,
            history_valid: valid as i32,
            has_normals: has_normals as i32,
            max_count: MAX_COUNT,
        }
    }
}

/// The block's place in its shader, for the crate's block test.
#[cfg(test)]
pub(crate) const BLOCKS: &[crate::vk::BlockEntry] = &[crate::vk::BlockEntry::push::<TemporalPush>(
    "TemporalPush",
    &["temporal.comp"],
)];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ao::Preset;

    #[test]
    fn accumulating_frames_trade_directions_for_steps() {
        for method in AoMethod::ALL {
            let first = AoSettings::new(method, Preset::Low, 1.0);
            // The young history's frames, frame 0 (what single-frame runs measure) included,
            // keep the preset.
            for frame_index in 0..FIRST_REBALANCED_FRAME {
                let young = AoSettings { frame_index, ..first };
                assert_eq!(accumulating_settings(&young), young);
            }
            let later = AoSettings {
                frame_index: FIRST_REBALANCED_FRAME,
                ..first
            };
            let got = accumulating_settings(&later);
            if method == AoMethod::Ssao {
                // One point per sample, no march: nothing to trade.
                assert_eq!(got, later);
            } else {
                assert_eq!(got.directions, later.directions / 2, "{method:?}");
                assert_eq!(got.steps, later.steps * 2, "{method:?}");
                assert_eq!(got.directions * got.steps, later.directions * later.steps);
                assert_eq!(
                    AoSettings {
                        directions: later.directions,
                        steps: later.steps,
                        ..got
                    },
                    later
                );
            }
        }
        // A single direction has nothing to give.
        let one = AoSettings {
            directions: 1,
            frame_index: FIRST_REBALANCED_FRAME,
            ..AoSettings::new(AoMethod::Gtao, Preset::Low, 1.0)
        };
        assert_eq!(accumulating_settings(&one), one);
    }
}
