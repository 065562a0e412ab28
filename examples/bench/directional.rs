//! Bent normals and SSDO of a configuration (`--outputs bent-normals,ssdo`): a peel pipeline of
//! its own with those outputs (SSDO reads every layer's albedo, which only a peel writes; the
//! AO pipelines of the sweep read bare layers), its AO-stage time, and the errors against the
//! view's directional reference.

use crate::cli::BenchArgs;
use crate::common::directional::errors::errors;
pub use crate::common::directional::tone_map;
use crate::common::directional::DirectionalImages;
use crate::scenes::View;
use crate::sweep::BoxError;
use glam::Vec3;
use layered_ao::ao::AoSettings;
use layered_ao::peel::GpuMesh;
use layered_ao::pipeline::{AoPipeline, FrameInputs, InputDesc, PipelineDesc, Resolution, Source, Timing};
use layered_ao::reference::DirectionalImage;
use layered_ao::timing::median;
use layered_ao::vk::{Gpu, GpuTimer};
use serde::Serialize;

/// A configuration's directional columns. A quantity not asked for is `None`; a method without
/// normals (ssao) has no row at all.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct DirectionalRow {
    /// Median GPU time of the AO stage of a frame with the directional outputs (k_A, bent
    /// normals and SSDO together), over the timed frames.
    pub directional_ao_ms: f64,
    /// Angle to the reference's bent normal, degrees, over pixels with reference k_A >= 0.02.
    pub bent_normal_mean_deg: Option<f64>,
    pub bent_normal_p95_deg: Option<f64>,
    /// Linear RGB radiance against the reference's L_ssdo.
    pub ssdo_rmse: Option<f64>,
    pub ssdo_psnr: Option<f64>,
    /// The AO-only baseline (this frame's k_A times the unoccluded sky, no bounce).
    pub ssdo_baseline_rmse: Option<f64>,
    pub ssdo_baseline_psnr: Option<f64>,
}

/// What a contact sheet shows of a configuration: its SSDO radiance and AO-only baseline.
pub struct SsdoImages {
    pub label: String,
    pub ssdo: Vec<Vec3>,
    pub baseline: Vec<Vec3>,
}

/// A frame's SSDO radiance and its AO-only baseline.
pub type SsdoAndBaseline = (Vec<Vec3>, Vec<Vec3>);

/// One configuration with the directional outputs.
pub struct Config<'a> {
    pub view: &'a View,
    pub mesh: &'a GpuMesh,
    pub ao: AoSettings,
    pub resolution: Resolution,
    pub layers: u32,
}

/// Runs `config` with `args.outputs` (one frame settles the layer count, then the warm-up and
/// timed frames), and measures its last frame against `reference`.
pub fn measure(
    gpu: &Gpu,
    args: &BenchArgs,
    config: &Config<'_>,
    reference: &DirectionalImage,
) -> Result<(DirectionalRow, Option<SsdoAndBaseline>), BoxError> {
    let mut desc = PipelineDesc {
        guard_band: args.guard_band,
        resolution: config.resolution,
        outputs: args.outputs,
        ..PipelineDesc::for_mesh(args.width, args.height, config.ao, config.layers)
    };
    if let InputDesc::Peel { peel, .. } = &mut desc.input {
        peel.generator = args.gbuffer_method;
    }
    let mut pipeline = AoPipeline::new(gpu, &desc)?;
    let camera = &config.view.camera;
    let draws = [config.mesh.draw()];
    let timer = GpuTimer::new(gpu, 4)?;
    let mut times_ms = Vec::with_capacity(args.frames);
    for frame in 0..1 + args.warmup + args.frames.max(1) {
        timer.reset();
        let inputs = FrameInputs {
            timer: Some((&timer, Timing::Stages)),
            ..FrameInputs::new(camera, Source::Geometry(config.mesh.geometry(&draws)))
        };
        pipeline.render(&inputs)?;
        if frame > args.warmup {
            let regions = timer.read()?;
            let ao = regions
                .iter()
                .find(|r| r.name == "ao")
                .ok_or("a directional frame has no ao stage")?;
            times_ms.push(ao.ms);
        }
    }
    let ao = gpu.read_image_f32(pipeline.ao_image(), 0)?;
    let images = DirectionalImages::read(gpu, &pipeline, camera)?
        .ok_or("the pipeline computed no bent normals or SSDO")?;
    let e = errors(&images, &ao, reference)?;
    let row = DirectionalRow {
        directional_ao_ms: median(&times_ms),
        bent_normal_mean_deg: e.bent_normal.map(|m| m.mean_deg),
        bent_normal_p95_deg: e.bent_normal.map(|m| m.p95_deg),
        ssdo_rmse: e.ssdo.map(|m| m.rmse),
        ssdo_psnr: e.ssdo.map(|m| m.psnr),
        ssdo_baseline_rmse: e.ssdo.map(|m| m.rmse_baseline),
        ssdo_baseline_psnr: e.ssdo.map(|m| m.psnr_baseline),
    };
    Ok((row, images.ssdo.map(|s| (s, e.baseline))))
}
