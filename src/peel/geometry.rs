//! What the depth peel rasterises: a vertex and an index buffer (the crate's own [`GpuMesh`]
//! or an engine's, wrapped with [`Buffer::from_external`]), how a vertex is laid out, and the
//! draws, each with its own placement.
//!
//! [`GpuMesh`]: super::GpuMesh

use super::{PeelError, PeelParams};
use crate::camera::Camera;
use crate::vk::ash::vk;
use crate::vk::{index_bytes, vertex_format_supported, Buffer, Gpu};
use glam::{DMat3, DMat4};
use std::fmt;

/// Where a vertex's position (and optionally its normal) sits inside the vertex buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct VertexLayout {
    /// One of [`POSITION_FORMATS`]; the shader reads x, y, z.
    #[cfg_attr(feature = "serde", serde(serialize_with = "crate::vk::names::format"))]
    pub position_format: vk::Format,
    /// Bytes from one vertex to the next.
    pub stride_bytes: u32,
    /// Byte offset of the position inside a vertex.
    pub position_offset_bytes: u32,
    /// The vertex normal's format (one of [`NORMAL_FORMATS`]) and byte offset, in model space.
    /// `None`: the peel stores each triangle's face normal, oriented by its winding (the
    /// convention of the crate's own meshes without normals and of the ray caster).
    #[cfg_attr(feature = "serde", serde(serialize_with = "crate::vk::names::format_at"))]
    pub normal: Option<(vk::Format, u32)>,
}

/// Position formats the peel reads: 32-bit floats, and half floats for compact meshes (exact
/// for coordinates that f16 holds; a vertex more than 2048 units from its model origin loses
/// more than 1 unit of precision in f16).
pub const POSITION_FORMATS: [vk::Format; 3] = [
    vk::Format::R32G32B32_SFLOAT,
    vk::Format::R32G32B32A32_SFLOAT,
    vk::Format::R16G16B16A16_SFLOAT,
];

/// Normal formats the peel reads; the snorm ones are the common compact engine encodings.
pub const NORMAL_FORMATS: [vk::Format; 5] = [
    vk::Format::R32G32B32_SFLOAT,
    vk::Format::R32G32B32A32_SFLOAT,
    vk::Format::R16G16B16A16_SFLOAT,
    vk::Format::R16G16B16A16_SNORM,
    vk::Format::R8G8B8A8_SNORM,
];

impl VertexLayout {
    /// The layout of [`super::GpuMesh`]: position and normal as consecutive f32 vec3s.
    pub const CRATE: VertexLayout = VertexLayout {
        position_format: vk::Format::R32G32B32_SFLOAT,
        stride_bytes: 24,
        position_offset_bytes: 0,
        normal: Some((vk::Format::R32G32B32_SFLOAT, 12)),
    };

    /// The attribute list of the peel's pipelines: position at location 0, the normal at 1.
    pub(crate) fn attributes(&self, with_normal: bool) -> Vec<(vk::Format, u32)> {
        let mut a = vec![(self.position_format, self.position_offset_bytes)];
        if let (true, Some(n)) = (with_normal, self.normal) {
            a.push(n);
        }
        a
    }

    /// Refuses formats the peel or the device cannot read, and attributes that stick out of a
    /// vertex or are not aligned to their component size (Vulkan requires that alignment for
    /// vertex fetches).
    pub fn validate(&self, gpu: &Gpu) -> Result<(), PeelError> {
        let mut attributes = vec![("position", self.position_format, self.position_offset_bytes)];
        if !POSITION_FORMATS.contains(&self.position_format) {
            return Err(InputError::UnsupportedFormat {
                attribute: "position",
                format: self.position_format,
            }
            .into());
        }
        if let Some((format, offset)) = self.normal {
            if !NORMAL_FORMATS.contains(&format) {
                return Err(InputError::UnsupportedFormat {
                    attribute: "normal",
                    format,
                }
                .into());
            }
            attributes.push(("normal", format, offset));
        }
        for (attribute, format, offset) in attributes {
            if !vertex_format_supported(gpu, format) {
                return Err(InputError::UnsupportedFormat { attribute, format }.into());
            }
            let (size, component) = format_bytes(format);
            let fits = offset as u64 + size as u64 <= self.stride_bytes as u64;
            if !fits || offset % component != 0 || !self.stride_bytes.is_multiple_of(component) {
                return Err(InputError::Layout(format!(
                    "{attribute} ({format:?}, {size} bytes) at offset {offset} in a \
                     {}-byte vertex: it must lie inside the vertex, offset and stride \
                     multiples of {component}",
                    self.stride_bytes
                ))
                .into());
            }
        }
        Ok(())
    }

    /// Vertices a buffer of `size_bytes` holds under this layout (the last one needs only the
    /// bytes up to the end of its last attribute).
    pub fn vertex_count(&self, size_bytes: u64) -> u64 {
        let end = self
            .attributes(true)
            .iter()
            .map(|&(f, o)| o as u64 + format_bytes(f).0 as u64)
            .max()
            .unwrap_or(0);
        if size_bytes < end || self.stride_bytes == 0 {
            0
        } else {
            (size_bytes - end) / self.stride_bytes as u64 + 1
        }
    }
}

/// (bytes of the whole attribute, bytes of one component) of a supported format.
fn format_bytes(format: vk::Format) -> (u32, u32) {
    match format {
        vk::Format::R32G32B32_SFLOAT => (12, 4),
        vk::Format::R32G32B32A32_SFLOAT => (16, 4),
        vk::Format::R16G16B16A16_SFLOAT | vk::Format::R16G16B16A16_SNORM => (8, 2),
        vk::Format::R8G8B8A8_SNORM => (4, 1),
        // Not reached: `validate` refuses every other format first; a size nothing fits in.
        _ => (u32::MAX, 1),
    }
}

/// How one draw's model coordinates reach view space. Both are f64: the peel composes the
/// model-view matrix in f64 and rounds it to f32 once, so a model far from the world origin
/// keeps its shape when the camera is near it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Placement {
    /// Model -> world; the peel multiplies the camera's view-from-world (widened to f64) by it.
    WorldFromModel(DMat4),
    /// Model -> view, composed by the engine. Far from the world origin, compose it from an
    /// f64 view matrix (e.g. [`crate::camera::WorldCamera::view_from_world`]): the camera's
    /// f32 matrix has already lost the precision there.
    ViewFromModel(DMat4),
}

/// One indexed draw of the geometry (the arguments of vkCmdDrawIndexed plus a placement).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshDraw {
    /// Position of the draw's first index in the index buffer, in indices.
    pub first_index: u32,
    /// A multiple of 3 (triangle list).
    pub index_count: u32,
    /// Added to every index before the vertex is fetched.
    pub vertex_offset: i32,
    pub placement: Placement,
}

/// Everything the peel rasterises in one frame. Culling is off and no draw may be left out:
/// every surface along a pixel's ray is a layer.
#[derive(Clone, Copy)]
pub struct PeelGeometry<'a> {
    /// Needs `VERTEX_BUFFER` usage.
    pub vertices: &'a Buffer,
    pub layout: VertexLayout,
    /// Needs `INDEX_BUFFER` usage.
    pub indices: &'a Buffer,
    /// UINT16 or UINT32.
    pub index_type: vk::IndexType,
    pub draws: &'a [MeshDraw],
}

impl PeelGeometry<'_> {
    /// Everything the host can check before a command is recorded: usages, formats and
    /// layout, index ranges and vertex offsets against the buffers, finite placements.
    pub fn validate(&self, gpu: &Gpu) -> Result<(), PeelError> {
        for (role, buffer, required) in [
            ("vertex", self.vertices, vk::BufferUsageFlags::VERTEX_BUFFER),
            ("index", self.indices, vk::BufferUsageFlags::INDEX_BUFFER),
        ] {
            if !buffer.usage.contains(required) {
                return Err(InputError::BufferUsage {
                    role,
                    required,
                    found: buffer.usage,
                }
                .into());
            }
        }
        self.layout.validate(gpu)?;
        let index_size =
            index_bytes(self.index_type).ok_or(InputError::UnsupportedIndexType(self.index_type))?;
        let capacity = self.indices.size_bytes() / index_size;
        let vertex_count = self.layout.vertex_count(self.vertices.size_bytes());
        for (draw, d) in self.draws.iter().enumerate() {
            if d.index_count % 3 != 0 {
                return Err(InputError::NotTriangles {
                    draw,
                    index_count: d.index_count,
                }
                .into());
            }
            if d.first_index as u64 + d.index_count as u64 > capacity {
                return Err(InputError::IndexRange {
                    draw,
                    first_index: d.first_index,
                    index_count: d.index_count,
                    capacity,
                }
                .into());
            }
            let outside = d.vertex_offset < 0 || d.vertex_offset as u64 >= vertex_count;
            if d.index_count > 0 && outside {
                return Err(InputError::VertexOffset {
                    draw,
                    vertex_offset: d.vertex_offset,
                    vertex_count,
                }
                .into());
            }
            let m = match d.placement {
                Placement::WorldFromModel(m) | Placement::ViewFromModel(m) => m,
            };
            if !m.is_finite() {
                return Err(InputError::NonFinitePlacement { draw }.into());
            }
        }
        Ok(())
    }

    /// The push constants of every draw for a layer: the model-view matrix composed in f64.
    pub(crate) fn push_constants(&self, base: &PeelParams, camera: &Camera) -> Vec<PeelParams> {
        let view_from_world = camera.view_from_world.as_dmat4();
        self.draws
            .iter()
            .map(|d| {
                let view_from_model = match d.placement {
                    Placement::WorldFromModel(m) => view_from_world * m,
                    Placement::ViewFromModel(m) => m,
                };
                PeelParams {
                    view_from_model: view_from_model.as_mat4().to_cols_array_2d(),
                    normal_cofactor: !is_similarity(&DMat3::from_mat4(view_from_model)) as i32,
                    ..*base
                }
            })
            .collect()
    }
}

/// Whether `m` is a rotation (or mirror) times a uniform scale, so that it maps normals to
/// normals itself: MᵀM = s²I. The tolerance is far above f32 rounding of a rigid matrix
/// (~1e-7) and far below any scale a mesh is given on purpose.
fn is_similarity(m: &DMat3) -> bool {
    let g = m.transpose() * *m;
    let s2 = (g.x_axis.x + g.y_axis.y + g.z_axis.z) / 3.0;
    let off = (g - DMat3::from_diagonal(glam::DVec3::splat(s2))).to_cols_array();
    s2 > 0.0 && off.iter().all(|e| e.abs() <= 1e-6 * s2)
}

/// Engine input the peel refuses, found before anything is recorded.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum InputError {
    /// A buffer lacks the usage its role needs.
    BufferUsage {
        role: &'static str,
        required: vk::BufferUsageFlags,
        found: vk::BufferUsageFlags,
    },
    UnsupportedIndexType(vk::IndexType),
    /// A format the peel does not read, or the device cannot fetch from a vertex buffer.
    UnsupportedFormat {
        attribute: &'static str,
        format: vk::Format,
    },
    /// An attribute outside the vertex or misaligned.
    Layout(String),
    /// A draw's indices run past the end of the index buffer (`capacity` indices).
    IndexRange {
        draw: usize,
        first_index: u32,
        index_count: u32,
        capacity: u64,
    },
    NotTriangles {
        draw: usize,
        index_count: u32,
    },
    /// A vertex offset outside the vertex buffer (`vertex_count` vertices under the layout).
    VertexOffset {
        draw: usize,
        vertex_offset: i32,
        vertex_count: u64,
    },
    NonFinitePlacement {
        draw: usize,
    },
    /// The peeler's pipelines were built for another vertex layout.
    LayoutMismatch {
        peeler: VertexLayout,
        geometry: VertexLayout,
    },
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InputError::BufferUsage {
                role,
                required,
                found,
            } => {
                write!(f, "the {role} buffer needs usage {required:?}, it has {found:?}")
            }
            InputError::UnsupportedIndexType(t) => write!(f, "index type {t:?} (UINT16 or UINT32)"),
            InputError::UnsupportedFormat { attribute, format } => {
                write!(f, "{attribute} format {format:?} is not supported")
            }
            InputError::Layout(m) => write!(f, "vertex layout: {m}"),
            InputError::IndexRange {
                draw,
                first_index,
                index_count,
                capacity,
            } => write!(
                f,
                "draw {draw}: indices {first_index}..{} of a buffer holding {capacity}",
                *first_index as u64 + *index_count as u64
            ),
            InputError::NotTriangles { draw, index_count } => {
                write!(f, "draw {draw}: {index_count} indices is not a triangle list")
            }
            InputError::VertexOffset {
                draw,
                vertex_offset,
                vertex_count,
            } => write!(
                f,
                "draw {draw}: vertex offset {vertex_offset} outside a buffer of {vertex_count} vertices"
            ),
            InputError::NonFinitePlacement { draw } => write!(f, "draw {draw}: non-finite transform"),
            InputError::LayoutMismatch { peeler, geometry } => write!(
                f,
                "the peeler was built for vertex layout {peeler:?}, the geometry has {geometry:?}"
            ),
        }
    }
}

impl From<InputError> for PeelError {
    fn from(e: InputError) -> Self {
        PeelError::Input(e)
    }
}
