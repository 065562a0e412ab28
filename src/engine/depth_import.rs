//! Input path 1: an engine's hardware depth buffer (and optionally its normals) converted into
//! layer 0 of the crate's G-buffer; shader `depth_import.comp`.
//!
//! Depth: `D32_SFLOAT`, `D24_UNORM_S8_UINT` (the depth aspect is read) or `D16_UNORM`, written
//! with the projection of the frame's [`Camera`]: standard, reversed, reversed-infinite or
//! orthographic, as [`Camera::clip_from_view`] defines them, viewport depth range 0..1. The
//! cleared value (1 for standard and orthographic, 0 for reversed) is sky. Linear view depth is
//! rebuilt per mode in a form without cancellation (`n / z` for reversed-infinite, exact to one
//! rounding), so near 1e-4 and far 1e6 lose nothing beyond what the stored depth holds.
//!
//! Normals: either reconstructed from depth (per image axis the side whose two neighbours,
//! extrapolated as a plane, meet the pixel's depth, so depth edges and creases do not bend the
//! normals beside them) or the engine's, in one
//! of the [`NormalEncoding`]s, in view or world space ([`NormalSpace`]). Either way they are
//! turned towards the eye: a depth buffer has no facing, every surface it kept counts as
//! front-facing.

use crate::ao::AoParams;
use crate::camera::{Camera, DepthMode, Projection};
use crate::peel::Layer;
use crate::vk::ash::vk;
use crate::vk::{Access, BindingKind, Bound, ComputePipeline, Gpu, Image, Recorder, Use, VkError, VkResult};
use glam::{Mat3, Mat4};

/// The import's compute shader under `shaders-glsl/`.
pub const SHADER: &str = "depth_import.comp";

/// Depth formats the import reads.
pub const DEPTH_FORMATS: [vk::Format; 3] = [
    vk::Format::D32_SFLOAT,
    vk::Format::D24_UNORM_S8_UINT,
    vk::Format::D16_UNORM,
];

/// How an engine stores normals.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NormalEncoding {
    /// xyz in [-1, 1] in the first three channels (float or SNORM formats).
    SignedXyz,
    /// xyz * 0.5 + 0.5 in the first three channels (UNORM formats).
    UnsignedXyz,
    /// Octahedral in the first two channels, each in [-1, 1] (the crate's own encoding:
    /// `oct_encode` in shaders-glsl/include/gbuffer.glsl), float or SNORM formats.
    Octahedral,
}

impl NormalEncoding {
    fn channels(self) -> u32 {
        match self {
            NormalEncoding::Octahedral => 2,
            _ => 3,
        }
    }
}

/// The space engine normals are in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NormalSpace {
    /// The crate's view space (DESIGN.md §3: right-handed, looking down -Z, +Y up).
    View,
    /// World space; rotated into view space with the camera's `view_from_world`.
    World,
}

/// An engine normal image's format and meaning.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NormalsDesc {
    /// One of [`NORMAL_FORMATS`], sampled (UNORM/SNORM read as normalised floats).
    pub format: vk::Format,
    pub encoding: NormalEncoding,
    pub space: NormalSpace,
}

/// Normal formats the import reads, with their channel count.
pub const NORMAL_FORMATS: [(vk::Format, u32); 9] = [
    (vk::Format::R16G16_SFLOAT, 2),
    (vk::Format::R16G16_SNORM, 2),
    (vk::Format::R32G32_SFLOAT, 2),
    (vk::Format::R8G8B8A8_UNORM, 4),
    (vk::Format::R8G8B8A8_SNORM, 4),
    (vk::Format::A2B10G10R10_UNORM_PACK32, 4),
    (vk::Format::R16G16B16A16_SFLOAT, 4),
    (vk::Format::R16G16B16A16_SNORM, 4),
    (vk::Format::R32G32B32A32_SFLOAT, 4),
];

impl NormalsDesc {
    /// Refuses formats the import does not read, or with too few channels for the encoding.
    pub fn check(&self) -> VkResult<()> {
        let channels = NORMAL_FORMATS
            .iter()
            .find(|(f, _)| *f == self.format)
            .map(|(_, c)| *c);
        match channels {
            Some(c) if c >= self.encoding.channels() => Ok(()),
            Some(c) => Err(VkError::UnsupportedFormat {
                image: "engine normals".into(),
                format: self.format,
                reason: format!(
                    "has {c} channels, {:?} needs {}",
                    self.encoding,
                    self.encoding.channels()
                ),
            }),
            None => Err(VkError::UnsupportedFormat {
                image: "engine normals".into(),
                format: self.format,
                reason: format!("is not one of {:?}", NORMAL_FORMATS.map(|(f, _)| f)),
            }),
        }
    }
}

/// Host mirror of the GLSL `ImportParams` push-constant block.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImportParams {
    /// Rotation of world-space engine normals into view space (identity otherwise).
    pub view_from_world: Mat4,
    pub size_px: [i32; 2],
    /// View position = ndc * (per_depth * d + const), as [`AoParams::projection`] gives them.
    pub half_extent_per_depth: glam::Vec2,
    pub half_extent_const: glam::Vec2,
    pub near_world: f32,
    /// near / far; 0 for an infinite far plane.
    pub near_over_far: f32,
    /// far - near (orthographic decode); 0 for an infinite far plane.
    pub depth_range_world: f32,
    /// 0 standard, 1 reversed, 2 reversed-infinite, 3 orthographic.
    pub depth_mode: i32,
    /// 0 reconstruct, 1 signed xyz, 2 unsigned xyz, 3 octahedral.
    pub normal_source: i32,
}

impl ImportParams {
    /// Push-constant (std430) offsets in declaration order; a test compares them with the SPIR-V.
    pub const OFFSETS: [(&'static str, u32); 9] = [
        ("view_from_world", 0),
        ("size_px", 64),
        ("half_extent_per_depth", 72),
        ("half_extent_const", 80),
        ("near_world", 88),
        ("near_over_far", 92),
        ("depth_range_world", 96),
        ("depth_mode", 100),
        ("normal_source", 104),
    ];
    /// Bytes of the push-constant block.
    pub const SIZE_BYTES: u32 = 108;

    /// The block for one frame of a `width` x `height` depth buffer rendered with `camera`.
    pub fn new(camera: &Camera, width: u32, height: u32, normals: Option<&NormalsDesc>) -> Self {
        let (per_depth, constant) = AoParams::projection(camera, width, height);
        let (near, far, mode) = match camera.projection {
            Projection::Perspective { near, far, depth, .. } => (
                near,
                far,
                match depth {
                    DepthMode::Standard => 0,
                    DepthMode::Reversed => 1,
                    DepthMode::ReversedInfinite => 2,
                },
            ),
            Projection::Orthographic { near, far, .. } => (near, far, 3),
        };
        let infinite = mode == 2;
        let rotation = match normals.map(|n| n.space) {
            Some(NormalSpace::World) => Mat4::from_mat3(Mat3::from_mat4(camera.view_from_world)),
            _ => Mat4::IDENTITY,
        };
        Self {
            view_from_world: rotation,
            size_px: [width as i32, height as i32],
            half_extent_per_depth: per_depth,
            half_extent_const: constant,
            near_world: near,
            near_over_far: if infinite { 0.0 } else { near / far },
            depth_range_world: if infinite { 0.0 } else { far - near },
            depth_mode: mode,
            normal_source: match normals.map(|n| n.encoding) {
                None => 0,
                Some(NormalEncoding::SignedXyz) => 1,
                Some(NormalEncoding::UnsignedXyz) => 2,
                Some(NormalEncoding::Octahedral) => 3,
            },
        }
    }

    /// The block's bytes, little-endian, [`ImportParams::SIZE_BYTES`] long.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(Self::SIZE_BYTES as usize);
        for c in self.view_from_world.to_cols_array() {
            b.extend_from_slice(&c.to_le_bytes());
        }
        for i in self.size_px {
            b.extend_from_slice(&i.to_le_bytes());
        }
        for v in [self.half_extent_per_depth, self.half_extent_const] {
            b.extend_from_slice(&v.x.to_le_bytes());
            b.extend_from_slice(&v.y.to_le_bytes());
        }
        for f in [self.near_world, self.near_over_far, self.depth_range_world] {
            b.extend_from_slice(&f.to_le_bytes());
        }
        b.extend_from_slice(&self.depth_mode.to_le_bytes());
        b.extend_from_slice(&self.normal_source.to_le_bytes());
        b
    }
}

/// The import pipeline, created once.
pub struct DepthImport {
    pipeline: ComputePipeline,
}

impl DepthImport {
    /// Creates the pipeline.
    pub fn new(gpu: &Gpu) -> VkResult<Self> {
        let bindings = [
            BindingKind::SampledImage,
            BindingKind::SampledImage,
            BindingKind::StorageImage,
            BindingKind::StorageImage,
        ];
        Ok(Self {
            pipeline: ComputePipeline::new(gpu, SHADER, &bindings, ImportParams::SIZE_BYTES)?,
        })
    }

    /// Records the conversion of `depth` (and `normals`, when given with their description)
    /// into `out` (R32F depth + RG16F normal, both with STORAGE usage, the size of `depth`).
    pub fn record(
        &self,
        rec: &mut Recorder<'_>,
        camera: &Camera,
        depth: &Image,
        normals: Option<(&Image, &NormalsDesc)>,
        out: &Layer,
    ) -> VkResult<()> {
        let out_normal = out
            .normal
            .as_ref()
            .ok_or_else(|| VkError::InvalidArgument("depth import: output layer without normals".into()))?;
        let params = ImportParams::new(camera, depth.width, depth.height, normals.map(|(_, d)| d));
        let normal_source = normals.map_or(depth, |(image, _)| image);
        let set = self.pipeline.descriptor_set(&[
            Bound::SampledImage(depth),
            Bound::SampledImage(normal_source),
            Bound::StorageImage(&out.depth),
            Bound::StorageImage(out_normal),
        ])?;
        rec.declare(&[
            Use::Image(depth, Access::COMPUTE_SAMPLED_READ),
            Use::Image(normal_source, Access::COMPUTE_SAMPLED_READ),
            Use::Image(&out.depth, Access::COMPUTE_STORAGE_WRITE),
            Use::Image(out_normal, Access::COMPUTE_STORAGE_WRITE),
        ]);
        let groups = [depth.width.div_ceil(8), depth.height.div_ceil(8), 1];
        rec.dispatch(&self.pipeline, &set, &params.to_bytes(), groups)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn import_params_match_the_glsl_block() {
        let words = crate::shaders::by_name(SHADER).expect("compiled");
        let members = crate::vk::push_constant_members(words).expect("a push-constant block");
        assert_eq!(members.len(), ImportParams::OFFSETS.len(), "member count");
        for (m, (name, offset)) in members.iter().zip(ImportParams::OFFSETS) {
            assert_eq!(m.offset_bytes, offset, "{name}");
            // The optimised SPIR-V may carry no member names; where it does, they must match.
            assert!(
                m.name.is_empty() || m.name == name,
                "{} is {name} on the host",
                m.name
            );
        }
        let camera = Camera::look_at(
            glam::Vec3::Z,
            glam::Vec3::ZERO,
            glam::Vec3::Y,
            Projection::Orthographic {
                height: 2.0,
                near: 0.1,
                far: 10.0,
            },
        );
        let bytes = ImportParams::new(&camera, 4, 4, None).to_bytes();
        assert_eq!(bytes.len() as u32, ImportParams::SIZE_BYTES);
    }
}
