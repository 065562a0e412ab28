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
use crate::vk::{Access, BindingKind, Bound, ComputePipeline, Gpu, Image, Recorder, Use, VkResult};

pub const SHADER: &str = "blur.comp";

/// Largest accepted radius: the kernel makes 2 x (2r + 1) fetches of AO and depth per pixel,
/// and past 16 px an AO blur only smears contact shadows.
pub const MAX_RADIUS_PX: u32 = 16;

/// How the bilateral blur filters.
#[derive(Clone, Copy, Debug, PartialEq)]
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

/// Host mirror of the GLSL `BlurParams` push-constant block (std430); the layout test at the
/// end of this file compares it with the SPIR-V.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlurParams {
    pub size_px: [i32; 2],
    pub step_px: [i32; 2],
    pub radius_px: i32,
    pub use_normals: i32,
    pub perspective: i32,
    pub sharpness: f32,
    pub sigma_px: f32,
}

impl BlurParams {
    /// Byte offsets in declaration order.
    pub const OFFSETS: [(&'static str, u32); 7] = [
        ("size_px", 0),
        ("step_px", 8),
        ("radius_px", 16),
        ("use_normals", 20),
        ("perspective", 24),
        ("sharpness", 28),
        ("sigma_px", 32),
    ];
    pub const SIZE_BYTES: u32 = 36;

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(Self::SIZE_BYTES as usize);
        for v in self.size_px.iter().chain(&self.step_px) {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [self.radius_px, self.use_normals, self.perspective] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&self.sharpness.to_le_bytes());
        b.extend_from_slice(&self.sigma_px.to_le_bytes());
        b
    }
}

/// The blur pipeline, created once.
pub struct BlurPass {
    pipeline: ComputePipeline,
}

/// The images one blur reads and writes.
pub struct BlurTargets<'r> {
    /// Holds the unblurred AO on entry and the blurred AO afterwards (storage + sampled).
    pub ao: &'r Image,
    /// Same size and format as `ao`; its contents are undefined afterwards.
    pub scratch: &'r Image,
    /// Layer 0's depth (signed linear view depth, gbuffer.glsl).
    pub depth: &'r Image,
    /// Layer 0's normals when the G-buffer has them.
    pub normal: Option<&'r Image>,
}

impl BlurPass {
    pub fn new(gpu: &Gpu) -> Result<Self, AoError> {
        let bindings = [
            BindingKind::SampledImage,
            BindingKind::StorageImage,
            BindingKind::SampledImage,
            BindingKind::SampledImage,
        ];
        Ok(Self {
            pipeline: ComputePipeline::new(gpu, SHADER, &bindings, BlurParams::SIZE_BYTES)?,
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
        };
        let groups = [width.div_ceil(8), height.div_ceil(8), 1];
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
            rec.declare(&[
                Use::Image(src, Access::COMPUTE_SAMPLED_READ),
                Use::Image(dst, Access::COMPUTE_STORAGE_WRITE),
                Use::Image(targets.depth, Access::COMPUTE_SAMPLED_READ),
                Use::Image(normal, Access::COMPUTE_SAMPLED_READ),
            ]);
            rec.dispatch(&self.pipeline, &set, &params.to_bytes(), groups)?;
        }
        Ok(())
    }
}

/// The usage the scratch image needs (written as storage, read as sampled).
pub const SCRATCH_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::STORAGE.as_raw() | vk::ImageUsageFlags::SAMPLED.as_raw(),
);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vk::push_constant_members;

    #[test]
    fn blur_params_match_the_glsl_block() {
        let words = crate::shaders::by_name(SHADER).expect("compiled");
        let members = push_constant_members(words).expect("a push-constant block");
        let names: Vec<&str> = members.iter().map(|m| m.name.as_str()).collect();
        let offsets: Vec<u32> = members.iter().map(|m| m.offset_bytes).collect();
        let host_names: Vec<&str> = BlurParams::OFFSETS.iter().map(|(n, _)| *n).collect();
        let host_offsets: Vec<u32> = BlurParams::OFFSETS.iter().map(|(_, o)| *o).collect();
        // The kernel reads every member, so the optimiser keeps them all.
        if names.iter().all(|n| !n.is_empty()) {
            assert_eq!(names, host_names);
        }
        assert_eq!(offsets, host_offsets);
        let bytes = BlurParams {
            size_px: [1, 2],
            step_px: [1, 0],
            radius_px: 4,
            use_normals: 1,
            perspective: 1,
            sharpness: 50.0,
            sigma_px: 2.0,
        }
        .to_bytes();
        assert_eq!(bytes.len() as u32, BlurParams::SIZE_BYTES);
        // The last member sits at its offset.
        assert_eq!(&bytes[32..36], &2.0f32.to_le_bytes());
    }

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
