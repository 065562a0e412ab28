//! [`AoRenderer`]: the per-frame object an engine keeps.

use super::ao_output::{AoOutputPass, OutputMode};
use super::depth_import::{DepthImport, NormalsDesc, DEPTH_FORMATS};
use super::EngineError;
use crate::ao::{AoPass, AoSettings, AoTargets};
use crate::camera::Camera;
use crate::peel::{Layer, LayeredGBuffer, DEPTH_FORMAT, NORMAL_FORMAT};
use crate::vk::ash::vk;
use crate::vk::{format_features, ExternalState, Gpu, Image, ImageDesc, Recorder, VkError};

/// What an [`AoRenderer`] is made for; changing any of it but size and settings means a new
/// renderer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RendererDesc {
    /// Size in pixels of the engine's depth, normals and output (all the same).
    pub width: u32,
    pub height: u32,
    /// Method, preset, radius, blur, ... (see [`AoSettings`]).
    pub settings: AoSettings,
    /// The engine's depth format: `D32_SFLOAT`, `D24_UNORM_S8_UINT` or `D16_UNORM`.
    pub depth_format: vk::Format,
    /// The engine's normals, or `None` to reconstruct them from depth.
    pub normals: Option<NormalsDesc>,
    /// The engine's output image format: `R8_UNORM`, `R16_SFLOAT` or `R32_SFLOAT` for
    /// [`OutputMode::Store`]; any blendable colour format for [`OutputMode::Multiply`].
    pub output_format: vk::Format,
    pub output_mode: OutputMode,
}

/// One of the engine's images for one frame, with the state the engine leaves it in before the
/// crate's commands and the state the crate is to leave it in after them.
#[derive(Clone, Copy)]
pub struct EngineImage<'a> {
    /// Wrapped once with [`Image::from_external`] (or any image of the context).
    pub image: &'a Image,
    /// Layout, stage and access of the engine's last use before the crate's commands.
    pub before: ExternalState,
    /// Layout, stage and access of the engine's next use after them (the crate's commands end
    /// with the barrier to it).
    pub after: ExternalState,
}

/// Everything one frame needs.
#[derive(Clone, Copy)]
pub struct FrameInputs<'a> {
    /// The camera the depth was rendered with (its projection decodes the depth; the view
    /// matrix is used only for world-space normals).
    pub camera: &'a Camera,
    pub depth: EngineImage<'a>,
    /// Present exactly when the renderer was made with [`RendererDesc::normals`].
    pub normals: Option<EngineImage<'a>>,
    pub output: EngineImage<'a>,
}

/// Ambient occlusion for an engine: hardware depth in, k_A out (stored or multiplied into the
/// engine's image), recorded into the engine's command buffer with every barrier inside.
///
/// Persistent resources (layer-0 G-buffer, AO image, parameter block, blur scratch) are made
/// once and reused every frame. [`AoRenderer::resize`] and [`AoRenderer::reconfigure`] replace
/// what they must; dropping the renderer frees everything it made. Before either, and before
/// dropping it, the GPU must have finished the frames that used it (the engine's frame fences).
///
/// Command buffers recorded with one renderer must be submitted to one queue in the order they
/// were recorded: the barriers between frames (a frame's import waits for the previous frame's
/// kernels to stop reading layer 0) are derived in recording order. Within that, any number of
/// frames may be in flight.
///
/// ```
/// use layered_ao::ao::{AoMethod, AoSettings, Preset};
/// use layered_ao::camera::{Camera, DepthMode, Projection};
/// use layered_ao::engine::{AoRenderer, EngineImage, FrameInputs, OutputMode, RendererDesc};
/// use layered_ao::vk::ash::vk;
/// use layered_ao::vk::{ExternalState, Gpu, GpuOptions, Image, ImageDesc};
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// // An engine makes this with `Gpu::from_external` and wraps its images with
/// // `Image::from_external`; the crate's own context stands in for it here.
/// let gpu = Gpu::new(&GpuOptions::default())?;
/// let (width, height) = (64, 48);
/// let image = |format, usage| {
///     Image::new(&gpu, &ImageDesc { format, width, height, layers: 1, usage }, "engine image")
/// };
/// let depth = image(
///     vk::Format::D32_SFLOAT,
///     vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT
///         | vk::ImageUsageFlags::SAMPLED
///         | vk::ImageUsageFlags::TRANSFER_DST,
/// )?;
/// let output = image(
///     vk::Format::R32_SFLOAT,
///     // Written by the crate, sampled by the engine's lighting, read back here.
///     vk::ImageUsageFlags::COLOR_ATTACHMENT
///         | vk::ImageUsageFlags::SAMPLED
///         | vk::ImageUsageFlags::TRANSFER_SRC,
/// )?;
/// let camera = Camera::look_at(
///     glam::Vec3::new(0.0, 1.0, 5.0),
///     glam::Vec3::ZERO,
///     glam::Vec3::Y,
///     Projection::Perspective {
///         fov_y_rad: 1.0,
///         near: 0.1,
///         far: f32::INFINITY,
///         depth: DepthMode::ReversedInfinite,
///     },
/// );
/// let mut renderer = AoRenderer::new(&gpu, &RendererDesc {
///     width,
///     height,
///     settings: AoSettings::new(AoMethod::Gtao, Preset::Low, 0.5),
///     depth_format: vk::Format::D32_SFLOAT,
///     normals: None,
///     output_format: vk::Format::R32_SFLOAT,
///     output_mode: OutputMode::Store,
/// })?;
/// let cleared = ExternalState::new(
///     vk::ImageLayout::TRANSFER_DST_OPTIMAL,
///     vk::PipelineStageFlags2::CLEAR,
///     vk::AccessFlags2::TRANSFER_WRITE,
/// );
/// let sampled_by_engine = ExternalState::new(
///     vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
///     vk::PipelineStageFlags2::FRAGMENT_SHADER,
///     vk::AccessFlags2::SHADER_SAMPLED_READ,
/// );
/// let mut recorded = Ok(());
/// gpu.submit_once(|rec| {
///     // The "engine's depth pass": nothing drawn, reversed depth cleared to 0 (sky).
///     rec.clear_depth(&depth, 0.0);
///     let frame = FrameInputs {
///         camera: &camera,
///         depth: EngineImage { image: &depth, before: cleared, after: cleared },
///         normals: None,
///         output: EngineImage {
///             image: &output,
///             before: ExternalState::UNDEFINED,
///             after: sampled_by_engine,
///         },
///     };
///     recorded = renderer.record_with(rec, &frame);
///     Ok(())
/// })?;
/// recorded?;
/// // Sky everywhere: k_A = 1.
/// assert!(gpu.read_image_f32(&output, 0)?.iter().all(|&k| k == 1.0));
/// # Ok(())
/// # }
/// ```
pub struct AoRenderer {
    gpu: Gpu,
    desc: RendererDesc,
    import: DepthImport,
    ao: AoPass,
    output: AoOutputPass,
    gbuffer: LayeredGBuffer,
    targets: AoTargets,
}

impl AoRenderer {
    /// Creates the pipelines and the persistent resources. Refuses invalid settings
    /// ([`EngineError::Ao`]), a depth, normal or output format the crate does not accept or the
    /// device cannot use that way ([`VkError::UnsupportedFormat`]), and a zero size.
    pub fn new(gpu: &Gpu, desc: &RendererDesc) -> Result<Self, EngineError> {
        desc.settings.validate()?;
        check_depth_format(gpu, desc.depth_format)?;
        if let Some(n) = &desc.normals {
            n.check()?;
            check_sampled(gpu, "engine normals", n.format)?;
        }
        let output = AoOutputPass::new(gpu, desc.output_format, desc.output_mode)?;
        let (gbuffer, targets) = frame_resources(gpu, desc)?;
        Ok(Self {
            gpu: gpu.clone(),
            desc: *desc,
            import: DepthImport::new(gpu)?,
            ao: AoPass::new(gpu)?,
            output,
            gbuffer,
            targets,
        })
    }

    /// What the renderer is made for now (after resizes and reconfigurations).
    pub fn desc(&self) -> &RendererDesc {
        &self.desc
    }

    /// The crate's R32F k_A image of the last recorded frame (row 0 at the top). It is left in
    /// `SHADER_READ_ONLY_OPTIMAL`, last read by `FRAGMENT_SHADER`; engines that sample it
    /// themselves declare that use with [`Recorder::declare`].
    pub fn ao_image(&self) -> &Image {
        &self.targets.image
    }

    /// Layer 0 as imported (R32F linear view depth, RG16F octahedral normals).
    pub fn gbuffer(&self) -> &LayeredGBuffer {
        &self.gbuffer
    }

    /// Device memory held by the renderer's persistent images and buffers.
    pub fn bytes(&self) -> u64 {
        self.gbuffer.bytes() + self.targets.image.size_bytes()
    }

    /// Records one frame into the engine's command buffer `cmd`.
    ///
    /// # Safety
    /// As for [`Recorder::external`]: `cmd` is a primary command buffer of the renderer's
    /// device in the recording state, outside any rendering; every image in `frame` and the
    /// renderer stay alive until the GPU has executed `cmd`.
    pub unsafe fn record(
        &mut self,
        cmd: vk::CommandBuffer,
        frame: &FrameInputs<'_>,
    ) -> Result<(), EngineError> {
        let gpu = self.gpu.clone();
        // SAFETY: forwarded to the caller (see above).
        let mut rec = unsafe { Recorder::external(&gpu, cmd) };
        self.record_with(&mut rec, frame)
    }

    /// As [`AoRenderer::record`], into a [`Recorder`] (for example one of
    /// [`Gpu::submit_once`]). Every check is made before the first command is recorded, so a
    /// refusal leaves the command buffer untouched.
    pub fn record_with(
        &mut self,
        rec: &mut Recorder<'_>,
        frame: &FrameInputs<'_>,
    ) -> Result<(), EngineError> {
        self.check_frame(frame)?;
        for input in [Some(&frame.depth), frame.normals.as_ref(), Some(&frame.output)]
            .into_iter()
            .flatten()
        {
            input.image.set_external_state(input.before);
        }
        let normals = match (frame.normals, &self.desc.normals) {
            (Some(image), Some(desc)) => Some((image.image, desc)),
            _ => None,
        };
        self.import.record(
            rec,
            frame.camera,
            frame.depth.image,
            normals,
            &self.gbuffer.layers[0],
        )?;
        self.ao.record(
            rec,
            &self.gbuffer,
            frame.camera,
            &self.desc.settings,
            1,
            &self.targets,
        )?;
        self.output.record(rec, &self.targets.image, frame.output.image)?;
        for input in [Some(&frame.depth), frame.normals.as_ref(), Some(&frame.output)]
            .into_iter()
            .flatten()
        {
            rec.release(input.image, input.after);
        }
        Ok(())
    }

    /// Records AO of a G-buffer the engine path made itself (e.g. the crate's depth peeling
    /// over the engine's geometry, all its layers used) into the output, with the same output
    /// rules as [`AoRenderer::record_with`]. The G-buffer must have the renderer's size.
    pub fn record_gbuffer(
        &mut self,
        rec: &mut Recorder<'_>,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        output: &EngineImage<'_>,
    ) -> Result<(), EngineError> {
        self.check_size("G-buffer", gbuffer.width, gbuffer.height)?;
        self.check_output(output)?;
        output.image.set_external_state(output.before);
        self.ao.record(
            rec,
            gbuffer,
            camera,
            &self.desc.settings,
            crate::peel::MAX_LAYERS,
            &self.targets,
        )?;
        self.output.record(rec, &self.targets.image, output.image)?;
        rec.release(output.image, output.after);
        Ok(())
    }

    /// New size: the persistent images are replaced (the old ones freed first, so the peak is
    /// one set). The GPU must be done with the frames that used the old ones.
    pub fn resize(&mut self, width: u32, height: u32) -> Result<(), EngineError> {
        let desc = RendererDesc {
            width,
            height,
            ..self.desc
        };
        self.replace_resources(desc)
    }

    /// New settings (method, preset, radius, blur, ...). Resources are replaced only when the
    /// blur is switched on or off; invalid settings are refused and the old ones kept.
    pub fn reconfigure(&mut self, settings: &AoSettings) -> Result<(), EngineError> {
        settings.validate()?;
        let blur_changed = settings.blur.is_some() != self.desc.settings.blur.is_some();
        let desc = RendererDesc {
            settings: *settings,
            ..self.desc
        };
        if blur_changed {
            self.replace_resources(desc)
        } else {
            self.desc = desc;
            Ok(())
        }
    }

    fn replace_resources(&mut self, desc: RendererDesc) -> Result<(), EngineError> {
        if desc.width == 0 || desc.height == 0 {
            return Err(EngineError::InvalidInput(format!(
                "size {}x{} px has a zero dimension",
                desc.width, desc.height
            )));
        }
        // Tiny placeholders hold the slots while the old images are freed.
        let (small_gbuffer, small_targets) = frame_resources(
            &self.gpu,
            &RendererDesc {
                width: 1,
                height: 1,
                ..desc
            },
        )?;
        drop(std::mem::replace(&mut self.gbuffer, small_gbuffer));
        drop(std::mem::replace(&mut self.targets, small_targets));
        let (gbuffer, targets) = frame_resources(&self.gpu, &desc)?;
        self.gbuffer = gbuffer;
        self.targets = targets;
        self.desc = desc;
        Ok(())
    }

    fn check_frame(&self, frame: &FrameInputs<'_>) -> Result<(), EngineError> {
        for (name, input) in [("depth", Some(&frame.depth)), ("normals", frame.normals.as_ref())] {
            if let Some(input) = input {
                check_layouts(name, input)?;
            }
        }
        let depth = frame.depth.image;
        check_input(
            depth,
            "depth",
            self.desc.depth_format,
            vk::ImageUsageFlags::SAMPLED,
        )?;
        self.check_size("depth", depth.width, depth.height)?;
        if frame.depth.before.layout == vk::ImageLayout::UNDEFINED {
            return Err(EngineError::InvalidInput(
                "depth: before-layout UNDEFINED would discard the depth the AO is computed from".into(),
            ));
        }
        match (&frame.normals, &self.desc.normals) {
            (Some(n), Some(desc)) => {
                check_input(n.image, "normals", desc.format, vk::ImageUsageFlags::SAMPLED)?;
                self.check_size("normals", n.image.width, n.image.height)?;
                if n.before.layout == vk::ImageLayout::UNDEFINED {
                    return Err(EngineError::InvalidInput(
                        "normals: before-layout UNDEFINED would discard them".into(),
                    ));
                }
            }
            (None, None) => {}
            (Some(_), None) => {
                return Err(EngineError::InvalidInput(
                    "normals given, but the renderer was made to reconstruct them".into(),
                ))
            }
            (None, Some(_)) => {
                return Err(EngineError::InvalidInput(
                    "the renderer was made for engine normals, none given".into(),
                ))
            }
        }
        self.check_output(&frame.output)
    }

    fn check_output(&self, output: &EngineImage<'_>) -> Result<(), EngineError> {
        check_output(
            (self.desc.width, self.desc.height),
            self.desc.output_format,
            self.desc.output_mode,
            output,
        )
    }

    fn check_size(&self, image: &'static str, width: u32, height: u32) -> Result<(), EngineError> {
        if (width, height) != (self.desc.width, self.desc.height) {
            return Err(EngineError::SizeMismatch {
                image,
                expected_px: (self.desc.width, self.desc.height),
                found_px: (width, height),
            });
        }
        Ok(())
    }
}

/// The output rules both renderers share: layouts its usage allows, the renderer's format,
/// `COLOR_ATTACHMENT` usage, the renderer's size, and contents to read in Multiply mode.
pub(super) fn check_output(
    size_px: (u32, u32),
    format: vk::Format,
    mode: OutputMode,
    output: &EngineImage<'_>,
) -> Result<(), EngineError> {
    check_layouts("output", output)?;
    let image = output.image;
    check_input(image, "output", format, vk::ImageUsageFlags::COLOR_ATTACHMENT)?;
    if (image.width, image.height) != size_px {
        return Err(EngineError::SizeMismatch {
            image: "output",
            expected_px: size_px,
            found_px: (image.width, image.height),
        });
    }
    if mode == OutputMode::Multiply && output.before.layout == vk::ImageLayout::UNDEFINED {
        return Err(EngineError::InvalidInput(
            "output: Multiply reads the target, its before-layout cannot be UNDEFINED".into(),
        ));
    }
    Ok(())
}

fn check_input(
    image: &Image,
    name: &'static str,
    format: vk::Format,
    usage: vk::ImageUsageFlags,
) -> Result<(), EngineError> {
    if image.format != format {
        return Err(EngineError::FormatMismatch {
            image: name,
            expected: format,
            found: image.format,
        });
    }
    if !image.usage.contains(usage) {
        return Err(VkError::MissingUsage {
            image: name.to_string(),
            needed: usage,
            has: image.usage,
        }
        .into());
    }
    if image.layers != 1 {
        return Err(EngineError::InvalidInput(format!(
            "{name}: {} array layers, one expected",
            image.layers
        )));
    }
    Ok(())
}

/// Refuses a `before` or `after` layout the image's usage does not allow (a transition to it
/// would be invalid Vulkan), e.g. SHADER_READ_ONLY_OPTIMAL without SAMPLED.
fn check_layouts(name: &'static str, input: &EngineImage<'_>) -> Result<(), EngineError> {
    use vk::ImageLayout as L;
    use vk::ImageUsageFlags as U;
    for layout in [input.before.layout, input.after.layout] {
        let needed = match layout {
            L::SHADER_READ_ONLY_OPTIMAL => U::SAMPLED,
            L::COLOR_ATTACHMENT_OPTIMAL => U::COLOR_ATTACHMENT,
            L::DEPTH_ATTACHMENT_OPTIMAL
            | L::DEPTH_STENCIL_ATTACHMENT_OPTIMAL
            | L::DEPTH_READ_ONLY_OPTIMAL
            | L::DEPTH_STENCIL_READ_ONLY_OPTIMAL => U::DEPTH_STENCIL_ATTACHMENT,
            L::TRANSFER_SRC_OPTIMAL => U::TRANSFER_SRC,
            L::TRANSFER_DST_OPTIMAL => U::TRANSFER_DST,
            _ => U::empty(),
        };
        // SHADER_READ_ONLY also admits input attachments.
        let input_attachment =
            layout == L::SHADER_READ_ONLY_OPTIMAL && input.image.usage.contains(U::INPUT_ATTACHMENT);
        if !input.image.usage.contains(needed) && !input_attachment {
            return Err(VkError::MissingUsage {
                image: format!("{name} (for layout {layout:?})"),
                needed,
                has: input.image.usage,
            }
            .into());
        }
    }
    Ok(())
}

fn check_depth_format(gpu: &Gpu, format: vk::Format) -> Result<(), EngineError> {
    if !DEPTH_FORMATS.contains(&format) {
        return Err(VkError::UnsupportedFormat {
            image: "engine depth".into(),
            format,
            reason: format!("is not one of {DEPTH_FORMATS:?}"),
        }
        .into());
    }
    check_sampled(gpu, "engine depth", format)
}

fn check_sampled(gpu: &Gpu, name: &str, format: vk::Format) -> Result<(), EngineError> {
    if !format_features(gpu, format).contains(vk::FormatFeatureFlags::SAMPLED_IMAGE) {
        return Err(VkError::UnsupportedFormat {
            image: name.into(),
            format,
            reason: "cannot be sampled on this device".into(),
        }
        .into());
    }
    Ok(())
}

/// The layer-0 G-buffer the import writes and the AO targets, for `desc`'s size.
fn frame_resources(gpu: &Gpu, desc: &RendererDesc) -> Result<(LayeredGBuffer, AoTargets), EngineError> {
    if desc.width == 0 || desc.height == 0 {
        return Err(EngineError::InvalidInput(format!(
            "size {}x{} px has a zero dimension",
            desc.width, desc.height
        )));
    }
    // Written by the import, read by the kernels and the blur, read back by tests.
    let usage =
        vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_SRC;
    let image = |format, name: &str| {
        Image::new(
            gpu,
            &ImageDesc {
                format,
                width: desc.width,
                height: desc.height,
                layers: 1,
                usage,
            },
            name,
        )
    };
    let layer = Layer {
        depth: image(DEPTH_FORMAT, "imported depth")?,
        normal: Some(image(NORMAL_FORMAT, "imported normal")?),
    };
    let gbuffer = LayeredGBuffer {
        width: desc.width,
        height: desc.height,
        layers: vec![layer],
        coverage_px: Vec::new(),
        gbuffer_ms: 0.0,
    };
    let targets = AoTargets::new(gpu, desc.width, desc.height, desc.settings.blur.is_some())?;
    Ok((gbuffer, targets))
}
