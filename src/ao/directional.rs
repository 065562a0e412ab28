//! Bent normals and screen-space directional occlusion (SSDO) from the AO kernels' own
//! visibility (shaders-glsl/include/directional.glsl).
//!
//! For a receiver x with camera-facing normal n, radius R and visibility v_R:
//!
//! - bent normal `b = normalize(Integral v_R w cos(theta) dw)`, `b = n` where every direction is
//!   blocked;
//! - `L_ssdo = rho_x / pi (E_sky + E_bounce)`, the indirect light only, with
//!   `E_sky = Integral v_R L_sky(w) cos(theta) dw` and
//!   `E_bounce = Integral (1 - v_R) L_direct(h(x, w)) cos(theta) dw`, h the surface that blocks
//!   w ([`Lighting`] defines `L_sky` and `L_direct`).
//!
//! `gtao` and `hbao` integrate the free runs of each slice's sector bitmask in closed form
//! (the k_A integral with `w` in the integrand, and the sky gradient clipped to the directions
//! above the horizon); each band of blocked sectors adds the direct light of the face it
//! meets first times the measure of the sectors it is the first to block. `ssao-normal` sums
//! its rays. `ssao` reads no normals and gives neither.
//!
//! The kernels' variants with these outputs are `<kernel>_bent.comp` (bent normals) and
//! `<kernel>_ssdo.comp` (SSDO and, where asked, bent normals); the plain kernel is unchanged.

use crate::camera::Camera;
use crate::lighting::Lighting;
use crate::peel::MAX_LAYERS;
use crate::vk::ash::vk;
use crate::vk::{Bound, Image};
use glam::Vec3;

/// The format of every directional image: bent normals (xyz the view-space unit vector, w the
/// length of `Integral v_R w cos dw / pi`), SSDO radiance and direct light (rgb, w 1 on
/// surfaces). A storage format every Vulkan device supports (RG16F octahedral would need
/// `shaderStorageImageExtendedFormats`); half floats hold a unit vector to about 0.03 degrees
/// and radiance to 11 bits of mantissa, far below the errors measured; the vector can be
/// filtered linearly, which an octahedral encoding cannot across its fold.
pub const DIRECTIONAL_FORMAT: vk::Format = vk::Format::R16G16B16A16_SFLOAT;

/// The per-layer albedo the peel writes when SSDO is asked for: linear RGB, alpha 1 on
/// surfaces. 8 bits per channel quantise an albedo by at most 1/510, a radiance error below
/// 0.2% of the open sky's.
pub const ALBEDO_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;

/// Usage of the directional images: written by a kernel or the upsample, read by the
/// upsample and by readback, cleared where tile lists leave sky tiles undispatched.
pub const DIRECTIONAL_USAGE: vk::ImageUsageFlags = crate::ao::OUTPUT_USAGE;

/// Which variant of a kernel runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Variant {
    /// k_A only: the method's plain kernel.
    Ao,
    /// k_A and bent normals.
    BentNormals,
    /// k_A, SSDO (irradiances or radiance and direct light) and, where asked, bent normals.
    Ssdo,
}

crate::vk::gpu_block! {
    /// Host mirror of `DirectionalParams` (the push constants of the `_ssdo` kernels).
    pub struct DirectionalPush {
        pub up_view: [f32; 4],
        pub sun_view: [f32; 4],
        pub sun_irradiance: [f32; 4],
        pub sky_horizon: [f32; 4],
        pub sky_zenith: [f32; 4],
        /// write bent normals, compose radiance (else irradiances), layer 0's direct light
        /// from an image, surface texels per G-buffer texel.
        pub flags: [i32; 4],
        pub surface_size_px: [i32; 2],
        pub reserved: [i32; 2],
    }
}

/// World up (+Y) and the sun's direction in `camera`'s view space, unit length.
pub fn view_space_lighting(camera: &Camera, lighting: &Lighting) -> (Vec3, Vec3) {
    let view = camera.view_from_world;
    let up = view.transform_vector3(Vec3::Y).normalize_or(Vec3::Y);
    let sun = view.transform_vector3(lighting.sun_unit()).normalize_or(Vec3::Y);
    (up, sun)
}

impl DirectionalPush {
    /// The block for a frame seen by `camera` under `lighting`; the flags are set by the
    /// caller.
    pub fn new(camera: &Camera, lighting: &Lighting) -> Self {
        let (up, sun) = view_space_lighting(camera, lighting);
        let v4 = |v: Vec3| [v.x, v.y, v.z, 0.0];
        Self {
            up_view: v4(up),
            sun_view: v4(sun),
            sun_irradiance: v4(lighting.sun_irradiance),
            sky_horizon: v4(lighting.sky_horizon_radiance),
            sky_zenith: v4(lighting.sky_zenith_radiance),
            flags: [1, 1, 0, 1],
            surface_size_px: [1, 1],
            reserved: [0; 2],
        }
    }
}

/// What SSDO reads and writes besides the AO term's own targets.
#[derive(Clone)]
pub struct SsdoTargets<'a> {
    /// Radiance `L_ssdo` (compose) or `E_sky` (irradiance mode).
    pub ssdo: &'a Image,
    /// Layer 0's direct light (compose) or `E_bounce` (irradiance mode).
    pub aux: &'a Image,
    /// Every layer's normal and albedo, [`MAX_LAYERS`] slots (those past the layers repeat
    /// layer 0's), at the kernel's resolution or twice it (`surface_scale`).
    pub normals: Vec<&'a Image>,
    pub albedo: Vec<&'a Image>,
    /// An engine's direct light of layer 0, or any sampled image when the kernel computes it.
    pub direct0: &'a Image,
}

/// A term's directional outputs: the variant's bindings and push constants.
#[derive(Clone)]
pub struct DirectionalTargets<'a> {
    /// The bent normals, or (SSDO without them) a placeholder never written.
    pub bent: &'a Image,
    pub ssdo: Option<SsdoTargets<'a>>,
    pub push: DirectionalPush,
}

impl DirectionalTargets<'_> {
    pub fn variant(&self) -> Variant {
        match self.ssdo {
            None => Variant::BentNormals,
            Some(_) => Variant::Ssdo,
        }
    }

    /// The images a kernel writes (cleared first where tile lists leave sky tiles out).
    pub(crate) fn written(&self) -> Vec<&Image> {
        let mut out = Vec::new();
        if self.ssdo.is_none() || self.push.flags[0] != 0 {
            out.push(self.bent);
        }
        if let Some(s) = &self.ssdo {
            out.push(s.ssdo);
            out.push(s.aux);
        }
        out
    }

    /// The variant's bindings after the kernel's own (in the kernel's binding order).
    pub(crate) fn bindings<'r>(&'r self, out: &mut Vec<Bound<'r>>) {
        out.push(Bound::StorageImage(self.bent));
        if let Some(s) = &self.ssdo {
            out.push(Bound::StorageImage(s.ssdo));
            out.push(Bound::StorageImage(s.aux));
            out.push(Bound::SampledImages(&s.normals));
            out.push(Bound::SampledImages(&s.albedo));
            out.push(Bound::SampledImage(s.direct0));
        }
    }
}

/// `MAX_LAYERS` slots of `images`, those past its end repeating its first (bound, never read:
/// the kernels stop at their layer count). `None` when `images` is empty.
pub(crate) fn layer_slots<'a>(images: &[&'a Image]) -> Option<Vec<&'a Image>> {
    let first = *images.first()?;
    Some(
        (0..MAX_LAYERS as usize)
            .map(|k| images.get(k).copied().unwrap_or(first))
            .collect(),
    )
}

/// The blocks' places in their shaders, for the crate's block test.
#[cfg(test)]
pub(crate) const BLOCKS: &[crate::vk::BlockEntry] = &[crate::vk::BlockEntry::push::<DirectionalPush>(
    "DirectionalParams",
    &["gtao_ssdo.comp", "hbao_ssdo.comp", "ssao_normal_ssdo.comp"],
)];
