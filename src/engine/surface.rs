//! An engine's surface images for SSDO over its depth buffer: layer 0's albedo, and optionally
//! the direct light the engine computed for it (shadows, every light, textures), read by the
//! kernels for the bounce off each blocker and by the composition L_ssdo = rho / pi (E_sky +
//! E_bounce). Without the engine's direct light the crate computes the unshadowed sun of the
//! pipeline's lighting from the albedo and the normal.

use crate::vk::ash::vk;
use crate::vk::{format_features, Gpu, VkError, VkResult};

/// Formats the albedo and direct-light images may have: colour formats sampled as floats
/// (UNORM, sRGB, which the sampler turns linear, and float), rgb read, alpha ignored.
pub const SURFACE_FORMATS: [vk::Format; 10] = [
    vk::Format::R8G8B8A8_UNORM,
    vk::Format::R8G8B8A8_SRGB,
    vk::Format::B8G8R8A8_UNORM,
    vk::Format::B8G8R8A8_SRGB,
    vk::Format::A2B10G10R10_UNORM_PACK32,
    vk::Format::B10G11R11_UFLOAT_PACK32,
    vk::Format::E5B9G9R9_UFLOAT_PACK32,
    vk::Format::R16G16B16A16_UNORM,
    vk::Format::R16G16B16A16_SFLOAT,
    vk::Format::R32G32B32A32_SFLOAT,
];

/// The engine's surface images of a depth input, for SSDO.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct SurfaceDesc {
    /// Linear albedo rho in rgb (an sRGB format is linearised by the sampler).
    #[cfg_attr(feature = "serde", serde(serialize_with = "crate::vk::names::format"))]
    pub albedo: vk::Format,
    /// The engine's direct light leaving each pixel's surface (linear radiance, rgb): the
    /// light its blockers bounce. `None`: the crate's unshadowed sun, rho / pi E_sun max(0, n.l).
    #[cfg_attr(
        feature = "serde",
        serde(serialize_with = "crate::vk::names::optional_format")
    )]
    pub direct_light: Option<vk::Format>,
}

impl SurfaceDesc {
    /// Albedo of `format`, direct light computed by the crate.
    pub fn albedo(format: vk::Format) -> Self {
        Self {
            albedo: format,
            direct_light: None,
        }
    }

    /// Refuses a format outside [`SURFACE_FORMATS`] or one the device cannot sample.
    pub fn check(&self, gpu: &Gpu) -> VkResult<()> {
        check_format(gpu, "engine albedo", self.albedo)?;
        match self.direct_light {
            Some(f) => check_format(gpu, "engine direct light", f),
            None => Ok(()),
        }
    }
}

fn check_format(gpu: &Gpu, image: &str, format: vk::Format) -> VkResult<()> {
    let unsupported = |reason: String| VkError::UnsupportedFormat {
        image: image.into(),
        format,
        reason,
    };
    if !SURFACE_FORMATS.contains(&format) {
        return Err(unsupported(format!("is not one of {SURFACE_FORMATS:?}")));
    }
    if !format_features(gpu, format).contains(vk::FormatFeatureFlags::SAMPLED_IMAGE) {
        return Err(unsupported("cannot be sampled on this device".into()));
    }
    Ok(())
}
