//! The directional output passes: bent normals or SSDO radiance from the crate's RGBA16F
//! images into an engine's colour targets, stored, or (SSDO) added to a lighting target;
//! shaders `ao_output.vert` / `directional_output.frag`. A fullscreen draw for the AO output
//! pass's reasons: any colour-attachment format, and adding is fixed-function blending.

use crate::vk::ash::vk;
use crate::vk::{format_features, Blend, Bound, FullscreenPipeline, Gpu, Image, Recorder, VkError, VkResult};

/// The pass's fragment shader under `shaders-glsl/` (the vertex shader is the AO output's).
pub const FRAGMENT_SHADER: &str = "directional_output.frag";

/// Formats bent normals may be stored into: signed, so negative components survive.
pub const BENT_NORMAL_FORMATS: [vk::Format; 4] = [
    vk::Format::R16G16B16A16_SFLOAT,
    vk::Format::R32G32B32A32_SFLOAT,
    vk::Format::R16G16B16A16_SNORM,
    vk::Format::R8G8B8A8_SNORM,
];

/// Formats SSDO radiance may be stored into: float, so radiance above 1 is kept (added into,
/// any blendable colour format will do).
pub const RADIANCE_STORE_FORMATS: [vk::Format; 3] = [
    vk::Format::R16G16B16A16_SFLOAT,
    vk::Format::R32G32B32A32_SFLOAT,
    vk::Format::B10G11R11_UFLOAT_PACK32,
];

/// Which directional output a pass writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum DirectionalOutput {
    /// xyz the view-space bent normal, w its strength (2/3 open, 0 fully occluded); sky 0.
    BentNormals,
    /// rgb the indirect radiance L_ssdo; alpha 1 on surfaces, 0 on sky (Store).
    Ssdo,
}

impl DirectionalOutput {
    pub fn name(self) -> &'static str {
        match self {
            DirectionalOutput::BentNormals => "bent normal output",
            DirectionalOutput::Ssdo => "ssdo output",
        }
    }
}

/// What happens to the engine's image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum DirectionalMode {
    /// The image gets the output's four channels.
    Store,
    /// The output's rgb is added to the image's, alpha kept: SSDO into the engine's lit
    /// image, whose direct light it completes (SSDO only).
    Add,
}

/// An engine image a directional output goes into.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct DirectionalOutputDesc {
    #[cfg_attr(feature = "serde", serde(serialize_with = "crate::vk::names::format"))]
    pub format: vk::Format,
    pub mode: DirectionalMode,
}

impl DirectionalOutputDesc {
    /// Stored into an image of `format`.
    pub fn store(format: vk::Format) -> Self {
        Self {
            format,
            mode: DirectionalMode::Store,
        }
    }

    /// Added into an image of `format`.
    pub fn add(format: vk::Format) -> Self {
        Self {
            format,
            mode: DirectionalMode::Add,
        }
    }
}

/// The output pipeline of one output, target format and mode.
pub struct DirectionalOutputPass {
    pipeline: FullscreenPipeline,
    output: DirectionalOutput,
    desc: DirectionalOutputDesc,
}

impl DirectionalOutputPass {
    /// Refuses with [`VkError::UnsupportedFormat`] a format or mode the output does not accept
    /// or the device cannot render (and, for Add, blend) into.
    pub fn new(gpu: &Gpu, output: DirectionalOutput, desc: DirectionalOutputDesc) -> VkResult<Self> {
        check(gpu, output, desc)?;
        let blend = match desc.mode {
            DirectionalMode::Store => Blend::Replace,
            DirectionalMode::Add => Blend::Add,
        };
        let pipeline = FullscreenPipeline::new(
            gpu,
            super::ao_output::VERTEX_SHADER,
            FRAGMENT_SHADER,
            desc.format,
            blend,
        )?;
        Ok(Self {
            pipeline,
            output,
            desc,
        })
    }

    /// The output, format and mode the pipeline was made for.
    pub fn made_for(&self) -> (DirectionalOutput, DirectionalOutputDesc) {
        (self.output, self.desc)
    }

    /// Records the draw of `source` (RGBA16F, SAMPLED) into `target` (same size,
    /// COLOR_ATTACHMENT).
    pub fn record(&self, rec: &mut Recorder<'_>, source: &Image, target: &Image) -> VkResult<()> {
        if (source.width, source.height) != (target.width, target.height) {
            return Err(VkError::InvalidArgument(format!(
                "{}: target {}x{}, source {}x{}",
                self.output.name(),
                target.width,
                target.height,
                source.width,
                source.height
            )));
        }
        let set = self.pipeline.descriptor_set(&[Bound::SampledImage(source)])?;
        rec.draw_fullscreen(&self.pipeline, &set, target)
    }
}

fn check(gpu: &Gpu, output: DirectionalOutput, desc: DirectionalOutputDesc) -> VkResult<()> {
    let unsupported = |reason: String| VkError::UnsupportedFormat {
        image: output.name().into(),
        format: desc.format,
        reason,
    };
    let allowed: &[vk::Format] = match (output, desc.mode) {
        (DirectionalOutput::BentNormals, DirectionalMode::Add) => {
            return Err(unsupported("bent normals are stored, not added".into()))
        }
        (DirectionalOutput::BentNormals, DirectionalMode::Store) => &BENT_NORMAL_FORMATS,
        (DirectionalOutput::Ssdo, DirectionalMode::Store) => &RADIANCE_STORE_FORMATS,
        (DirectionalOutput::Ssdo, DirectionalMode::Add) => &[],
    };
    if !allowed.is_empty() && !allowed.contains(&desc.format) {
        return Err(unsupported(format!("is not one of {allowed:?}")));
    }
    let needed = match desc.mode {
        DirectionalMode::Store => vk::FormatFeatureFlags::COLOR_ATTACHMENT,
        DirectionalMode::Add => {
            vk::FormatFeatureFlags::COLOR_ATTACHMENT | vk::FormatFeatureFlags::COLOR_ATTACHMENT_BLEND
        }
    };
    let have = format_features(gpu, desc.format);
    if !have.contains(needed) {
        return Err(unsupported(format!("lacks {needed:?} on this device")));
    }
    Ok(())
}
