//! Temporal filtering (DESIGN.md §5, the seed's Battlefield 3 approach); shader
//! `temporal.comp`. Last frame's filtered AO is reprojected with last frame's camera, rejected
//! where the surface changed (disocclusion: depth or normal mismatch), and blended
//! exponentially with this frame's AO, whose noise the kernels rotate every frame
//! (`AoSettings::frame_index`).
//!
//! The history is reset on the first frame, on a resize and on a camera cut.
//!
//! A frame pipeline keeps two history slots (AO, layer-0 depth and normal, frame count) and
//! alternates between them: a frame reads the slot the last frame wrote and writes the other,
//! so [`TemporalPass::record`] needs no copies and records into any command buffer.

use crate::ao::{AoError, AoMethod, AoParams, AoSettings};
use crate::camera::Camera;
use crate::peel::LayerRef;
use crate::vk::ash::vk;
use crate::vk::{Bound, ComputePipeline, Gpu, Image, Recorder};

/// Blend settings.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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

/// One history slot: what a frame writes for the next one to read. The frame's resources own
/// the two slots; the filter borrows them for one record.
#[derive(Clone, Copy)]
pub struct HistorySlot<'a> {
    /// The filtered AO (R32F), also what the frame hands out.
    pub ao: &'a Image,
    /// Layer 0's view depth (R32F).
    pub depth: &'a Image,
    /// Layer 0's normals (RG16F), or a 1x1 placeholder the shader never writes when the
    /// G-buffer has none.
    pub normal: &'a Image,
    /// Frames averaged into each pixel's history (R32F).
    pub count: &'a Image,
}

/// Usage of the history images: written by the filter, read by the next frame's; the AO slot
/// also has the usage of an AO output, since a frame hands it out.
pub const HISTORY_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::STORAGE.as_raw() | vk::ImageUsageFlags::SAMPLED.as_raw(),
);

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
        /// Bit 0: a history exists; bit 1: the G-buffer has normals.
        flags: i32,
        /// The image's place in the G-buffer (its guard band).
        gbuffer_origin_px: [i32; 2],
    }
}

/// The filter's pipeline.
pub struct TemporalPass {
    pipeline: ComputePipeline<TemporalPush>,
}

impl TemporalPass {
    pub fn new(gpu: &Gpu) -> Result<Self, AoError> {
        Ok(Self {
            pipeline: ComputePipeline::new(gpu, "temporal.comp")?,
        })
    }

    /// Records the filter of `current` (this frame's R32F AO of `layer0`, the visible
    /// surface, whose G-buffer extends `guard_px` beyond the image on each side) against the
    /// history in `read` (written by the last frame, seen through `history_camera`; `None`
    /// after a reset: no history) into `write`. With no layer (a sky frame) the output is
    /// this frame's AO. Submits nothing.
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        rec: &mut Recorder<'_>,
        current: &Image,
        layer0: Option<LayerRef<'_>>,
        guard_px: u32,
        read: &HistorySlot<'_>,
        write: &HistorySlot<'_>,
        camera: &Camera,
        history_camera: Option<&Camera>,
        settings: &TemporalSettings,
    ) -> Result<(), AoError> {
        settings.validate()?;
        let (w, h) = (current.width, current.height);
        if (write.ao.width, write.ao.height) != (w, h) || (read.ao.width, read.ao.height) != (w, h) {
            return Err(AoError::InvalidSettings("AO and history sizes differ".into()));
        }
        let Some(layer0) = layer0 else {
            return Ok(rec.copy_image(current, write.ao)?);
        };
        let has_normals = layer0.normal.is_some();
        // Without normals the normal input slot gets the depth image, which the shader then
        // never reads (has_normals = 0); any sampled image satisfies the layout.
        let normal_now = layer0.normal.unwrap_or(layer0.depth);
        let set = self.pipeline.descriptor_set(&[
            Bound::SampledImage(current),
            Bound::SampledImage(layer0.depth),
            Bound::SampledImage(normal_now),
            Bound::SampledImage(read.ao),
            Bound::SampledImage(read.depth),
            Bound::SampledImage(read.normal),
            Bound::SampledImage(read.count),
            Bound::StorageImage(write.ao),
            Bound::StorageImage(write.depth),
            Bound::StorageImage(write.normal),
            Bound::StorageImage(write.count),
        ])?;
        let mut push = push_constants(camera, history_camera, w, h, has_normals, settings);
        push.gbuffer_origin_px = [guard_px as i32; 2];
        rec.dispatch(&self.pipeline, &set, &push, [w, h])?;
        Ok(())
    }
}

fn push_constants(
    camera: &Camera,
    history_camera: Option<&Camera>,
    w: u32,
    h: u32,
    has_normals: bool,
    settings: &TemporalSettings,
) -> TemporalPush {
    let (cur_scale, cur_const) = AoParams::projection(camera, w, h);
    let prev_cam = history_camera.unwrap_or(camera);
    let (prev_scale, prev_const) = AoParams::projection(prev_cam, w, h);
    // Composed in f64: far from the origin the two view matrices hold large translations that
    // cancel, which f32 would not survive.
    let prev_from_cur = prev_cam.view_from_world.as_dmat4() * camera.view_from_world.as_dmat4().inverse();
    TemporalPush {
        previous_from_current: prev_from_cur.as_mat4().to_cols_array_2d(),
        current_projection: [cur_scale.x, cur_scale.y, cur_const.x, cur_const.y],
        previous_projection: [prev_scale.x, prev_scale.y, prev_const.x, prev_const.y],
        size_px: [w as i32, h as i32],
        history_weight: settings.history_weight,
        depth_tolerance: settings.depth_tolerance,
        normal_min_cos: settings.normal_min_cos,
        flags: history_camera.is_some() as i32 | (has_normals as i32) << 1,
        gbuffer_origin_px: [0, 0],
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
