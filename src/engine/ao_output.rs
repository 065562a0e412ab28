//! The output pass: k_A from the crate's R32F AO image into an engine's colour target, stored
//! or multiplied in; shaders `ao_output.vert` / `ao_output.frag`.
//!
//! A fullscreen draw rather than a compute store: colour attachments take any colour format
//! without a shader format qualifier (lavapipe lacks `shaderStorageImageReadWithoutFormat`, and
//! a compute pass would need one shader per format), and multiplying is fixed-function
//! blending.

use crate::vk::ash::vk;
use crate::vk::{format_features, Blend, Bound, FullscreenPipeline, Gpu, Image, Recorder, VkError, VkResult};

/// The pass's shaders under `shaders-glsl/`.
pub const VERTEX_SHADER: &str = "ao_output.vert";
/// See [`VERTEX_SHADER`].
pub const FRAGMENT_SHADER: &str = "ao_output.frag";

/// Formats a [`OutputMode::Store`] target may have.
pub const STORE_FORMATS: [vk::Format; 3] = [
    vk::Format::R8_UNORM,
    vk::Format::R16_SFLOAT,
    vk::Format::R32_SFLOAT,
];

/// What happens to the engine's output image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum OutputMode {
    /// The image gets k_A (in the red channel; R8_UNORM, R16_SFLOAT or R32_SFLOAT).
    Store,
    /// The image's rgb is multiplied by k_A, alpha kept (any colour format with
    /// COLOR_ATTACHMENT_BLEND, e.g. an R8G8B8A8 or R16G16B16A16_SFLOAT lighting target).
    Multiply,
}

/// The output pipeline for one target format and mode.
pub struct AoOutputPass {
    pipeline: FullscreenPipeline,
    mode: OutputMode,
}

impl AoOutputPass {
    /// Refuses with [`VkError::UnsupportedFormat`] a format the mode does not accept or the
    /// device cannot render (and, for Multiply, blend) into.
    pub fn new(gpu: &Gpu, format: vk::Format, mode: OutputMode) -> VkResult<Self> {
        check_format(gpu, format, mode)?;
        let blend = match mode {
            OutputMode::Store => Blend::Replace,
            OutputMode::Multiply => Blend::Multiply,
        };
        let pipeline = FullscreenPipeline::new(gpu, VERTEX_SHADER, FRAGMENT_SHADER, format, blend)?;
        Ok(Self { pipeline, mode })
    }

    /// Store or multiply.
    pub fn mode(&self) -> OutputMode {
        self.mode
    }

    /// The target format the pipeline was made for.
    pub fn format(&self) -> vk::Format {
        self.pipeline.format()
    }

    /// Records the draw of `ao` (R32F, SAMPLED) into `target` (same size, COLOR_ATTACHMENT).
    pub fn record(&self, rec: &mut Recorder<'_>, ao: &Image, target: &Image) -> VkResult<()> {
        if (ao.width, ao.height) != (target.width, target.height) {
            return Err(VkError::InvalidArgument(format!(
                "AO output: target {}x{}, AO {}x{}",
                target.width, target.height, ao.width, ao.height
            )));
        }
        let set = self.pipeline.descriptor_set(&[Bound::SampledImage(ao)])?;
        rec.draw_fullscreen(&self.pipeline, &set, target)
    }
}

fn check_format(gpu: &Gpu, format: vk::Format, mode: OutputMode) -> VkResult<()> {
    let unsupported = |reason: String| VkError::UnsupportedFormat {
        image: "AO output".into(),
        format,
        reason,
    };
    if mode == OutputMode::Store && !STORE_FORMATS.contains(&format) {
        return Err(unsupported(format!("is not one of {STORE_FORMATS:?}")));
    }
    let needed = match mode {
        OutputMode::Store => vk::FormatFeatureFlags::COLOR_ATTACHMENT,
        OutputMode::Multiply => {
            vk::FormatFeatureFlags::COLOR_ATTACHMENT | vk::FormatFeatureFlags::COLOR_ATTACHMENT_BLEND
        }
    };
    let have = format_features(gpu, format);
    if !have.contains(needed) {
        return Err(unsupported(format!("lacks {needed:?} on this device")));
    }
    Ok(())
}
