//! The second engine input path (issue 10): the crate depth-peels K layers of the engine's own
//! vertex and index buffers, runs multi-layer AO on them and writes k_A into the engine's
//! image, all recorded into the engine's command buffer with no host round trip.
//!
//! The engine describes its geometry once per frame as a [`PeelGeometry`]: its vertex and index
//! buffers (wrapped once with [`Buffer::from_external`]), the [`VertexLayout`], the index type
//! and the draws, each with its own transform ([`crate::peel::Placement`]). The layer count
//! follows the scene by the frame plan's rule (all `max_layers` in the first frame, then the
//! layers that had coverage plus one probe), from coverage counts the host reads when the
//! frame slot comes round again ([`PeelTargets`]).
//!
//! | input | needs | before the recorded commands | after |
//! |---|---|---|---|
//! | vertex buffer | `VERTEX_BUFFER` usage | the engine's writes made available to `VERTEX_ATTRIBUTE_INPUT` (a barrier, or the upload's submission waited for) | unchanged, only read |
//! | index buffer | `INDEX_BUFFER` usage | as the vertex buffer, for `INDEX_INPUT` | unchanged, only read |
//! | output | as [`super::AoRenderer`]'s output | [`EngineImage::before`] | [`EngineImage::after`] |
//!
//! [`Buffer::from_external`]: crate::vk::Buffer::from_external

use super::ao_output::{AoOutputPass, OutputMode};
use super::{EngineError, EngineImage};
use crate::ao::{AoPass, AoSettings, AoTargets};
use crate::camera::Camera;
use crate::peel::{
    DepthPeeler, LayeredGBuffer, PeelGeometry, PeelSettings, PeelTargets, RecordedPeel, VertexLayout,
    MAX_LAYERS,
};
use crate::vk::ash::vk;
use crate::vk::{Gpu, Image, Recorder};

/// What a [`PeelRenderer`] is made for; size and AO settings can change later
/// ([`PeelRenderer::resize`], [`PeelRenderer::reconfigure`]), the rest needs a new renderer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeelRendererDesc {
    /// Size in pixels of the peeled layers and of the output image.
    pub width: u32,
    pub height: u32,
    /// Method, preset, radius, blur, ... (see [`AoSettings`]).
    pub settings: AoSettings,
    /// Layers, separation, and whether normals are peeled (a method that reads normals needs
    /// them).
    pub peel: PeelSettings,
    /// The layout of the engine's vertices.
    pub layout: VertexLayout,
    /// How many frames the engine records ahead of the GPU (1..=8): one coverage buffer each.
    pub frames_in_flight: u32,
    /// As [`super::RendererDesc::output_format`].
    pub output_format: vk::Format,
    /// Store k_A, or multiply the target's rgb by it.
    pub output_mode: OutputMode,
}

/// Everything one frame needs.
#[derive(Clone, Copy)]
pub struct PeelFrame<'a> {
    /// View and projection of this frame (any supported projection).
    pub camera: &'a Camera,
    /// The engine's buffers, vertex layout, index type and draws with their transforms.
    pub geometry: PeelGeometry<'a>,
    /// The image k_A goes into, with its states before and after.
    pub output: EngineImage<'a>,
}

/// Multi-layer AO of an engine's geometry: depth peeling, the AO kernel (and blur) on every
/// peeled layer, and the output into the engine's image. Persistent resources (the layers, the
/// peel's z-buffer and coverage buffers, the AO image and parameter block) are made once; the
/// GPU must have finished the frames that used them before [`PeelRenderer::resize`] and
/// before the renderer is dropped.
///
/// ```
/// use layered_ao::ao::{AoMethod, AoSettings, Preset};
/// use layered_ao::camera::{Camera, DepthMode, Projection};
/// use layered_ao::engine::{EngineImage, OutputMode, PeelFrame, PeelRenderer, PeelRendererDesc};
/// use layered_ao::peel::{MeshDraw, PeelGeometry, PeelSettings, Placement, VertexLayout};
/// use layered_ao::vk::ash::vk;
/// use layered_ao::vk::{ExternalState, Gpu, GpuOptions, Image, ImageDesc};
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// // An engine makes this with `Gpu::from_external` and wraps its buffers with
/// // `Buffer::from_external`, its image with `Image::from_external`; the crate's own context
/// // stands in for it here.
/// let gpu = Gpu::new(&GpuOptions::default())?;
/// let (width, height) = (64, 48);
/// // The engine's mesh: one 20 x 20 square at z = 0, positions only (the peel then stores
/// // face normals), 16-bit indices.
/// let corners = [[-10.0f32, -10.0, 0.0], [10.0, -10.0, 0.0], [10.0, 10.0, 0.0], [-10.0, 10.0, 0.0]];
/// let vertex_bytes: Vec<u8> = corners.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
/// let index_bytes: Vec<u8> = [0u16, 1, 2, 0, 2, 3].iter().flat_map(|i| i.to_le_bytes()).collect();
/// let vertices = gpu.upload_buffer(&vertex_bytes, vk::BufferUsageFlags::VERTEX_BUFFER, "vertices")?;
/// let indices = gpu.upload_buffer(&index_bytes, vk::BufferUsageFlags::INDEX_BUFFER, "indices")?;
/// let layout = VertexLayout {
///     position_format: vk::Format::R32G32B32_SFLOAT,
///     stride_bytes: 12,
///     position_offset_bytes: 0,
///     normal: None,
/// };
/// let draws = [MeshDraw {
///     first_index: 0,
///     index_count: 6,
///     vertex_offset: 0,
///     placement: Placement::WorldFromModel(glam::DMat4::IDENTITY),
/// }];
/// let output = Image::new(&gpu, &ImageDesc {
///     format: vk::Format::R32_SFLOAT,
///     width,
///     height,
///     layers: 1,
///     usage: vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
/// }, "engine output")?;
/// let camera = Camera::look_at(
///     glam::Vec3::new(0.0, 2.0, 5.0),
///     glam::Vec3::ZERO,
///     glam::Vec3::Y,
///     Projection::Perspective { fov_y_rad: 1.0, near: 0.1, far: 100.0, depth: DepthMode::Reversed },
/// );
/// let mut renderer = PeelRenderer::new(&gpu, &PeelRendererDesc {
///     width,
///     height,
///     settings: AoSettings::new(AoMethod::Gtao, Preset::Low, 0.5),
///     peel: PeelSettings::default(),
///     layout,
///     frames_in_flight: 1,
///     output_format: vk::Format::R32_SFLOAT,
///     output_mode: OutputMode::Store,
/// })?;
/// let frame = PeelFrame {
///     camera: &camera,
///     geometry: PeelGeometry { vertices: &vertices, layout, indices: &indices,
///         index_type: vk::IndexType::UINT16, draws: &draws },
///     output: EngineImage {
///         image: &output,
///         before: ExternalState::UNDEFINED,
///         after: ExternalState::UNDEFINED, // keep COLOR_ATTACHMENT_OPTIMAL
///     },
/// };
/// let mut recorded = None;
/// gpu.submit_once(|rec| {
///     recorded = Some(renderer.record_with(rec, &frame));
///     Ok(())
/// })?;
/// let recorded = recorded.expect("the closure ran")?;
/// // The first frame knows nothing of the scene and records all `max_layers`.
/// assert_eq!(recorded.layers_recorded, 4);
/// // One plane occludes nothing (the kernels' own bound for an open plane is 0.99).
/// assert!(gpu.read_image_f32(&output, 0)?.iter().all(|&k| k >= 0.99));
/// # Ok(())
/// # }
/// ```
pub struct PeelRenderer {
    gpu: Gpu,
    desc: PeelRendererDesc,
    peeler: DepthPeeler,
    targets: PeelTargets,
    ao: AoPass,
    ao_targets: AoTargets,
    output: AoOutputPass,
}

impl PeelRenderer {
    /// Creates the pipelines and persistent resources. Refused: invalid AO or peel settings,
    /// a method that needs normals with `peel.normals` off ([`EngineError::InvalidInput`]),
    /// a vertex layout or output format the crate or device cannot use.
    pub fn new(gpu: &Gpu, desc: &PeelRendererDesc) -> Result<Self, EngineError> {
        check_desc(desc)?;
        let output = AoOutputPass::new(gpu, desc.output_format, desc.output_mode)?;
        let peeler = DepthPeeler::for_layout(gpu, &desc.layout)?;
        let (targets, ao_targets) = frame_resources(gpu, desc)?;
        Ok(Self {
            gpu: gpu.clone(),
            desc: *desc,
            peeler,
            targets,
            ao: AoPass::new(gpu)?,
            ao_targets,
            output,
        })
    }

    /// What the renderer is made for now (after resizes and reconfigurations).
    pub fn desc(&self) -> &PeelRendererDesc {
        &self.desc
    }

    /// The layers of the latest recorded frame.
    pub fn gbuffer(&self) -> &LayeredGBuffer {
        self.targets.gbuffer()
    }

    /// The peel's targets: layer count for the next frame, coverage read back so far.
    pub fn peel_targets(&self) -> &PeelTargets {
        &self.targets
    }

    /// The crate's R32F k_A image of the latest recorded frame (row 0 at the top).
    pub fn ao_image(&self) -> &Image {
        &self.ao_targets.image
    }

    /// Device memory of the persistent images and buffers (layers, z-buffer, coverage, AO).
    pub fn bytes(&self) -> u64 {
        self.targets.bytes() + self.ao_targets.image.size_bytes()
    }

    /// Records one frame into the engine's command buffer `cmd`; see
    /// [`PeelRenderer::record_with`].
    ///
    /// # Safety
    /// As for [`Recorder::external`]: `cmd` is a primary command buffer of the renderer's
    /// device in the recording state, outside any rendering; the engine's buffers and images in
    /// `frame` and the renderer stay alive until the GPU has executed `cmd`.
    pub unsafe fn record(
        &mut self,
        cmd: vk::CommandBuffer,
        frame: &PeelFrame<'_>,
    ) -> Result<RecordedPeel, EngineError> {
        let gpu = self.gpu.clone();
        // SAFETY: forwarded to the caller (see above).
        let mut rec = unsafe { Recorder::external(&gpu, cmd) };
        self.record_with(&mut rec, frame)
    }

    /// Records one frame into `rec` (for example one of [`Gpu::submit_once`]): the peel, the AO on every layer it recorded, and the output.
    /// The frame contract of [`DepthPeeler::record`] applies: frame `n` is recorded once
    /// frame `n - frames_in_flight` has finished, and submissions keep the recording order.
    /// Every check is made before the first command is recorded, so a refusal leaves the
    /// command buffer untouched.
    pub fn record_with(
        &mut self,
        rec: &mut Recorder<'_>,
        frame: &PeelFrame<'_>,
    ) -> Result<RecordedPeel, EngineError> {
        self.check_output(&frame.output)?;
        frame.geometry.validate(&self.gpu)?;
        frame.output.image.set_external_state(frame.output.before);
        let recorded =
            self.peeler
                .record(rec, &self.gpu, &frame.geometry, frame.camera, &mut self.targets)?;
        // The G-buffer holds exactly this frame's layers (an empty probe included, which tells
        // the kernels that a last surface has nothing behind it).
        self.ao.record(
            rec,
            self.targets.gbuffer(),
            frame.camera,
            &self.desc.settings,
            MAX_LAYERS,
            &self.ao_targets,
        )?;
        self.output
            .record(rec, &self.ao_targets.image, frame.output.image)?;
        rec.release(frame.output.image, frame.output.after);
        Ok(recorded)
    }

    /// New size: the layers and AO targets are replaced (the old ones freed first), and the
    /// layer count starts again from `max_layers`.
    pub fn resize(&mut self, width: u32, height: u32) -> Result<(), EngineError> {
        let desc = PeelRendererDesc {
            width,
            height,
            ..self.desc
        };
        check_desc(&desc)?;
        // Placeholders of one pixel hold the slots while the old resources are freed, so the
        // peak is one full set.
        let small = PeelRendererDesc {
            width: 1,
            height: 1,
            ..desc
        };
        let (t, a) = frame_resources(&self.gpu, &small)?;
        drop(std::mem::replace(&mut self.targets, t));
        drop(std::mem::replace(&mut self.ao_targets, a));
        let (targets, ao_targets) = frame_resources(&self.gpu, &desc)?;
        self.targets = targets;
        self.ao_targets = ao_targets;
        self.desc = desc;
        Ok(())
    }

    /// New AO settings; the AO targets are replaced only when the blur is switched on or off
    /// (the GPU must then have finished the frames that used them, as for a resize). Invalid
    /// settings are refused and the old ones kept.
    pub fn reconfigure(&mut self, settings: &AoSettings) -> Result<(), EngineError> {
        let desc = PeelRendererDesc {
            settings: *settings,
            ..self.desc
        };
        check_desc(&desc)?;
        if settings.blur.is_some() != self.desc.settings.blur.is_some() {
            self.ao_targets = AoTargets::new(&self.gpu, desc.width, desc.height, settings.blur.is_some())?;
        }
        self.desc = desc;
        Ok(())
    }

    fn check_output(&self, output: &EngineImage<'_>) -> Result<(), EngineError> {
        super::renderer::check_output(
            (self.desc.width, self.desc.height),
            self.desc.output_format,
            self.desc.output_mode,
            output,
        )
    }
}

fn check_desc(desc: &PeelRendererDesc) -> Result<(), EngineError> {
    desc.settings.validate()?;
    if desc.settings.method.uses_normals() && !desc.peel.normals {
        return Err(EngineError::InvalidInput(format!(
            "{} needs normals, but the peel is set to write none",
            desc.settings.method.name()
        )));
    }
    Ok(())
}

fn frame_resources(gpu: &Gpu, desc: &PeelRendererDesc) -> Result<(PeelTargets, AoTargets), EngineError> {
    let targets = PeelTargets::new(gpu, desc.width, desc.height, &desc.peel, desc.frames_in_flight)?;
    let ao_targets = AoTargets::new(gpu, desc.width, desc.height, desc.settings.blur.is_some())?;
    Ok((targets, ao_targets))
}
