//! Depth peeling into a multi-layer G-buffer (DESIGN.md §4); shaders `peel.vert`, `peel.frag`
//! and `peel_count.comp`.
//!
//! Each layer is one rasterisation of the whole mesh with culling off: the fragment shader
//! discards everything not strictly behind the previous layer (by more than
//! `max(RELATIVE_EPSILON * depth, min_separation)`), and the depth test keeps the nearest of
//! what remains. After each layer a compute pass counts its covered pixels exactly; peeling
//! stops at the first layer that covers nothing, so a request for K layers on a scene of depth
//! complexity 2 peels 2 layers (plus the empty probe, which is freed at once).
//!
//! Coincident surfaces (z-fighting, duplicated triangles) land within the epsilon of each
//! other, so the second one is peeled away together with the first: no duplicated layers.

use crate::camera::{Camera, DepthMode, Projection};
use crate::scene::FlatMesh;
use crate::vk::ash::vk;
use crate::vk::{
    Access, Bound, Buffer, ComputePipeline, Draw, DrawItem, Gpu, GpuTimer, GraphicsDesc, GraphicsPipeline,
    Image, ImageDesc, MemoryLocation, Recorder, Use, VkError,
};
use glam::{DMat4, Vec3};
use std::fmt;

mod geometry;
mod record;

pub use geometry::{
    InputError, MeshDraw, PeelGeometry, Placement, VertexLayout, NORMAL_FORMATS, POSITION_FORMATS,
};
pub use record::next_layer_count;

/// Sentinel view depth of an empty texel: +infinity sorts behind every surface, so it never
/// occludes and never needs a special case in a depth comparison.
pub const EMPTY_DEPTH: f32 = f32::INFINITY;

/// Relative part of the peeling gap. Raster depth is interpolated in f32 and carries about
/// 1e-6 relative error, so 1e-4 separates every real pair of surfaces in the built-in scenes
/// while coincident ones (which differ only by that rounding) merge into one layer. The CPU
/// ray caster merges hits within 1e-5 (`raycast::same_layer`); surfaces closer than 1e-4 of
/// their depth would count as one layer here and two there.
pub const RELATIVE_EPSILON: f32 = 1e-4;

/// Upper bound on the layers one peel may produce (kernels bind at most this many layers).
pub use crate::limits::MAX_LAYERS;

/// Formats of one layer: 4 bytes of signed linear depth + 4 bytes of octahedral normal.
pub const DEPTH_FORMAT: vk::Format = vk::Format::R32_SFLOAT;
pub const NORMAL_FORMAT: vk::Format = vk::Format::R16G16_SFLOAT;
/// The depth attachment used for the nearest-fragment test (scratch, shared by all layers).
pub const ZBUFFER_FORMAT: vk::Format = vk::Format::D32_SFLOAT;

/// What to peel.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PeelSettings {
    /// At most this many layers, 1..=MAX_LAYERS.
    pub max_layers: u32,
    /// Minimum gap between layers in world units; 0 is classic peeling (only the relative
    /// epsilon), a positive value gives the deep-G-buffer variant that skips thin shells.
    pub min_separation: f32,
    /// Whether normal layers are written (Crytek SSAO needs none).
    pub normals: bool,
}

impl Default for PeelSettings {
    fn default() -> Self {
        // Four layers cover the entry and exit of two nested objects, which is where the
        // multi-layer kernels stop improving on the built-in scenes.
        Self {
            max_layers: 4,
            min_separation: 0.0,
            normals: true,
        }
    }
}

#[derive(Debug)]
#[non_exhaustive]
pub enum PeelError {
    Vk(VkError),
    InvalidSettings(String),
    InvalidMesh(String),
    /// Vertex/index input (an engine's buffers, layout or draws) the peel refuses.
    Input(InputError),
    /// The requested G-buffer is larger than the device can render: `max_width_px` and
    /// `max_height_px` are the smallest of its 2D image, framebuffer and viewport limits in
    /// each direction (see [`max_size_px`]).
    TooLarge {
        width_px: u32,
        height_px: u32,
        max_width_px: u32,
        max_height_px: u32,
    },
}

impl fmt::Display for PeelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PeelError::Vk(e) => write!(f, "depth peeling: {e}"),
            PeelError::InvalidSettings(m) => write!(f, "depth peeling: invalid settings: {m}"),
            PeelError::InvalidMesh(m) => write!(f, "depth peeling: invalid mesh: {m}"),
            PeelError::Input(e) => write!(f, "depth peeling: {e}"),
            PeelError::TooLarge {
                width_px,
                height_px,
                max_width_px,
                max_height_px,
            } => write!(
                f,
                "depth peeling: {width_px}x{height_px} px is larger than this device can render \
                 ({max_width_px}x{max_height_px} px at most)"
            ),
        }
    }
}

impl std::error::Error for PeelError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PeelError::Vk(e) => Some(e),
            _ => None,
        }
    }
}

impl From<VkError> for PeelError {
    fn from(e: VkError) -> Self {
        PeelError::Vk(e)
    }
}

/// A mesh on the GPU: interleaved world-space position and normal (2 x vec3 per vertex) and
/// u32 indices.
pub struct GpuMesh {
    vertices: Buffer,
    indices: Buffer,
    index_count: u32,
}

impl GpuMesh {
    /// Uploads a flattened mesh. Non-finite positions are refused: a NaN vertex would reach the
    /// kernels as NaN depth.
    pub fn upload(gpu: &Gpu, mesh: &FlatMesh) -> Result<Self, PeelError> {
        if mesh.normals.len() != mesh.positions.len() {
            return Err(PeelError::InvalidMesh(format!(
                "{} normals for {} positions",
                mesh.normals.len(),
                mesh.positions.len()
            )));
        }
        if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
            return Err(PeelError::InvalidMesh(format!(
                "vertex {i} has a non-finite position"
            )));
        }
        if !mesh.indices.len().is_multiple_of(3) {
            return Err(PeelError::InvalidMesh(format!(
                "{} indices is not a triangle list",
                mesh.indices.len()
            )));
        }
        if let Some(&i) = mesh.indices.iter().find(|&&i| i as usize >= mesh.positions.len()) {
            return Err(PeelError::InvalidMesh(format!(
                "index {i} >= {} vertices",
                mesh.positions.len()
            )));
        }
        let index_count = u32::try_from(mesh.indices.len())
            .map_err(|_| PeelError::InvalidMesh("more than 2^32 indices".into()))?;
        let mut vertex_bytes = Vec::with_capacity(mesh.positions.len() * 24);
        for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
            // A degenerate normal is replaced in the fragment shader; NaN is made zero here so
            // it cannot survive interpolation.
            let n = if n.is_finite() { *n } else { Vec3::ZERO };
            for c in p.to_array().into_iter().chain(n.to_array()) {
                vertex_bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        let index_bytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        // An empty mesh still gets (unused) buffers so that the draw path has no special case.
        let pad = |mut b: Vec<u8>| {
            if b.is_empty() {
                b.resize(4, 0);
            }
            b
        };
        let vertices = gpu.upload_buffer(
            &pad(vertex_bytes),
            vk::BufferUsageFlags::VERTEX_BUFFER,
            "mesh vertices",
        )?;
        let indices = gpu.upload_buffer(
            &pad(index_bytes),
            vk::BufferUsageFlags::INDEX_BUFFER,
            "mesh indices",
        )?;
        Ok(Self {
            vertices,
            indices,
            index_count,
        })
    }

    pub fn triangle_count(&self) -> u32 {
        self.index_count / 3
    }

    /// The mesh as peel input: [`VertexLayout::CRATE`], u32 indices, one draw already in world
    /// space.
    pub fn draw(&self) -> MeshDraw {
        MeshDraw {
            first_index: 0,
            index_count: self.index_count,
            vertex_offset: 0,
            placement: Placement::WorldFromModel(DMat4::IDENTITY),
        }
    }

    /// The mesh with `draws` (usually `&[mesh.draw()]`) as peel input.
    pub fn geometry<'a>(&'a self, draws: &'a [MeshDraw]) -> PeelGeometry<'a> {
        PeelGeometry {
            vertices: &self.vertices,
            layout: VertexLayout::CRATE,
            indices: &self.indices,
            index_type: vk::IndexType::UINT32,
            draws,
        }
    }
}

crate::vk::gpu_block! {
    /// Host mirror of the GLSL `PeelParams` push-constant block (include/peel_params.glsl).
    pub struct PeelParams {
        pub view_from_model: [[f32; 4]; 4],
        pub clip_scale: [f32; 4],
        pub clip_w: [f32; 2],
        pub relative_epsilon: f32,
        pub min_separation_world: f32,
        pub has_previous: i32,
        /// 1 where `view_from_model` is not a similarity and normals need its inverse transpose.
        pub normal_cofactor: i32,
        /// Up to the block's 16-byte alignment.
        pub _pad: [i32; 2],
    }
}

impl PeelParams {
    /// Within the 128 bytes of push constants every Vulkan device offers.
    pub const SIZE_BYTES: u32 = std::mem::size_of::<PeelParams>() as u32;

    /// The block for a world-space mesh; per-draw placements replace `view_from_model` and
    /// `normal_cofactor` (`PeelGeometry::push_constants`).
    fn new(camera: &Camera, aspect: f32, settings: &PeelSettings, has_previous: bool) -> Self {
        let m = camera.clip_from_view(aspect);
        Self {
            view_from_model: camera.view_from_world.to_cols_array_2d(),
            clip_scale: [m.x_axis.x, m.y_axis.y, m.z_axis.z, m.w_axis.z],
            clip_w: [m.z_axis.w, m.w_axis.w],
            relative_epsilon: RELATIVE_EPSILON,
            min_separation_world: settings.min_separation,
            has_previous: has_previous as i32,
            normal_cofactor: 0,
            _pad: [0; 2],
        }
    }
}

/// One layer's images.
pub struct Layer {
    pub depth: Image,
    /// `None` when the peel was asked for no normals.
    pub normal: Option<Image>,
}

/// One layer by reference: what every pass after the peel reads.
#[derive(Clone, Copy)]
pub struct LayerRef<'a> {
    pub depth: &'a Image,
    pub normal: Option<&'a Image>,
}

impl Layer {
    pub fn as_ref(&self) -> LayerRef<'_> {
        LayerRef {
            depth: &self.depth,
            normal: self.normal.as_ref(),
        }
    }
}

/// A G-buffer's layers by reference, front to back (layer 0 is the visible surface): the
/// crate's own layers of a frame, or a caller's.
#[derive(Clone)]
pub struct GBufferView<'a> {
    /// Size of the layers in texels: the image and its guard band on every side.
    pub width: u32,
    pub height: u32,
    /// Texels beyond the image on each side (0: the layers are the image).
    pub guard_px: u32,
    pub layers: Vec<LayerRef<'a>>,
}

impl GBufferView<'_> {
    /// The image's size in pixels: the layers without their guard band.
    pub fn image_size(&self) -> (u32, u32) {
        (
            self.width.saturating_sub(2 * self.guard_px),
            self.height.saturating_sub(2 * self.guard_px),
        )
    }

    /// Whether layer 0 carries normals (an empty G-buffer counts as having them: nothing reads
    /// them).
    pub fn has_normals(&self) -> bool {
        self.layers.first().is_none_or(|l| l.normal.is_some())
    }
}

/// The result of a peel: the layers that have coverage, and what it cost.
pub struct LayeredGBuffer {
    pub width: u32,
    pub height: u32,
    pub layers: Vec<Layer>,
    /// Covered pixels of every peeled layer, including the final empty probe when peeling
    /// stopped before `max_layers`.
    pub coverage_px: Vec<u64>,
    /// GPU time of the whole peel (every layer's draw and count), from timestamps.
    pub gbuffer_ms: f64,
}

/// One layer read back to the host (row 0 at the top).
#[derive(Clone, Debug, PartialEq)]
pub struct LayerData {
    /// Linear view depth; EMPTY_DEPTH where the layer has no surface.
    pub depth: Vec<f32>,
    /// View-space unit normal as stored (not flipped); ZERO where empty or without normals.
    pub normal: Vec<Vec3>,
    pub front_facing: Vec<bool>,
}

impl LayeredGBuffer {
    /// The layers by reference, for the passes that read them.
    pub fn view(&self) -> GBufferView<'_> {
        GBufferView {
            width: self.width,
            height: self.height,
            guard_px: 0,
            layers: self.layers.iter().map(Layer::as_ref).collect(),
        }
    }

    pub fn layers_used(&self) -> u32 {
        self.layers.len() as u32
    }

    /// Device memory held by the layers (the scratch z-buffer is freed after the peel).
    pub fn bytes(&self) -> u64 {
        self.layers
            .iter()
            .map(|l| l.depth.size_bytes() + l.normal.as_ref().map_or(0, |n| n.size_bytes()))
            .sum()
    }

    /// Layer `k` read back to the host.
    pub fn read_layer(&self, gpu: &Gpu, k: u32) -> Result<LayerData, PeelError> {
        self.view().read_layer(gpu, k)
    }
}

impl GBufferView<'_> {
    /// Layer `k` read back to the host.
    pub fn read_layer(&self, gpu: &Gpu, k: u32) -> Result<LayerData, PeelError> {
        let layer = self
            .layers
            .get(k as usize)
            .ok_or_else(|| PeelError::InvalidSettings(format!("layer {k} of {}", self.layers.len())))?;
        let stored = gpu.read_image_f32(layer.depth, 0)?;
        let normal = match layer.normal {
            Some(img) => {
                let bytes = gpu.read_image_layer(img, 0)?;
                bytes
                    .chunks_exact(4)
                    .zip(&stored)
                    .map(|(c, d)| {
                        if d.is_infinite() {
                            Vec3::ZERO
                        } else {
                            let x = half_to_f32(u16::from_le_bytes([c[0], c[1]]));
                            let y = half_to_f32(u16::from_le_bytes([c[2], c[3]]));
                            oct_decode(x, y)
                        }
                    })
                    .collect()
            }
            None => vec![Vec3::ZERO; stored.len()],
        };
        Ok(LayerData {
            depth: stored
                .iter()
                .map(|d| if d.is_infinite() { EMPTY_DEPTH } else { d.abs() })
                .collect(),
            front_facing: stored.iter().map(|d| d.is_sign_positive()).collect(),
            normal,
        })
    }
}

/// The peeling pipelines for one vertex layout, created once and reused for every frame and
/// size.
pub struct DepthPeeler {
    layout: VertexLayout,
    with_normals: [GraphicsPipeline; 2],
    depth_only: [GraphicsPipeline; 2],
    count: ComputePipeline<CountPush>,
}

crate::vk::gpu_block! {
    /// Push constants of `peel_count.comp`: size in pixels and the coverage slot.
    struct CountPush {
        size_px: [i32; 2],
        layer: i32,
    }
}

/// What every layer of one peel shares.
pub(crate) struct PeelPass<'a> {
    pipeline: &'a GraphicsPipeline,
    z_clear: f32,
    geometry: &'a PeelGeometry<'a>,
    /// Per draw: the push constants of the first layer and of every later one.
    pushes: Vec<[PeelParams; 2]>,
    zbuffer: &'a Image,
    width: u32,
    height: u32,
}

impl DepthPeeler {
    /// Pipelines for the crate's own meshes ([`GpuMesh`], [`VertexLayout::CRATE`]).
    pub fn new(gpu: &Gpu) -> Result<Self, PeelError> {
        Self::for_layout(gpu, &VertexLayout::CRATE)
    }

    /// Pipelines that read vertices laid out as `layout` (an engine's vertex buffers).
    pub fn for_layout(gpu: &Gpu, layout: &VertexLayout) -> Result<Self, PeelError> {
        layout.validate(gpu)?;
        let make = |normals: bool, compare| {
            let mut colors = vec![DEPTH_FORMAT];
            if normals {
                colors.push(NORMAL_FORMAT);
            }
            let vertex_shader = match (normals, layout.normal.is_some()) {
                (false, _) => "peel_depth_only.vert",
                (true, true) => "peel.vert",
                (true, false) => "peel_face_normal.vert",
            };
            GraphicsPipeline::new::<PeelParams>(
                gpu,
                &GraphicsDesc {
                    vertex_shader,
                    fragment_shader: if normals {
                        "peel.frag"
                    } else {
                        "peel_depth_only.frag"
                    },
                    vertex_stride_bytes: layout.stride_bytes,
                    vertex_attributes: layout.attributes(normals),
                    color_formats: colors,
                    depth_format: ZBUFFER_FORMAT,
                    depth_compare: compare,
                },
            )
        };
        Ok(Self {
            layout: *layout,
            with_normals: [
                make(true, vk::CompareOp::LESS)?,
                make(true, vk::CompareOp::GREATER)?,
            ],
            depth_only: [
                make(false, vk::CompareOp::LESS)?,
                make(false, vk::CompareOp::GREATER)?,
            ],
            count: ComputePipeline::new(gpu, "peel_count.comp")?,
        })
    }

    /// The vertex layout the pipelines read.
    pub fn layout(&self) -> &VertexLayout {
        &self.layout
    }

    /// Checks `geometry` against the device and these pipelines and prepares what every layer
    /// shares; records nothing.
    pub(crate) fn pass<'a>(
        &'a self,
        gpu: &Gpu,
        geometry: &'a PeelGeometry<'a>,
        camera: &Camera,
        settings: &PeelSettings,
        zbuffer: &'a Image,
    ) -> Result<PeelPass<'a>, PeelError> {
        if geometry.layout != self.layout {
            return Err(InputError::LayoutMismatch {
                peeler: self.layout,
                geometry: geometry.layout,
            }
            .into());
        }
        geometry.validate(gpu)?;
        let reversed = matches!(
            camera.projection,
            Projection::Perspective {
                depth: DepthMode::Reversed | DepthMode::ReversedInfinite,
                ..
            }
        );
        let (pipeline, z_clear) = match (settings.normals, reversed) {
            (true, false) => (&self.with_normals[0], 1.0),
            (true, true) => (&self.with_normals[1], 0.0),
            (false, false) => (&self.depth_only[0], 1.0),
            (false, true) => (&self.depth_only[1], 0.0),
        };
        let (width, height) = (zbuffer.width, zbuffer.height);
        let aspect = width as f32 / height as f32;
        let first = geometry.push_constants(&PeelParams::new(camera, aspect, settings, false), camera);
        let later = geometry.push_constants(&PeelParams::new(camera, aspect, settings, true), camera);
        Ok(PeelPass {
            pipeline,
            z_clear,
            geometry,
            pushes: first.iter().zip(&later).map(|(a, b)| [*a, *b]).collect(),
            zbuffer,
            width,
            height,
        })
    }

    /// Records layer `k`: every draw, discarding what is not behind `previous`, into `layer`;
    /// then its covered pixels are added to counter `coverage.1` of buffer `coverage.0`.
    /// Declares every use.
    pub(crate) fn record_layer(
        &self,
        rec: &mut Recorder<'_>,
        pass: &PeelPass<'_>,
        k: u32,
        previous: &Image,
        layer: LayerRef<'_>,
        (coverage, slot): (&Buffer, u32),
    ) -> Result<(), PeelError> {
        let set = pass.pipeline.descriptor_set(&[Bound::SampledImage(previous)])?;
        let count_set = self
            .count
            .descriptor_set(&[Bound::SampledImage(layer.depth), Bound::StorageBuffer(coverage)])?;
        let mut colors = vec![(layer.depth, [EMPTY_DEPTH; 4])];
        if let Some(n) = layer.normal {
            colors.push((n, [0.0; 4]));
        }
        let later = (k > 0) as usize;
        let items: Vec<DrawItem> = pass
            .geometry
            .draws
            .iter()
            .zip(&pass.pushes)
            .map(|(d, push)| DrawItem {
                push: bytemuck::bytes_of(&push[later]),
                first_index: d.first_index,
                index_count: d.index_count,
                vertex_offset: d.vertex_offset,
            })
            .collect();
        rec.draw_indexed(&Draw {
            pipeline: pass.pipeline,
            set: &set,
            colors: &colors,
            depth: (pass.zbuffer, pass.z_clear),
            vertices: pass.geometry.vertices,
            indices: pass.geometry.indices,
            index_type: pass.geometry.index_type,
            items: &items,
        })?;
        let push = CountPush {
            size_px: [pass.width as i32, pass.height as i32],
            layer: slot as i32,
        };
        rec.dispatch(&self.count, &count_set, &push, [pass.width, pass.height])?;
        Ok(())
    }

    /// Peels up to `settings.max_layers` layers of a crate mesh, stopping at the first empty
    /// one. One submission per layer: the host reads each layer's coverage to decide whether to
    /// go on.
    pub fn peel(
        &self,
        gpu: &Gpu,
        mesh: &GpuMesh,
        camera: &Camera,
        width: u32,
        height: u32,
        settings: &PeelSettings,
    ) -> Result<LayeredGBuffer, PeelError> {
        let draws = [mesh.draw()];
        self.peel_geometry(gpu, &mesh.geometry(&draws), camera, width, height, settings)
    }

    /// [`DepthPeeler::peel`] of any geometry (an engine's buffers and draws), with the host
    /// round trip per layer; an engine that peels every frame records with
    /// [`DepthPeeler::record`] into [`PeelTargets`] instead.
    pub fn peel_geometry(
        &self,
        gpu: &Gpu,
        geometry: &PeelGeometry<'_>,
        camera: &Camera,
        width: u32,
        height: u32,
        settings: &PeelSettings,
    ) -> Result<LayeredGBuffer, PeelError> {
        check_size(gpu, settings, width, height)?;
        let image = |format, usage, name: &str| {
            Image::new(
                gpu,
                &ImageDesc {
                    format,
                    width,
                    height,
                    layers: 1,
                    usage,
                },
                name,
            )
        };
        let zbuffer = image(
            ZBUFFER_FORMAT,
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
            "peel z-buffer",
        )?;
        let pass = self.pass(gpu, geometry, camera, settings, &zbuffer)?;
        let placeholder = placeholder_image(gpu)?;
        let counter = Buffer::new(
            gpu,
            4,
            vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
            "peel coverage",
        )?;
        let timer = GpuTimer::new(gpu, 1)?;
        let mut layers: Vec<Layer> = Vec::new();
        let mut coverage_px = Vec::new();
        let mut gbuffer_ms = 0.0;

        for k in 0..settings.max_layers {
            let layer = Layer {
                depth: image(DEPTH_FORMAT, LAYER_USAGE, "peel depth")?,
                normal: match settings.normals {
                    true => Some(image(NORMAL_FORMAT, LAYER_USAGE, "peel normal")?),
                    false => None,
                },
            };
            let previous = layers.last().map_or(&placeholder, |l| &l.depth);
            timer.reset();
            gpu.submit_with(|rec| {
                if k == 0 {
                    rec.clear_color(&placeholder, [0.0; 4]);
                }
                rec.fill_buffer(&counter, 0);
                rec.begin_region(&timer, "peel")?;
                self.record_layer(rec, &pass, k, previous, layer.as_ref(), (&counter, 0))?;
                rec.end_region(&timer, "peel")?;
                rec.declare(&[Use::Buffer(&counter, Access::HOST_READ)]);
                Ok::<(), PeelError>(())
            })?;
            gbuffer_ms += timer.read()?.first().map_or(0.0, |t| t.ms);
            let covered = read_counts(&counter, 1)?[0];
            coverage_px.push(covered);
            if covered == 0 {
                // The empty probe layer: it told us to stop and is freed here.
                break;
            }
            layers.push(layer);
        }
        Ok(LayeredGBuffer {
            width,
            height,
            layers,
            coverage_px,
            gbuffer_ms,
        })
    }
}

/// Usage of every layer image: drawn into, sampled by the next layer and the kernels, read
/// back by tests and the examples.
pub(crate) const LAYER_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::COLOR_ATTACHMENT.as_raw()
        | vk::ImageUsageFlags::SAMPLED.as_raw()
        | vk::ImageUsageFlags::TRANSFER_SRC.as_raw(),
);

/// Sampled by layer 0's draw but never read (has_previous = 0); any sampled image will do, so
/// one texel: a full-size one would cost another layer's worth of memory at the peak, which
/// decides whether a G-buffer near the device's size limit fits at all. Cleared before use.
pub(crate) fn placeholder_image(gpu: &Gpu) -> Result<Image, PeelError> {
    Ok(Image::new(
        gpu,
        &ImageDesc {
            format: DEPTH_FORMAT,
            width: 1,
            height: 1,
            layers: 1,
            usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
        },
        "peel placeholder",
    )?)
}

/// The first `n` u32 counters of a host-visible coverage buffer.
pub(crate) fn read_counts(buffer: &Buffer, n: usize) -> Result<Vec<u64>, PeelError> {
    let bytes = buffer
        .mapped()
        .filter(|b| b.len() >= 4 * n)
        .ok_or_else(|| VkError::InvalidArgument("coverage buffer is not host-visible".into()))?;
    Ok(bytes
        .chunks_exact(4)
        .take(n)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as u64)
        .collect())
}

/// Settings and size checks shared by both forms of the peel, before anything is created.
pub(crate) fn check_size(
    gpu: &Gpu,
    settings: &PeelSettings,
    width: u32,
    height: u32,
) -> Result<(), PeelError> {
    validate(settings, width, height)?;
    let (max_width_px, max_height_px) = max_size_px(gpu);
    if width > max_width_px || height > max_height_px {
        // Refused before anything is created: the image limit alone would surface as a
        // generic `VkError::InvalidArgument` from the first image, and the framebuffer and
        // viewport limits only as validation messages at the draw.
        return Err(PeelError::TooLarge {
            width_px: width,
            height_px: height,
            max_width_px,
            max_height_px,
        });
    }
    Ok(())
}

/// The largest G-buffer (width, height) in pixels that `gpu` can peel: the smallest of its
/// 2D image dimension, framebuffer and viewport limits in each direction. Every pass after the
/// peel works on images of the same size or half of it, so this is also the limit of the
/// whole frame.
pub fn max_size_px(gpu: &Gpu) -> (u32, u32) {
    let l = &gpu.properties().limits;
    (
        l.max_image_dimension2_d
            .min(l.max_framebuffer_width)
            .min(l.max_viewport_dimensions[0]),
        l.max_image_dimension2_d
            .min(l.max_framebuffer_height)
            .min(l.max_viewport_dimensions[1]),
    )
}

pub(crate) fn validate(settings: &PeelSettings, width: u32, height: u32) -> Result<(), PeelError> {
    if !(1..=MAX_LAYERS).contains(&settings.max_layers) {
        return Err(PeelError::InvalidSettings(format!(
            "max_layers {} outside 1..={MAX_LAYERS}",
            settings.max_layers
        )));
    }
    if !(settings.min_separation >= 0.0 && settings.min_separation.is_finite()) {
        return Err(PeelError::InvalidSettings(format!(
            "min_separation {} must be finite and >= 0",
            settings.min_separation
        )));
    }
    if width == 0 || height == 0 {
        return Err(PeelError::InvalidSettings(format!("size {width}x{height}")));
    }
    Ok(())
}

/// IEEE binary16 -> f32 (normal layers are RG16F).
pub fn half_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let mant = (h & 0x3ff) as f32;
    match exp {
        0 => sign * mant * 2f32.powi(-24),
        31 if mant == 0.0 => sign * f32::INFINITY,
        31 => f32::NAN,
        e => sign * (1.0 + mant / 1024.0) * 2f32.powi(e - 15),
    }
}

/// The host side of `oct_decode` in include/gbuffer.glsl.
fn oct_decode(x: f32, y: f32) -> Vec3 {
    let mut n = Vec3::new(x, y, 1.0 - x.abs() - y.abs());
    if n.z < 0.0 {
        let (ox, oy) = (n.x, n.y);
        n.x = (1.0 - oy.abs()) * if ox >= 0.0 { 1.0 } else { -1.0 };
        n.y = (1.0 - ox.abs()) * if oy >= 0.0 { 1.0 } else { -1.0 };
    }
    n.normalize_or_zero()
}

/// The blocks' places in their shaders, for the crate's block test.
#[cfg(test)]
pub(crate) const BLOCKS: &[crate::vk::BlockEntry] = &[
    crate::vk::BlockEntry::push::<PeelParams>(
        "PeelParams",
        &[
            "peel.vert",
            "peel_face_normal.vert",
            "peel_depth_only.vert",
            "peel.frag",
            "peel_depth_only.frag",
        ],
    ),
    crate::vk::BlockEntry::push::<CountPush>("CountPush", &["peel_count.comp"]),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oct_decode_inverts_the_glsl_encoding() {
        // The GLSL encoder, transcribed for the test.
        let encode = |n: Vec3| {
            let n = n / (n.x.abs() + n.y.abs() + n.z.abs());
            if n.z >= 0.0 {
                (n.x, n.y)
            } else {
                ((1.0 - n.y.abs()) * n.x.signum(), (1.0 - n.x.abs()) * n.y.signum())
            }
        };
        for n in [
            Vec3::X,
            Vec3::NEG_Z,
            Vec3::new(0.3, -0.4, -0.866).normalize(),
            Vec3::new(-1.0, 2.0, 0.5).normalize(),
        ] {
            let (x, y) = encode(n);
            assert!((oct_decode(x, y) - n).length() < 1e-5, "{n:?}");
        }
        assert_eq!(half_to_f32(0x3c00), 1.0);
        assert_eq!(half_to_f32(0xc000), -2.0);
        assert_eq!(half_to_f32(0x7c00), f32::INFINITY);
    }
}
