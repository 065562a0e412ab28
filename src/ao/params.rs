//! Host mirror of the GLSL `AoParams` block (shaders-glsl/include/ao_common.glsl), std140;
//! the crate's block test checks it against every kernel's SPIR-V.

use crate::camera::{Camera, Projection};
use crate::vk::ash::vk;
use crate::vk::{Buffer, Gpu, MemoryLocation, VkError};
use glam::Vec2;

crate::vk::gpu_block! {
    /// The kernels' parameter block (std140, binding 0 of every AO kernel).
    pub struct AoParams {
        pub size_px: [i32; 2],
        pub inv_size_px: [f32; 2],
        pub half_extent_per_depth: [f32; 2],
        pub half_extent_const: [f32; 2],
        pub radius_world: f32,
        pub radius_px_max: f32,
        pub bias: f32,
        pub intensity: f32,
        pub directions: i32,
        pub steps: i32,
        pub layer_count: i32,
        pub frame_index: u32,
        pub thickness_world: f32,
        pub falloff_fraction: f32,
        /// 1 when the layers from `layer_count` on are known to be empty wherever this dispatch
        /// fetches (the single-layer tile list), so a missing exit reads as an open surface.
        pub deeper_layers_empty: i32,
        /// Start of this dispatch's tile list in the tile buffer; -1 for a whole-image dispatch.
        pub tile_list_offset: i32,
        /// The image's place in the G-buffer (its guard band): texel = pixel + origin.
        pub gbuffer_origin_px: [i32; 2],
        pub gbuffer_size_px: [i32; 2],
        /// Receivers where this radius spans fewer than `full_radius_below_px` pixels take it
        /// instead of `radius_world` (0: never; dual resolution's small term).
        pub full_radius_world: f32,
        pub full_radius_below_px: f32,
        /// The directions and steps of such receivers.
        pub full_directions: i32,
        pub full_steps: i32,
    }
}

impl AoParams {
    pub const SIZE_BYTES: usize = std::mem::size_of::<AoParams>();

    /// The parameters of one frame of a `width` x `height` image (a G-buffer without guard band;
    /// see [`AoParams::in_gbuffer`]): projection from the camera and size, the rest from the
    /// settings; `layer_count` is the number of peeled layers.
    pub fn for_frame(
        camera: &Camera,
        width: u32,
        height: u32,
        layer_count: u32,
        settings: &super::AoSettings,
    ) -> Self {
        let (per_depth, constant) = Self::projection(camera, width, height);
        AoParams {
            size_px: [width as i32, height as i32],
            inv_size_px: [1.0 / width as f32, 1.0 / height as f32],
            half_extent_per_depth: per_depth.to_array(),
            half_extent_const: constant.to_array(),
            radius_world: settings.radius,
            radius_px_max: settings.radius_px_max,
            bias: settings.bias,
            intensity: settings.intensity,
            directions: settings.directions as i32,
            steps: settings.steps as i32,
            layer_count: layer_count as i32,
            frame_index: settings.frame_index,
            thickness_world: settings.thickness,
            falloff_fraction: settings.falloff_fraction,
            deeper_layers_empty: 0,
            tile_list_offset: -1,
            gbuffer_origin_px: [0, 0],
            gbuffer_size_px: [width as i32, height as i32],
            full_radius_world: settings
                .full_radius_below
                .map_or(settings.radius, |f| f.radius_world),
            full_radius_below_px: settings.full_radius_below.map_or(0.0, |f| f.below_px),
            full_directions: settings
                .full_radius_below
                .map_or(settings.directions, |f| f.directions) as i32,
            full_steps: settings.full_radius_below.map_or(settings.steps, |f| f.steps) as i32,
        }
    }

    /// The same parameters for an image that sits in `gbuffer` with its guard band.
    pub fn in_gbuffer(self, gbuffer: &crate::peel::GBufferView<'_>) -> Self {
        let g = gbuffer.guard_px as i32;
        Self {
            gbuffer_origin_px: [g, g],
            gbuffer_size_px: [gbuffer.width as i32, gbuffer.height as i32],
            ..self
        }
    }

    /// The projection part, from the camera and image size.
    pub fn projection(camera: &Camera, width: u32, height: u32) -> (Vec2, Vec2) {
        let aspect = width as f32 / height as f32;
        match camera.projection {
            Projection::Perspective { fov_y_rad, .. } => {
                let t = (0.5 * fov_y_rad).tan();
                (Vec2::new(aspect * t, t), Vec2::ZERO)
            }
            Projection::Orthographic { height: h, .. } => (Vec2::ZERO, Vec2::new(0.5 * h * aspect, 0.5 * h)),
        }
    }

    /// The block in a host-visible uniform buffer, ready to bind.
    pub fn upload(&self, gpu: &Gpu, name: &str) -> Result<Buffer, VkError> {
        let mut ubo = Buffer::new(
            gpu,
            Self::SIZE_BYTES as u64,
            vk::BufferUsageFlags::UNIFORM_BUFFER,
            MemoryLocation::CpuToGpu,
            name,
        )?;
        ubo.write_bytes(self.to_bytes())?;
        Ok(ubo)
    }

    pub fn to_bytes(&self) -> &[u8] {
        bytemuck::bytes_of(self)
    }
}

/// The block's place in its shaders, for the crate's block test.
#[cfg(test)]
pub(crate) const BLOCKS: &[crate::vk::BlockEntry] = &[crate::vk::BlockEntry::uniform::<AoParams>(
    "AoParams",
    &[
        "ssao.comp",
        "ssao_normal.comp",
        "hbao.comp",
        "gtao.comp",
        "ssao_normal_bent.comp",
        "hbao_bent.comp",
        "gtao_bent.comp",
        "ssao_normal_ssdo.comp",
        "hbao_ssdo.comp",
        "gtao_ssdo.comp",
        "fetch_floor.comp",
        "tile_classify.comp",
    ],
    0,
)];
