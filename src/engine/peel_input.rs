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
use crate::vk::{Gpu, Image, Recorder, VkError};

/// What a [`PeelRenderer`] is made for; size and AO settings can change later
/// ([`PeelRenderer::resize`], [`PeelRenderer::reconfigure`]), the rest needs a new renderer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeelRendererDesc {
    pub width: u32,
    pub height: u32,
    pub settings: AoSettings,
    /// Layers, separation, and whether normals are peeled (a method that reads normals needs
    /// them).
    pub peel: PeelSettings,
    /// The layout of the engine's vertices.
    pub layout: VertexLayout,
    /// How many frames the engine records ahead of the GPU (1..=8): one coverage buffer each.
    pub frames_in_flight: u32,
    pub output_format: vk::Format,
    pub output_mode: OutputMode,
}

/// Everything one frame needs.
#[derive(Clone, Copy)]
pub struct PeelFrame<'a> {
    pub camera: &'a Camera,
    pub geometry: PeelGeometry<'a>,
    pub output: EngineImage<'a>,
}

/// Multi-layer AO of an engine's geometry: depth peeling, the AO kernel (and blur) on every
/// peeled layer, and the output into the engine's image. Persistent resources (the layers, the
/// peel's z-buffer and coverage buffers, the AO image and parameter block) are made once; the
/// GPU must have finished the frames that used them before [`PeelRenderer::resize`] and
/// before the renderer is dropped.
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

    /// Records one frame into `rec` (for an engine's command buffer,
    /// [`Recorder::external`]): the peel, the AO on every layer it recorded, and the output.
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

    /// New AO settings; the AO targets are replaced only when the blur is switched on or off.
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
        let image = output.image;
        if image.format != self.desc.output_format {
            return Err(EngineError::FormatMismatch {
                image: "output",
                expected: self.desc.output_format,
                found: image.format,
            });
        }
        if !image.usage.contains(vk::ImageUsageFlags::COLOR_ATTACHMENT) {
            return Err(VkError::MissingUsage {
                image: "output".into(),
                needed: vk::ImageUsageFlags::COLOR_ATTACHMENT,
                has: image.usage,
            }
            .into());
        }
        if (image.width, image.height) != (self.desc.width, self.desc.height) {
            return Err(EngineError::SizeMismatch {
                image: "output",
                expected_px: (self.desc.width, self.desc.height),
                found_px: (image.width, image.height),
            });
        }
        if self.desc.output_mode == OutputMode::Multiply && output.before.layout == vk::ImageLayout::UNDEFINED
        {
            return Err(EngineError::InvalidInput(
                "output: Multiply reads the target, its before-layout cannot be UNDEFINED".into(),
            ));
        }
        Ok(())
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
