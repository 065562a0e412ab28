//! Frames through the one pipeline, for the tests: descriptions of the inputs they use, one
//! pipeline kept across requests, and the AO read back.
#![allow(dead_code)] // each test binary uses a different subset

use layered_ao::ao::AoSettings;
use layered_ao::camera::Camera;
use layered_ao::peel::{GBufferView, GpuMesh, MeshDraw, PeelSettings, VertexLayout, MAX_LAYERS};
use layered_ao::pipeline::{
    AoPipeline, FrameInputs, GuardBand, InputDesc, OutputDesc, PipelineDesc, PipelineError, Resolution,
    Source,
};
use layered_ao::vk::Gpu;

/// A frame of a caller's layers the size of `view` (room for every layer the crate allows,
/// normals where `view` has them) with `ao`: full resolution, no temporal filter, the crate's
/// own output, one frame in flight.
pub fn layers_desc(view: &GBufferView<'_>, ao: &AoSettings) -> PipelineDesc {
    PipelineDesc {
        width: view.width,
        height: view.height,
        input: InputDesc::Layers {
            max_layers: MAX_LAYERS,
            normals: view.has_normals(),
        },
        ao: *ao,
        resolution: Resolution::Full,
        temporal: None,
        output: OutputDesc::Own,
        frames_in_flight: 1,
        // The caller's layers are the frame's size: no border beyond it.
        guard_band: GuardBand::Off,
    }
}

/// [`PipelineDesc::for_mesh`] with the normals chosen rather than following the method (a
/// method that reads none may still get a G-buffer with them).
pub fn mesh_desc(width: u32, height: u32, ao: &AoSettings, layers: u32, normals: bool) -> PipelineDesc {
    PipelineDesc {
        input: InputDesc::Peel {
            peel: PeelSettings {
                max_layers: layers,
                normals,
                ..PeelSettings::default()
            },
            layout: VertexLayout::CRATE,
        },
        ..PipelineDesc::for_mesh(width, height, *ao, layers)
    }
}

/// A crate mesh on the GPU with its one draw, ready to be a frame's source.
pub struct Mesh {
    pub mesh: GpuMesh,
    draws: [MeshDraw; 1],
}

impl Mesh {
    pub fn upload(gpu: &Gpu, flat: &layered_ao::scene::FlatMesh) -> Self {
        let mesh = GpuMesh::upload(gpu, flat).expect("mesh upload");
        let draws = [mesh.draw()];
        Self { mesh, draws }
    }

    pub fn source(&self) -> Source<'_> {
        Source::Geometry(self.mesh.geometry(&self.draws))
    }

    /// A frame of this mesh seen by `camera`, into the crate's own image.
    pub fn frame<'a>(&'a self, camera: &'a Camera) -> FrameInputs<'a> {
        FrameInputs::new(camera, self.source())
    }
}

/// One pipeline, made on the first request and reconfigured whenever a request's description
/// differs. What a pipeline carries from frame to frame carries over here too: a peel's layer
/// count follows the coverage of the last frame and a history stays while its images do. A
/// test that starts another scene or view with the same description calls
/// [`Frames::restart`] first.
#[derive(Default)]
pub struct Frames {
    pipeline: Option<AoPipeline>,
}

impl Frames {
    pub fn new() -> Self {
        Self::default()
    }

    /// Renders `frame` with a pipeline made for `desc` (submitted and waited for).
    pub fn render(
        &mut self,
        gpu: &Gpu,
        desc: &PipelineDesc,
        frame: &FrameInputs<'_>,
    ) -> Result<&AoPipeline, PipelineError> {
        let pipeline = match &mut self.pipeline {
            Some(p) => {
                if p.desc() != desc {
                    p.reconfigure(desc)?;
                }
                p
            }
            none => none.insert(AoPipeline::new(gpu, desc)?),
        };
        pipeline.render(frame)?;
        Ok(pipeline)
    }

    /// [`Frames::render`], the crate's AO image read back; any error fails the test.
    #[track_caller]
    pub fn ao(&mut self, gpu: &Gpu, desc: &PipelineDesc, frame: &FrameInputs<'_>) -> Vec<f32> {
        let pipeline = self
            .render(gpu, desc, frame)
            .unwrap_or_else(|e| panic!("frame refused: {e}"));
        read_ao(gpu, pipeline)
    }

    /// AO of a caller's layers ([`layers_desc`]) with `ao` at full resolution.
    #[track_caller]
    pub fn layers_ao(
        &mut self,
        gpu: &Gpu,
        view: &GBufferView<'_>,
        camera: &Camera,
        ao: &AoSettings,
    ) -> Vec<f32> {
        self.ao(
            gpu,
            &layers_desc(view, ao),
            &FrameInputs::new(camera, Source::Layers(view)),
        )
    }

    /// Forgets the pipeline (its layer count and history with it); the next request makes a
    /// new one.
    pub fn restart(&mut self) {
        self.pipeline = None;
    }

    pub fn pipeline(&self) -> Option<&AoPipeline> {
        self.pipeline.as_ref()
    }
}

/// The pipeline's AO image of its last frame, read back.
#[track_caller]
pub fn read_ao(gpu: &Gpu, pipeline: &AoPipeline) -> Vec<f32> {
    gpu.read_image_f32(pipeline.ao_image(), 0).expect("AO readback")
}

/// The plan's bytes (texel size x extent of each resource) against what the allocator handed
/// out: the same, but for each allocation's rounding up to its alignment (on lavapipe a 1x1
/// placeholder image takes 256 bytes), so at most a page.
#[track_caller]
pub fn assert_planned_is_allocated(plan: &layered_ao::plan::FramePlan, allocated: u64) {
    let planned = plan.total_bytes();
    assert!(
        planned <= allocated && allocated - planned < 4096,
        "planned {planned} bytes, allocated {allocated}"
    );
}
