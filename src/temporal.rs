//! Temporal filtering (DESIGN.md §5, the seed's Battlefield 3 approach); shader
//! `temporal.comp`. Last frame's filtered AO is reprojected with last frame's camera, rejected
//! where the surface changed (disocclusion: depth or normal mismatch), and blended
//! exponentially with this frame's AO, whose noise the kernels rotate every frame
//! (`AoSettings::frame_index`).
//!
//! The history is reset on the first frame, on a resize and on a camera cut.

use crate::ao::{AoError, AoOutput, AoParams};
use crate::camera::Camera;
use crate::peel::{LayeredGBuffer, DEPTH_FORMAT, NORMAL_FORMAT};
use crate::vk::ash::vk;
use crate::vk::{Access, BindingKind, Bound, ComputePipeline, Gpu, GpuTimer, Image, ImageDesc, Use};
use glam::DMat4;

/// Blend settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TemporalSettings {
    /// Weight of the history in `mix(current, history, w)`. 0.9 averages about ten frames: in
    /// steady state per-pixel noise falls to sqrt((1 - w) / (1 + w)) = 0.23 of one frame's,
    /// while a change in the scene fades in within ~10 frames.
    pub history_weight: f32,
    /// Relative depth difference that marks a different surface: 2% is above the depth
    /// interpolation error of a slow camera move and below every real depth gap of the scenes.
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

/// What the filter keeps between frames.
struct History {
    ao: Image,
    depth: Image,
    normal: Option<Image>,
    camera: Camera,
}

pub struct TemporalFilter {
    pipeline: ComputePipeline,
    history: Option<History>,
    pub settings: TemporalSettings,
}

const PUSH_BYTES: u32 = 128;

impl TemporalFilter {
    pub fn new(gpu: &Gpu, settings: TemporalSettings) -> Result<Self, AoError> {
        settings.validate()?;
        use BindingKind::{SampledImage as S, StorageImage as St};
        let pipeline = ComputePipeline::new(gpu, "temporal.comp", &[S, S, S, S, S, S, St], PUSH_BYTES)?;
        Ok(Self {
            pipeline,
            history: None,
            settings,
        })
    }

    /// Forgets the history (a camera cut); the next frame is this frame's AO alone.
    pub fn reset(&mut self) {
        self.history = None;
    }

    /// Whether a history exists (false after `new`, `reset` or a resize).
    pub fn has_history(&self) -> bool {
        self.history.is_some()
    }

    /// Filters this frame's AO. `gbuffer` is this frame's (its layer 0 is the surface the AO
    /// belongs to). Returns the filtered AO; the filter keeps a copy as next frame's history.
    pub fn apply(
        &mut self,
        gpu: &Gpu,
        current: &AoOutput,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
    ) -> Result<AoOutput, AoError> {
        self.settings.validate()?;
        let (w, h) = (gbuffer.width, gbuffer.height);
        if (current.image.width, current.image.height) != (w, h) {
            return Err(AoError::InvalidSettings("AO and G-buffer sizes differ".into()));
        }
        let Some(layer0) = gbuffer.layers.first() else {
            // Nothing on screen: nothing to remember either.
            self.history = None;
            return Ok(AoOutput {
                image: copy_of(gpu, &current.image)?,
                ao_ms: 0.0,
            });
        };
        let has_normals = layer0.normal.is_some();
        let resized = self.history.as_ref().is_some_and(|hist| {
            (hist.ao.width, hist.ao.height) != (w, h) || hist.normal.is_some() != has_normals
        });
        if resized {
            self.history = None;
        }
        let usage = vk::ImageUsageFlags::STORAGE
            | vk::ImageUsageFlags::SAMPLED
            | vk::ImageUsageFlags::TRANSFER_SRC
            | vk::ImageUsageFlags::TRANSFER_DST;
        let image = |format, name: &str| {
            Image::new(
                gpu,
                &ImageDesc {
                    format,
                    width: w,
                    height: h,
                    layers: 1,
                    usage,
                },
                name,
            )
        };
        let out = image(vk::Format::R32_SFLOAT, "temporal ao")?;
        // Without history the previous-frame bindings point at this frame's images: valid
        // descriptors that the shader does not read (history_valid = 0).
        let normal_now = layer0.normal.as_ref().unwrap_or(&layer0.depth);
        let (hist_ao, hist_depth, hist_normal) = match &self.history {
            Some(hist) => (&hist.ao, &hist.depth, hist.normal.as_ref().unwrap_or(&hist.depth)),
            None => (&current.image, &layer0.depth, normal_now),
        };
        let push = self.push_constants(camera, w, h, has_normals);
        let set = self.pipeline.descriptor_set(&[
            Bound::SampledImage(&current.image),
            Bound::SampledImage(&layer0.depth),
            Bound::SampledImage(normal_now),
            Bound::SampledImage(hist_ao),
            Bound::SampledImage(hist_depth),
            Bound::SampledImage(hist_normal),
            Bound::StorageImage(&out),
        ])?;
        // The next history: copies of this frame's result and surface.
        let next = History {
            ao: image(vk::Format::R32_SFLOAT, "temporal history ao")?,
            depth: image(DEPTH_FORMAT, "temporal history depth")?,
            normal: if has_normals {
                Some(image(NORMAL_FORMAT, "temporal history normal")?)
            } else {
                None
            },
            camera: *camera,
        };
        let timer = GpuTimer::new(gpu, 1)?;
        gpu.submit_once(|rec| {
            rec.begin_region(&timer, "temporal")?;
            let mut inputs = vec![
                &current.image,
                &layer0.depth,
                normal_now,
                hist_ao,
                hist_depth,
                hist_normal,
            ];
            inputs.sort_by_key(|i| i.handle());
            inputs.dedup_by_key(|i| i.handle());
            for img in inputs {
                rec.declare(&[Use::Image(img, Access::COMPUTE_SAMPLED_READ)]);
            }
            rec.declare(&[Use::Image(&out, Access::COMPUTE_STORAGE_WRITE)]);
            rec.dispatch(&self.pipeline, &set, &push, [w.div_ceil(8), h.div_ceil(8), 1])?;
            rec.copy_image(&out, &next.ao)?;
            rec.copy_image(&layer0.depth, &next.depth)?;
            if let (Some(src), Some(dst)) = (&layer0.normal, &next.normal) {
                rec.copy_image(src, dst)?;
            }
            rec.end_region(&timer, "temporal")
        })?;
        let ms = timer.read()?.first().map_or(0.0, |t| t.ms);
        self.history = Some(next);
        Ok(AoOutput {
            image: out,
            ao_ms: current.ao_ms + ms,
        })
    }

    fn push_constants(&self, camera: &Camera, w: u32, h: u32, has_normals: bool) -> Vec<u8> {
        let (cur_scale, cur_const) = AoParams::projection(camera, w, h);
        let (prev_cam, valid) = match &self.history {
            Some(hist) => (hist.camera, true),
            None => (*camera, false),
        };
        let (prev_scale, prev_const) = AoParams::projection(&prev_cam, w, h);
        // Composed in f64: far from the origin the two view matrices hold large translations
        // that cancel, which f32 would not survive.
        let prev_from_cur = prev_cam.view_from_world.as_dmat4() * camera.view_from_world.as_dmat4().inverse();
        let m: [f32; 16] = DMat4::to_cols_array(&prev_from_cur).map(|v| v as f32);
        let mut b = Vec::with_capacity(PUSH_BYTES as usize);
        for v in m {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [
            cur_scale.x,
            cur_scale.y,
            cur_const.x,
            cur_const.y,
            prev_scale.x,
            prev_scale.y,
            prev_const.x,
            prev_const.y,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [w as i32, h as i32] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [
            self.settings.history_weight,
            self.settings.depth_tolerance,
            self.settings.normal_min_cos,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [valid as i32, has_normals as i32, 0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b
    }
}

fn copy_of(gpu: &Gpu, src: &Image) -> Result<Image, AoError> {
    let dst = Image::new(
        gpu,
        &ImageDesc {
            format: src.format,
            width: src.width,
            height: src.height,
            layers: 1,
            usage: src.usage,
        },
        "temporal ao",
    )?;
    gpu.submit_once(|rec| rec.copy_image(src, &dst))?;
    Ok(dst)
}
