//! `--frames N` with N > 1: N frames along the camera path, each planned from the previous
//! frame's peel (`layered_ao::plan`), peeled, shaded with the noise rotated
//! (`AoSettings::frame_index`) and, unless `--no-temporal`, blended with the history by the
//! temporal filter. Every frame is timed once: the GPU times of a moving camera are one
//! sample each, not a median.

use crate::cli::Options;
use crate::error::RenderError;
use crate::output::FrameErrors;
use crate::path::CameraTrack;
use crate::setup::Setup;
use crate::{next_frame_plan, request_for_frame, warn, AoPipelines, BytesCheck};
use layered_ao::camera::Camera;
use layered_ao::peel::{DepthPeeler, GpuMesh, LayeredGBuffer, PeelSettings};
use layered_ao::plan::FramePlan;
use layered_ao::temporal::TemporalFilter;
use layered_ao::vk::Gpu;

const NS_PER_MS: f64 = 1e6;

/// Host copies of one frame's AO, kept for the reference comparison after the GPU is gone.
// Read only by that comparison, which a build without the `reference` feature leaves out.
#[cfg_attr(not(feature = "reference"), allow(dead_code))]
pub struct FrameImages {
    /// This frame's AO before the filter.
    pub unfiltered: Vec<f32>,
    /// After the filter; `None` with `--no-temporal`.
    pub filtered: Option<Vec<f32>>,
}

/// What one frame of the sequence did.
pub struct FrameRun {
    pub frame: u32,
    pub camera: Camera,
    /// Layers this frame's plan allowed the peel (from the previous frame's count).
    pub layers_planned: u32,
    pub layers_used: u32,
    /// GPU time of this frame's peel, milliseconds.
    pub gbuffer_ms: f64,
    /// GPU time of this frame's AO work (kernel, or dual's four passes), milliseconds.
    pub ao_ms: f64,
    /// GPU time of the temporal filter, milliseconds; `None` with `--no-temporal`.
    pub temporal_ms: Option<f64>,
    /// Kept only with `--reference`, and taken by the comparison.
    #[cfg_attr(not(feature = "reference"), allow(dead_code))]
    pub images: Option<FrameImages>,
    /// Filled by the reference comparison (`truth::per_frame`).
    pub errors: Option<FrameErrors>,
}

/// The whole run.
pub struct Sequence {
    pub frames: Vec<FrameRun>,
    /// The last frame's G-buffer (its layers are written as files).
    pub gbuffer: LayeredGBuffer,
    /// The last frame's result, row 0 at the top: filtered, or with `--no-temporal` the AO.
    pub ao: Vec<f32>,
    /// The plan a frame after the last would use, and its G-buffer bytes against the last
    /// frame's peel (main reports that one).
    pub next_plan: FramePlan,
    pub check: BytesCheck,
}

pub fn render(
    gpu: &Gpu,
    setup: &Setup,
    options: &Options,
    first_plan: &FramePlan,
) -> Result<Sequence, RenderError> {
    let count = options.ao.frames;
    let track = CameraTrack {
        base: setup.camera,
        target: setup.target,
        vertical: setup.vertical,
        path: options.ao.path,
        frames: count,
    };
    let request = first_plan.request;
    let (w, h) = (request.width, request.height);
    let peeler = DepthPeeler::new(gpu)?;
    let mesh = GpuMesh::upload(gpu, &setup.flat)?;
    let pipelines = AoPipelines::new(gpu, &request.resolution)?;
    let mut filter = request
        .temporal
        .map(|t| TemporalFilter::new(gpu, t))
        .transpose()?;
    let keep_images = options.ao.reference_rays > 0;
    let mut plan = first_plan.clone();
    let mut frames = Vec::with_capacity(count as usize);
    let mut mismatch_reported = false;
    let mut last_frame = None;
    for frame in 0..count {
        let camera = track.camera(frame);
        // Only the layers the plan allows: last frame's count plus one probe (DESIGN §6).
        let peel = PeelSettings {
            max_layers: plan.layers_planned,
            ..plan.request.peel
        };
        let gbuffer = peeler.peel(gpu, &mesh, &camera, w, h, &peel)?;
        let ao = pipelines.run(gpu, &gbuffer, &camera, &plan.request.ao)?;
        let filtered = filter
            .as_mut()
            .map(|f| f.apply(gpu, &ao, &gbuffer, &camera))
            .transpose()?;
        // `apply` reports the AO time plus its own. Rounded to whole nanoseconds (the
        // timestamps' resolution), so that the subtraction's rounding does not show in the files.
        let temporal_ms = filtered
            .as_ref()
            .map(|f| ((f.ao_ms - ao.ao_ms) * NS_PER_MS).round() / NS_PER_MS);
        let images = if keep_images {
            Some(FrameImages {
                unfiltered: gpu.read_image_f32(&ao.image, 0)?,
                filtered: filtered
                    .as_ref()
                    .map(|f| gpu.read_image_f32(&f.image, 0))
                    .transpose()?,
            })
        } else {
            None
        };
        let (next, check) = next_frame_plan(&request_for_frame(&request, frame + 1), &gbuffer)?;
        // main checks the last frame's G-buffer itself.
        if let (Some(text), false) = (check.warning(), frame + 1 == count) {
            if !mismatch_reported {
                warn(&format!("frame {frame}: {text} (later frames are not reported)"));
                mismatch_reported = true;
            }
        }
        frames.push(FrameRun {
            frame,
            camera,
            layers_planned: plan.layers_planned,
            layers_used: gbuffer.layers_used(),
            gbuffer_ms: gbuffer.gbuffer_ms,
            ao_ms: ao.ao_ms,
            temporal_ms,
            images,
            errors: None,
        });
        plan = next;
        if frame + 1 == count {
            let result = filtered.as_ref().map_or(&ao.image, |f| &f.image);
            last_frame = Some((gbuffer, gpu.read_image_f32(result, 0)?, check));
        }
    }
    let Some((gbuffer, ao, check)) = last_frame else {
        // The parser accepts no count below 1.
        return Err(RenderError::usage(format!(
            "--frames {count}: no frame to render"
        )));
    };
    Ok(Sequence {
        frames,
        gbuffer,
        ao,
        next_plan: plan,
        check,
    })
}
