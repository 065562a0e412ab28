//! `blur` (shaders-glsl/blur.comp): the separable, depth- and normal-aware bilateral blur that
//! finishes an AO image (DESIGN.md §5).
//!
//! A horizontal pass writes into a scratch R32F image, a vertical pass writes back into the AO
//! image, so the caller's image holds the result and one extra image exists only while a blur
//! is configured. Weights (see the shader's header for the formulas): a spatial Gaussian, the
//! relative difference between a neighbour's view depth and the depth the centre's surface
//! would have there (so a depth edge gets weight ~0 and a tilted plane does not count as one),
//! and, where the G-buffer has normals, their agreement. Sky pixels stay 1 and never
//! contribute. Without normals (Crytek SSAO peels none) the depth term alone keeps edges.

use super::AoError;
use crate::camera::{Camera, Projection};
use crate::vk::ash::vk;
use crate::vk::{Bound, ComputePipeline, Gpu, Image, Recorder, VkResult};

pub const SHADER: &str = "blur.comp";

/// Largest accepted radius: the kernel makes 2 x (2r + 1) fetches of AO and depth per pixel,
/// and past 16 px an AO blur only smears contact shadows.
pub const MAX_RADIUS_PX: u32 = 16;

/// How the bilateral blur filters.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct BlurSettings {
    /// Half width of the filter window in pixels, 1..=[`MAX_RADIUS_PX`]; each pass reads
    /// 2 r + 1 pixels. The spatial Gaussian has sigma = r / 2, so the window's ends keep
    /// exp(-2) = 0.14 of the centre's weight.
    pub radius_px: u32,
    /// Depth-edge sharpness, > 0: a neighbour whose depth differs by a fraction `rel` of the
    /// centre's depth from the centre's surface is weighted by exp(-(sharpness * rel)^2).
    pub sharpness: f32,
}

impl Default for BlurSettings {
    fn default() -> Self {
        Self {
            // 4 px: the window (9 taps per axis) spans two periods of the 4 x 4 noise tile the
            // kernels rotate their samples with, so the tile pattern averages out, while contact
            // shadows a few pixels wide survive.
            radius_px: 4,
            // 50: a 2% depth difference keeps exp(-1) = 0.37 of the weight (curvature and
            // interpolation noise on one surface), 5% (the metrics' depth-edge threshold) keeps
            // exp(-6.25) = 0.002, so nothing is blurred across an edge.
            sharpness: 50.0,
        }
    }
}

impl BlurSettings {
    pub fn validate(&self) -> Result<(), AoError> {
        if !(1..=MAX_RADIUS_PX).contains(&self.radius_px) {
            return Err(AoError::InvalidSettings(format!(
                "blur radius {} px outside 1..={MAX_RADIUS_PX}",
                self.radius_px
            )));
        }
        // 0 would average across every edge; infinity would make every weight but the centre's 0
        // (and 0 x inf a NaN in the shader).
        if !(self.sharpness > 0.0 && self.sharpness.is_finite()) {
            return Err(AoError::InvalidSettings(format!(
                "blur sharpness {} must be finite and > 0",
                self.sharpness
            )));
        }
        Ok(())
    }

    /// Sigma of the spatial Gaussian in pixels.
    pub fn sigma_px(&self) -> f32 {
        0.5 * self.radius_px as f32
    }
}

crate::vk::gpu_block! {
    /// Host mirror of the GLSL `BlurParams` push-constant block (std430).
    pub struct BlurParams {
        pub size_px: [i32; 2],
        pub step_px: [i32; 2],
        pub radius_px: i32,
        pub use_normals: i32,
        pub perspective: i32,
        pub sharpness: f32,
        pub sigma_px: f32,
        pub _pad: i32,
        /// The image's place in the G-buffer (its guard band): layer-0 texel = pixel + origin.
        pub gbuffer_origin_px: [i32; 2],
    }
}

/// The blur pipeline, created once.
pub struct BlurPass {
    pipeline: ComputePipeline<BlurParams>,
}

/// The images one blur reads and writes.
pub struct BlurTargets<'r> {
    /// Holds the unblurred AO on entry and the blurred AO afterwards (storage + sampled).
    pub ao: &'r Image,
    /// Same size and format as `ao`; its contents are undefined afterwards.
    pub scratch: &'r Image,
    /// The G-buffer's texels beyond the image on each side.
    pub guard_px: u32,
    /// Layer 0's depth (signed linear view depth, gbuffer.glsl).
    pub depth: &'r Image,
    /// Layer 0's normals when the G-buffer has them.
    pub normal: Option<&'r Image>,
}

impl BlurPass {
    pub fn new(gpu: &Gpu) -> Result<Self, AoError> {
        Ok(Self {
            pipeline: ComputePipeline::new(gpu, SHADER)?,
        })
    }

    /// Records the horizontal and the vertical pass.
    pub fn record(
        &self,
        rec: &mut Recorder<'_>,
        targets: &BlurTargets<'_>,
        camera: &Camera,
        settings: &BlurSettings,
    ) -> VkResult<()> {
        let (width, height) = (targets.ao.width, targets.ao.height);
        // Without normals the slot gets the depth image, which the shader then never reads
        // (use_normals = 0); any sampled image satisfies the layout.
        let normal = targets.normal.unwrap_or(targets.depth);
        let mut params = BlurParams {
            size_px: [width as i32, height as i32],
            step_px: [1, 0],
            radius_px: settings.radius_px as i32,
            use_normals: targets.normal.is_some() as i32,
            perspective: matches!(camera.projection, Projection::Perspective { .. }) as i32,
            sharpness: settings.sharpness,
            sigma_px: settings.sigma_px(),
            _pad: 0,
            gbuffer_origin_px: [targets.guard_px as i32; 2],
        };
        // (source, destination, step): ao -> scratch along x, scratch -> ao along y.
        for (src, dst, step) in [
            (targets.ao, targets.scratch, [1, 0]),
            (targets.scratch, targets.ao, [0, 1]),
        ] {
            params.step_px = step;
            let set = self.pipeline.descriptor_set(&[
                Bound::SampledImage(src),
                Bound::StorageImage(dst),
                Bound::SampledImage(targets.depth),
                Bound::SampledImage(normal),
            ])?;
            rec.dispatch(&self.pipeline, &set, &params, [width, height])?;
        }
        Ok(())
    }
}

/// The usage the scratch image needs (written as storage, read as sampled).
pub const SCRATCH_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::STORAGE.as_raw() | vk::ImageUsageFlags::SAMPLED.as_raw(),
);

/// The block's place in its shader, for the crate's block test.
#[cfg(test)]
pub(crate) const BLOCKS: &[crate::vk::BlockEntry] =
    &[crate::vk::BlockEntry::push::<BlurParams>("BlurParams", &[SHADER])];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_are_validated() {
        assert!(BlurSettings::default().validate().is_ok());
        for bad in [
            BlurSettings {
                radius_px: 0,
                ..Default::default()
            },
            BlurSettings {
                radius_px: MAX_RADIUS_PX + 1,
                ..Default::default()
            },
            BlurSettings {
                sharpness: 0.0,
                ..Default::default()
            },
            BlurSettings {
                sharpness: f32::NAN,
                ..Default::default()
            },
            BlurSettings {
                sharpness: f32::INFINITY,
                ..Default::default()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
