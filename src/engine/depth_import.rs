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
use crate::peel::LayerRef;
use crate::vk::ash::vk;
use crate::vk::{Bound, ComputePipeline, Gpu, Image, Recorder, VkError, VkResult};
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
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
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
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum NormalSpace {
    /// The crate's view space (DESIGN.md §3: right-handed, looking down -Z, +Y up).
    View,
    /// World space; rotated into view space with the camera's `view_from_world`.
    World,
}

/// An engine normal image's format and meaning.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct NormalsDesc {
    /// One of [`NORMAL_FORMATS`], sampled (UNORM/SNORM read as normalised floats).
    #[cfg_attr(feature = "serde", serde(serialize_with = "crate::vk::names::format"))]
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

crate::vk::gpu_block! {
    /// Host mirror of the GLSL `ImportParams` push-constant block.
    pub struct ImportParams {
        /// Rotation of world-space engine normals into view space (identity otherwise).
        pub view_from_world: [[f32; 4]; 4],
        pub size_px: [i32; 2],
        /// View position = ndc * (per_depth * d + const), as [`AoParams::projection`] gives them.
        pub half_extent_per_depth: [f32; 2],
        pub half_extent_const: [f32; 2],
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
}

impl ImportParams {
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
            view_from_world: rotation.to_cols_array_2d(),
            size_px: [width as i32, height as i32],
            half_extent_per_depth: per_depth.to_array(),
            half_extent_const: constant.to_array(),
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
}

/// The import pipeline, created once.
pub struct DepthImport {
    pipeline: ComputePipeline<ImportParams>,
}

impl DepthImport {
    /// Creates the pipeline.
    pub fn new(gpu: &Gpu) -> VkResult<Self> {
        Ok(Self {
            pipeline: ComputePipeline::new(gpu, SHADER)?,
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
        out: LayerRef<'_>,
    ) -> VkResult<()> {
        let out_normal = out
            .normal
            .ok_or_else(|| VkError::InvalidArgument("depth import: output layer without normals".into()))?;
        let params = ImportParams::new(camera, depth.width, depth.height, normals.map(|(_, d)| d));
        let normal_source = normals.map_or(depth, |(image, _)| image);
        let set = self.pipeline.descriptor_set(&[
            Bound::SampledImage(depth),
            Bound::SampledImage(normal_source),
            Bound::StorageImage(out.depth),
            Bound::StorageImage(out_normal),
        ])?;
        rec.dispatch(&self.pipeline, &set, &params, [depth.width, depth.height])
    }
}

/// The block's place in its shader, for the crate's block test.
#[cfg(test)]
pub(crate) const BLOCKS: &[crate::vk::BlockEntry] = &[crate::vk::BlockEntry::push::<ImportParams>(
    "ImportParams",
    &[SHADER],
)];
