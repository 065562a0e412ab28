//! `--frames N` with N > 1: N frames along the camera path through one `AoPipeline`: each
//! frame's layers follow the previous frame's coverage, its noise is rotated
//! (`AoSettings::frame_index`) and, unless `--no-temporal`, it is blended with the history by
//! the temporal filter. Every frame is timed once: the GPU times of a moving camera are one
//! sample each, not a median.

use crate::cli::Options;
use crate::error::RenderError;
use crate::output::FrameErrors;
use crate::path::CameraTrack;
use crate::setup::Setup;
use crate::{mesh_frame, stage_times, BytesCheck, Peeled};
use layered_ao::ao::AoSettings;
use layered_ao::camera::Camera;
use layered_ao::peel::GpuMesh;
use layered_ao::pipeline::{AoPipeline, PipelineDesc};
use layered_ao::plan::FramePlan;
use layered_ao::vk::{Gpu, GpuTimer};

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
    /// Layers this frame recorded (from the previous frame's count: its layers plus a probe).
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
    pub gbuffer: Peeled,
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
    desc: &PipelineDesc,
) -> Result<Sequence, RenderError> {
    let count = options.ao.frames;
    let track = CameraTrack {
        base: setup.camera,
        target: setup.target,
        vertical: setup.vertical,
        path: options.ao.path,
        frames: count,
    };
    let mut pipeline = AoPipeline::new(gpu, desc)?;
    let mesh = GpuMesh::upload(gpu, &setup.flat)?;
    let draws = [mesh.draw()];
    let timer = GpuTimer::new(gpu, 4)?;
    let keep_images = options.ao.reference_rays > 0;
    let mut frames = Vec::with_capacity(count as usize);
    for frame in 0..count {
        let camera = track.camera(frame);
        if desc.temporal.is_none() {
            // Unfiltered frames rotate their noise too, so the comparison differs only by
            // the filter (with it, the pipeline turns the noise itself).
            pipeline.set_ao(&AoSettings {
                frame_index: frame,
                ..desc.ao
            })?;
        }
        timer.reset();
        let recorded = pipeline.render(&mesh_frame(&camera, &mesh, &draws, &timer))?;
        let (gbuffer_ms, ao_ms, temporal_ms) = stage_times(&timer)?;
        let images = if keep_images {
            Some(FrameImages {
                unfiltered: gpu.read_image_f32(pipeline.unfiltered_ao_image(), 0)?,
                filtered: desc
                    .temporal
                    .map(|_| gpu.read_image_f32(pipeline.ao_image(), 0))
                    .transpose()?,
            })
        } else {
            None
        };
        let coverage = pipeline.coverage_px().unwrap_or_default();
        frames.push(FrameRun {
            frame,
            camera,
            layers_planned: recorded.layers,
            layers_used: coverage.iter().take_while(|&&c| c > 0).count() as u32,
            gbuffer_ms,
            ao_ms,
            temporal_ms: desc.temporal.and(temporal_ms),
            images,
            errors: None,
        });
    }
    if frames.is_empty() {
        // The parser accepts no count below 1.
        return Err(RenderError::usage(
            "--frames",
            format!("{count}: no frame to render"),
        ));
    }
    let coverage = pipeline.coverage_px().unwrap_or_default().to_vec();
    let gbuffer = Peeled::read(gpu, &pipeline.gbuffer(), &coverage)?;
    let ao = gpu.read_image_f32(pipeline.ao_image(), 0)?;
    let next_plan = pipeline.plan();
    let check = BytesCheck {
        planned: next_plan.total_bytes(),
        allocated: pipeline.bytes(),
    };
    Ok(Sequence {
        frames,
        gbuffer,
        ao,
        next_plan,
        check,
    })
}
