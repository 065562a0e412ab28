//! One peel per (scene, K, normals): an `AoPipeline` with the peel input whose frames settle on
//! the scene's layers, its G-buffer time, and its layers for the AO pipelines that read them
//! (`InputDesc::Layers`), so that every method, preset and resolution is timed on the same
//! G-buffer.

use crate::sweep::BoxError;
use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::camera::Camera;
use layered_ao::peel::{GBufferView, GpuMesh};
use layered_ao::pipeline::{
    AoPipeline, FrameInputs, GuardBand, InputDesc, OutputDesc, PipelineDesc, Resolution, Source, Timing,
};
use layered_ao::plan::FramePlan;
use layered_ao::timing::median;
use layered_ao::vk::{Gpu, GpuTimer};

/// What the passes of the peel are called in the plan (`written_by`).
const PEEL_PASS: &str = "peel";

/// A scene peeled into K layers by a pipeline of its own.
pub struct Peeled {
    pipeline: AoPipeline,
    /// Median GPU time of the peel (the pipeline's "gbuffer" stage) over the timed frames.
    pub gbuffer_ms: f64,
    /// Layers with coverage (the last recorded layer may be the empty probe).
    pub layers_used: u32,
}

/// How many frames a peel runs and times.
#[derive(Clone, Copy, Debug)]
pub struct Frames {
    pub warmup: usize,
    pub timed: usize,
}

/// What to peel: size in pixels, layers asked for, the method whose normals decide the peel's,
/// the border beyond the frame.
#[derive(Clone, Copy, Debug)]
pub struct Request {
    pub size: (u32, u32),
    pub k: u32,
    pub method: AoMethod,
    pub frames: Frames,
    pub guard_band: GuardBand,
}

impl Peeled {
    /// Peels `mesh` seen by `camera` into up to `k` layers (`radius`: the scene's AO radius), with
    /// normals where `method` reads them (a method without normals gets a cheaper peel, and that saving is its own). One
    /// frame settles the layer count (the first frame peels all `k`; every later one the
    /// scene's layers plus the empty probe), then `frames.warmup` untimed and `frames.timed`
    /// timed frames, each submitted and waited for.
    pub fn new(
        gpu: &Gpu,
        camera: &Camera,
        radius: f32,
        mesh: &GpuMesh,
        request: Request,
    ) -> Result<Self, BoxError> {
        let Request {
            size: (width, height),
            k,
            method,
            frames,
            guard_band,
        } = request;
        // The pipeline's own AO is not measured; the cheapest preset keeps it out of the way.
        let ao = AoSettings::new(method, Preset::Low, radius);
        let desc = PipelineDesc {
            guard_band,
            ..PipelineDesc::for_mesh(width, height, ao, k)
        };
        let mut pipeline = AoPipeline::new(gpu, &desc)?;
        let draws = [mesh.draw()];
        // Room for every stage a frame of this description has.
        let timer = GpuTimer::new(gpu, 4)?;
        let mut times_ms = Vec::with_capacity(frames.timed);
        for frame in 0..1 + frames.warmup + frames.timed.max(1) {
            timer.reset();
            let inputs = FrameInputs {
                timer: Some((&timer, Timing::Stages)),
                ..FrameInputs::new(camera, Source::Geometry(mesh.geometry(&draws)))
            };
            pipeline.render(&inputs)?;
            if frame > frames.warmup {
                let regions = timer.read()?;
                let gbuffer = regions
                    .iter()
                    .find(|r| r.name == "gbuffer")
                    .ok_or("the peel frame has no gbuffer stage")?;
                times_ms.push(gbuffer.ms);
            }
        }
        let layers_used = pipeline
            .coverage_px()
            .ok_or("the peel read back no coverage")?
            .iter()
            .take_while(|&&c| c > 0)
            .count() as u32;
        Ok(Self {
            pipeline,
            gbuffer_ms: median(&times_ms),
            layers_used,
        })
    }

    /// The layers of the last frame, exactly as a frame of the peel input hands them to its AO
    /// passes (the empty probe included).
    pub fn view(&self) -> GBufferView<'_> {
        self.pipeline.gbuffer()
    }

    /// Device bytes of the peel's own resources in its plan (layers, z-buffer, coverage
    /// buffers): with an AO pipeline's plan on these layers, what one pipeline with the peel
    /// input holds for that configuration.
    pub fn plan_bytes(&self) -> u64 {
        peel_bytes(&self.pipeline.plan())
    }
}

/// Bytes of the resources the peel writes in `plan`.
fn peel_bytes(plan: &FramePlan) -> u64 {
    let images = plan
        .images
        .iter()
        .filter(|i| i.written_by == PEEL_PASS)
        .map(|i| i.bytes);
    let buffers = plan
        .buffers
        .iter()
        .filter(|b| b.written_by == PEEL_PASS)
        .map(|b| b.bytes);
    images.chain(buffers).sum()
}

/// A pipeline description for AO on `view`'s layers (their image size and guard band, no
/// temporal filter, the crate's own output): its plan then lists exactly what the frames on
/// these layers hold.
pub fn layers_desc(view: &GBufferView<'_>, ao: AoSettings, resolution: Resolution) -> PipelineDesc {
    let (width, height) = view.image_size();
    PipelineDesc {
        width,
        height,
        input: InputDesc::Layers {
            max_layers: (view.layers.len() as u32).max(1),
            normals: view.has_normals(),
        },
        ao,
        resolution,
        temporal: None,
        output: OutputDesc::Own,
        frames_in_flight: 1,
        guard_band: match view.guard_px {
            0 => GuardBand::Off,
            px => GuardBand::Px(px),
        },
    }
}
