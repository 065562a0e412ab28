//! The fragment layer generator: the peel's K layers from a fixed number of geometry passes,
//! whatever K is; shaders `fragments_count.frag`, `fragments_scan.comp`, `fragments_store.frag`
//! and `fragments_resolve.comp` (their buffers: `include/fragments.glsl`).
//!
//! 1. **count**: the whole mesh once, no depth test, no attachment; each fragment adds one to
//!    its pixel's counter.
//! 2. **scan**: an exclusive prefix sum of the counters gives each pixel its range of the
//!    fragment store, and the frame's fragment total.
//! 3. **store**: the whole mesh again, through the peel's own vertex stage; each fragment writes
//!    its window depth, view depth, facing and normal (computed as the peel computes them) into
//!    its pixel's range, in the order the fragments arrive.
//! 4. **resolve**: per pixel, the peel replayed over the stored fragments: layer k is the first
//!    fragment in arrival order that survives the peel's discard (strictly behind layer k-1 by
//!    more than `max(RELATIVE_EPSILON * depth, min_separation)`, the same f32 expression) and
//!    passes the peel's depth test (LESS or GREATER on the window depth, against the clear value
//!    first). Exact ties go to the first fragment rasterised, as with the depth test. Every layer
//!    up to `max_layers` is counted, so the coverage tells the whole depth complexity.
//!
//! The store needs every fragment of the frame, so it is sized from a count: the host form
//! ([`FragmentPeeler::generate`]) reads the count back before it stores; a recorded frame
//! (`AoPipeline`) sizes it from earlier frames' counts with headroom, and a pixel whose
//! fragments do not all fit is detected and reported, never resolved from part of its
//! fragments.

use super::{
    check_size, reversed_depth, InputError, Layer, LayerRef, LayeredGBuffer, PeelError, PeelGeometry,
    PeelParams, PeelSettings, VertexLayout, DEPTH_FORMAT, LAYER_USAGE, MAX_LAYERS, NORMAL_FORMAT,
};
use crate::camera::Camera;
use crate::vk::ash::vk;
use crate::vk::{
    Access, Bound, Buffer, ComputePipeline, Draw, DrawItem, Gpu, GpuTimer, GraphicsDesc, GraphicsPipeline,
    Image, ImageDesc, MemoryLocation, Recorder, Use,
};

/// How an `AoPipeline` makes the layers of [`crate::pipeline::InputDesc::Peel`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum LayerGenerator {
    /// Depth peeling: one rasterisation of the mesh per layer (plus a probe layer); the
    /// reference, and the default because it needs no memory beyond the layers.
    #[default]
    Peel,
    /// Every fragment captured in two rasterisations, then resolved per pixel into the peel's
    /// layers; needs a fragment store within `fragment_budget_bytes`, and peels where it has none.
    Fragments,
    /// Fragments where they were measured faster than peeling, the peel elsewhere
    /// ([`auto_prefers_fragments`]).
    Auto,
}

impl LayerGenerator {
    /// The command-line name: `peel`, `fragments` or `auto`.
    pub fn name(self) -> &'static str {
        match self {
            LayerGenerator::Peel => "peel",
            LayerGenerator::Fragments => "fragments",
            LayerGenerator::Auto => "auto",
        }
    }

    /// Parses a command-line name.
    pub fn parse(s: &str) -> Option<Self> {
        [Self::Peel, Self::Fragments, Self::Auto]
            .into_iter()
            .find(|g| g.name() == s)
    }
}

/// Default of [`PeelSettings::fragment_budget_bytes`]: 128 MiB, the storage-buffer range every
/// Vulkan device must accept (`maxStorageBufferRange` >= 2^27), so the store is always one
/// binding; 8.4 M fragments with normals (27 per pixel at 640x480, 4 at 1920x1080).
pub const DEFAULT_FRAGMENT_BUDGET_BYTES: u64 = 128 << 20;

/// Bytes one stored fragment takes (`FRAGMENT_WORDS` of include/fragments.glsl).
pub fn fragment_bytes(normals: bool) -> u64 {
    if normals {
        16
    } else {
        8
    }
}

/// Whether the fragment generator was measured faster than peeling `layers` recorded layers
/// of a scene with `fragments_per_px` fragments per G-buffer pixel. Measured on the corpus's
/// tuning scenes (lavapipe, 640x480, docs/performance.md): the peel costs about one full-screen
/// pass per layer, fragments a near-constant two rasterisations and a resolve that then cost
/// about five (it walked the store once per layer; it is cheaper now, the rule was not
/// re-measured); fragments were 0.94x-1.52x the peel's time at 4 recorded layers, 1.00x at 6
/// and 0.43x-0.85x at 7-8, up to 2.8 fragments per pixel (beyond that nothing was measured).
pub fn auto_prefers_fragments(layers: u32, fragments_per_px: f64) -> bool {
    layers >= AUTO_MIN_LAYERS && fragments_per_px <= AUTO_MAX_FRAGMENTS_PER_PX
}

/// Recorded layers from which [`auto_prefers_fragments`] takes fragments (break-even at 6).
pub const AUTO_MIN_LAYERS: u32 = 7;
/// The most fragments per pixel measured for the rule (the tuning city scenes: 2.5-2.8).
pub const AUTO_MAX_FRAGMENTS_PER_PX: f64 = 3.0;

/// The store's size in bytes for `fragments` fragments, or the refusal when it exceeds the
/// settings' budget (or the device's largest storage-buffer binding).
pub fn fragment_store_bytes(gpu: &Gpu, settings: &PeelSettings, fragments: u64) -> Result<u64, PeelError> {
    let needed_bytes = fragments.saturating_mul(fragment_bytes(settings.normals));
    let range = gpu.properties().limits.max_storage_buffer_range as u64;
    let budget_bytes = settings.fragment_budget_bytes.min(range);
    if needed_bytes > budget_bytes {
        return Err(PeelError::FragmentBudget {
            fragments,
            needed_bytes,
            budget_bytes,
        });
    }
    Ok(needed_bytes)
}

crate::vk::gpu_block! {
    /// Host mirror of the push constants of the count and store passes: [`PeelParams`] for the
    /// vertex stage, then the fragment stage's `FragmentDrawParams`
    /// (include/fragments_draw_params.glsl).
    pub struct FragmentDrawParams {
        pub view_from_model: [[f32; 4]; 4],
        pub clip_scale: [f32; 4],
        pub clip_w: [f32; 2],
        pub relative_epsilon: f32,
        pub min_separation_world: f32,
        pub has_previous: i32,
        pub normal_cofactor: i32,
        pub _pad: [i32; 2],
        pub size_px: [i32; 2],
        pub capacity: u32,
        /// Up to the 128 bytes every device offers.
        pub _pad_end: u32,
    }
}

impl FragmentDrawParams {
    fn new(p: &PeelParams, size_px: (u32, u32), capacity: u32) -> Self {
        Self {
            view_from_model: p.view_from_model,
            clip_scale: p.clip_scale,
            clip_w: p.clip_w,
            relative_epsilon: p.relative_epsilon,
            min_separation_world: p.min_separation_world,
            has_previous: p.has_previous,
            normal_cofactor: p.normal_cofactor,
            _pad: [0; 2],
            size_px: [size_px.0 as i32, size_px.1 as i32],
            capacity,
            _pad_end: 0,
        }
    }
}

crate::vk::gpu_block! {
    /// Push constants of `fragments_scan.comp`.
    struct ScanPush {
        size_px: [i32; 2],
        phase: u32,
    }
}

crate::vk::gpu_block! {
    /// Push constants of `fragments_resolve.comp`.
    struct ResolvePush {
        size_px: [i32; 2],
        layer_count: i32,
        max_layers: i32,
        capacity: u32,
        reversed: i32,
        relative_epsilon: f32,
        min_separation_world: f32,
    }
}

/// Slots of the totals buffer (`fragments_scan.comp`, `fragments_resolve.comp`).
pub(crate) const TOTALS_BYTES: u64 = 8;

/// The buffers of one frame of the fragment generator (see include/fragments.glsl).
#[derive(Clone, Copy)]
pub(crate) struct FragmentTargets<'a> {
    pub counts: &'a Buffer,
    pub offsets: &'a Buffer,
    /// One word per G-buffer row.
    pub rows: &'a Buffer,
    /// The per-pixel cursors and the store; `None` in a frame that only counts (it peels, and
    /// sizes later frames' stores).
    pub store: Option<(&'a Buffer, &'a Buffer)>,
    /// Host-visible: [0] the frame's fragments, [1] pixels left incomplete.
    pub totals: &'a Buffer,
    /// Host-visible: covered pixels per layer, up to `max_layers`.
    pub coverage: &'a Buffer,
}

/// Usage of the per-pixel buffers: storage, cleared by fills.
pub(crate) const PIXEL_BUFFER_USAGE: vk::BufferUsageFlags = vk::BufferUsageFlags::from_raw(
    vk::BufferUsageFlags::STORAGE_BUFFER.as_raw() | vk::BufferUsageFlags::TRANSFER_DST.as_raw(),
);

/// Usage of a layer the resolve writes (and the peel may draw into on another frame).
pub(crate) const FRAGMENT_LAYER_USAGE: vk::ImageUsageFlags =
    vk::ImageUsageFlags::from_raw(LAYER_USAGE.as_raw() | vk::ImageUsageFlags::STORAGE.as_raw());

/// What the passes of one frame share.
pub(crate) struct FragmentPass<'a> {
    count: &'a GraphicsPipeline,
    store: &'a GraphicsPipeline,
    resolve: &'a ComputePipeline<ResolvePush>,
    geometry: &'a PeelGeometry<'a>,
    pushes: Vec<FragmentDrawParams>,
    size: (u32, u32),
    capacity: u32,
    reversed: bool,
    settings: PeelSettings,
}

/// The fragment generator's pipelines for one vertex layout.
pub struct FragmentPeeler {
    layout: VertexLayout,
    /// The peel's vertex stage reduced to the position (the same expression).
    count: GraphicsPipeline,
    /// [with normals, depth only], through the peel's own vertex stages.
    store: [GraphicsPipeline; 2],
    scan: ComputePipeline<ScanPush>,
    resolve: [ComputePipeline<ResolvePush>; 2],
}

impl FragmentPeeler {
    /// Pipelines for the crate's own meshes ([`super::GpuMesh`], [`VertexLayout::CRATE`]).
    pub fn new(gpu: &Gpu) -> Result<Self, PeelError> {
        Self::for_layout(gpu, &VertexLayout::CRATE)
    }

    /// Pipelines that read vertices laid out as `layout`.
    pub fn for_layout(gpu: &Gpu, layout: &VertexLayout) -> Result<Self, PeelError> {
        layout.validate(gpu)?;
        let make = |vertex_shader, normals: bool, fragment_shader| {
            GraphicsPipeline::new::<FragmentDrawParams>(
                gpu,
                &GraphicsDesc {
                    vertex_shader,
                    fragment_shader,
                    vertex_stride_bytes: layout.stride_bytes,
                    vertex_attributes: layout.attributes(normals, false),
                    color_formats: Vec::new(),
                    depth_format: vk::Format::UNDEFINED,
                    depth_compare: vk::CompareOp::ALWAYS,
                },
            )
        };
        // The peel's own vertex stages (DepthPeeler::for_layout).
        let with_normals = match layout.normal {
            Some(_) => "peel.vert",
            None => "peel_face_normal.vert",
        };
        Ok(Self {
            layout: *layout,
            count: make("fragments_count.vert", false, "fragments_count.frag")?,
            store: [
                make(with_normals, true, "fragments_store.frag")?,
                make("peel_depth_only.vert", false, "fragments_store_depth_only.frag")?,
            ],
            scan: ComputePipeline::new(gpu, "fragments_scan.comp")?,
            resolve: [
                ComputePipeline::new(gpu, "fragments_resolve.comp")?,
                ComputePipeline::new(gpu, "fragments_resolve_depth_only.comp")?,
            ],
        })
    }

    /// The vertex layout the pipelines read.
    pub fn layout(&self) -> &VertexLayout {
        &self.layout
    }

    /// Checks `geometry` against the device and these pipelines and prepares what the passes of
    /// a `size` G-buffer with a store of `capacity` fragments share; records nothing.
    pub(crate) fn pass<'a>(
        &'a self,
        gpu: &Gpu,
        geometry: &'a PeelGeometry<'a>,
        camera: &Camera,
        settings: &PeelSettings,
        size: (u32, u32),
        capacity: u64,
    ) -> Result<FragmentPass<'a>, PeelError> {
        if geometry.layout != self.layout {
            return Err(InputError::LayoutMismatch {
                peeler: self.layout,
                geometry: geometry.layout,
            }
            .into());
        }
        geometry.validate(gpu)?;
        let capacity = u32::try_from(capacity).map_err(|_| PeelError::FragmentBudget {
            fragments: capacity,
            needed_bytes: capacity.saturating_mul(fragment_bytes(settings.normals)),
            budget_bytes: settings.fragment_budget_bytes,
        })?;
        let aspect = size.0 as f32 / size.1 as f32;
        let base = PeelParams::new(camera, aspect, settings, false);
        let variant = (!settings.normals) as usize;
        Ok(FragmentPass {
            count: &self.count,
            store: &self.store[variant],
            resolve: &self.resolve[variant],
            geometry,
            pushes: geometry
                .push_constants(&base, camera)
                .iter()
                .map(|p| FragmentDrawParams::new(p, size, capacity))
                .collect(),
            size,
            capacity,
            reversed: reversed_depth(camera),
            settings: *settings,
        })
    }

    /// One rasterisation of every draw of `pass` through `pipeline` with `set`.
    fn draw(
        rec: &mut Recorder<'_>,
        pass: &FragmentPass<'_>,
        pipeline: &GraphicsPipeline,
        set: &crate::vk::DescriptorSet<'_>,
    ) -> Result<(), PeelError> {
        let items: Vec<DrawItem> = pass
            .geometry
            .draws
            .iter()
            .zip(&pass.pushes)
            .map(|(d, push)| DrawItem {
                push: bytemuck::bytes_of(push),
                first_index: d.first_index,
                index_count: d.index_count,
                vertex_offset: d.vertex_offset,
            })
            .collect();
        rec.draw_indexed(&Draw {
            pipeline,
            set,
            colors: &[],
            depth: None,
            extent_px: pass.size,
            vertices: pass.geometry.vertices,
            indices: pass.geometry.indices,
            index_type: pass.geometry.index_type,
            items: &items,
        })?;
        Ok(())
    }

    /// Passes 1 and 2: clears the counters, counts every fragment per pixel and sums them up;
    /// the frame's fragment total lands in `t.totals`.
    pub(crate) fn record_count(
        &self,
        rec: &mut Recorder<'_>,
        pass: &FragmentPass<'_>,
        t: &FragmentTargets<'_>,
    ) -> Result<(), PeelError> {
        rec.fill_buffer(t.counts, 0);
        rec.fill_buffer(t.totals, 0);
        let set = pass.count.descriptor_set(&[Bound::StorageBuffer(t.counts)])?;
        Self::draw(rec, pass, pass.count, &set)?;
        self.record_scan(rec, pass, t)
    }

    fn record_scan(
        &self,
        rec: &mut Recorder<'_>,
        pass: &FragmentPass<'_>,
        t: &FragmentTargets<'_>,
    ) -> Result<(), PeelError> {
        let set = self.scan.descriptor_set(&[
            Bound::StorageBuffer(t.counts),
            Bound::StorageBuffer(t.offsets),
            Bound::StorageBuffer(t.rows),
            Bound::StorageBuffer(t.totals),
        ])?;
        let push = |phase| ScanPush {
            size_px: [pass.size.0 as i32, pass.size.1 as i32],
            phase,
        };
        // One invocation per row, then one for the row totals.
        rec.dispatch(&self.scan, &set, &push(0), [pass.size.1, 1])?;
        rec.dispatch(&self.scan, &set, &push(1), [1, 1])?;
        Ok(())
    }

    /// Pass 3: every fragment into the store.
    pub(crate) fn record_store(
        &self,
        rec: &mut Recorder<'_>,
        pass: &FragmentPass<'_>,
        t: &FragmentTargets<'_>,
    ) -> Result<(), PeelError> {
        let (cursors, store) = t
            .store
            .ok_or_else(|| PeelError::InvalidSettings("the fragment store was not planned".into()))?;
        rec.fill_buffer(cursors, 0);
        let set = pass.store.descriptor_set(&[
            Bound::StorageBuffer(t.counts),
            Bound::StorageBuffer(t.offsets),
            Bound::StorageBuffer(t.rows),
            Bound::StorageBuffer(cursors),
            Bound::StorageBuffer(store),
        ])?;
        Self::draw(rec, pass, pass.store, &set)
    }

    /// Pass 4: the layers from the stored fragments (`layers`, front to back; every layer up
    /// to `pass.settings.max_layers` is counted into `t.coverage`, which the caller clears).
    pub(crate) fn record_resolve(
        &self,
        rec: &mut Recorder<'_>,
        pass: &FragmentPass<'_>,
        t: &FragmentTargets<'_>,
        layers: &[LayerRef<'_>],
    ) -> Result<(), PeelError> {
        let (cursors, store) = t
            .store
            .ok_or_else(|| PeelError::InvalidSettings("the fragment store was not planned".into()))?;
        let first = layers
            .first()
            .ok_or_else(|| PeelError::InvalidSettings("no layer to resolve into".into()))?;
        if layers.len() > MAX_LAYERS as usize
            || layers.iter().any(|l| l.normal.is_some() != pass.settings.normals)
        {
            return Err(PeelError::InvalidSettings(format!(
                "{} layers ({} normals) for a resolve of at most {MAX_LAYERS} (normals: {})",
                layers.len(),
                layers.iter().filter(|l| l.normal.is_some()).count(),
                pass.settings.normals
            )));
        }
        let mut bound = vec![
            Bound::StorageBuffer(t.counts),
            Bound::StorageBuffer(t.offsets),
            Bound::StorageBuffer(t.rows),
            Bound::StorageBuffer(cursors),
            Bound::StorageBuffer(store),
            Bound::StorageBuffer(t.coverage),
            Bound::StorageBuffer(t.totals),
        ];
        let slot = |k: usize| layers.get(k).unwrap_or(first);
        for k in 0..MAX_LAYERS as usize {
            bound.push(Bound::StorageImage(slot(k).depth));
        }
        if pass.settings.normals {
            for k in 0..MAX_LAYERS as usize {
                let normal = slot(k)
                    .normal
                    .ok_or_else(|| PeelError::InvalidSettings("a layer without its normal".into()))?;
                bound.push(Bound::StorageImage(normal));
            }
        }
        let set = pass.resolve.descriptor_set(&bound)?;
        let push = ResolvePush {
            size_px: [pass.size.0 as i32, pass.size.1 as i32],
            layer_count: layers.len() as i32,
            max_layers: pass.settings.max_layers as i32,
            capacity: pass.capacity,
            reversed: pass.reversed as i32,
            relative_epsilon: super::RELATIVE_EPSILON,
            min_separation_world: pass.settings.min_separation,
        };
        rec.dispatch(pass.resolve, &set, &push, [pass.size.0, pass.size.1])?;
        Ok(())
    }

    /// Makes up to `settings.max_layers` layers of a crate mesh from its fragments: the peel's
    /// layers ([`super::DepthPeeler::peel`]) from two rasterisations. Two submissions: the
    /// host reads the fragment count back to size the store exactly.
    pub fn generate(
        &self,
        gpu: &Gpu,
        mesh: &super::GpuMesh,
        camera: &Camera,
        width: u32,
        height: u32,
        settings: &PeelSettings,
    ) -> Result<LayeredGBuffer, PeelError> {
        let draws = [mesh.draw()];
        self.generate_geometry(gpu, &mesh.geometry(&draws), camera, width, height, settings)
    }

    /// [`FragmentPeeler::generate`] of any geometry (an engine's buffers and draws). Refuses a
    /// store over the budget ([`PeelError::FragmentBudget`]) before it is made.
    pub fn generate_geometry(
        &self,
        gpu: &Gpu,
        geometry: &PeelGeometry<'_>,
        camera: &Camera,
        width: u32,
        height: u32,
        settings: &PeelSettings,
    ) -> Result<LayeredGBuffer, PeelError> {
        check_size(gpu, settings, width, height)?;
        let pixels = width as u64 * height as u64;
        let buffer =
            |bytes: u64, usage, location, name: &str| Buffer::new(gpu, bytes.max(4), usage, location, name);
        let per_pixel = |name: &str| buffer(4 * pixels, PIXEL_BUFFER_USAGE, MemoryLocation::GpuOnly, name);
        let (counts, offsets, cursors) = (
            per_pixel("fragment counts")?,
            per_pixel("fragment offsets")?,
            per_pixel("fragment cursors")?,
        );
        let rows = buffer(
            4 * height as u64,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuOnly,
            "fragment rows",
        )?;
        let readback = vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST;
        let totals = buffer(
            TOTALS_BYTES,
            readback,
            MemoryLocation::GpuToCpu,
            "fragment totals",
        )?;
        let coverage = buffer(
            4 * MAX_LAYERS as u64,
            readback,
            MemoryLocation::GpuToCpu,
            "fragment coverage",
        )?;
        let timer = GpuTimer::new(gpu, 1)?;
        let mut gbuffer_ms = 0.0;
        let mut targets = FragmentTargets {
            counts: &counts,
            offsets: &offsets,
            rows: &rows,
            store: None,
            totals: &totals,
            coverage: &coverage,
        };
        let counting = self.pass(gpu, geometry, camera, settings, (width, height), 0)?;
        timer.reset();
        gpu.submit_with(|rec| {
            rec.begin_region(&timer, "fragment count")?;
            self.record_count(rec, &counting, &targets)?;
            rec.end_region(&timer, "fragment count")?;
            rec.declare(&[Use::Buffer(&totals, Access::HOST_READ)]);
            Ok::<(), PeelError>(())
        })?;
        gbuffer_ms += timer.read()?.first().map_or(0.0, |t| t.ms);
        let fragments = super::read_counts(&totals, 1)?[0];
        let store_bytes = fragment_store_bytes(gpu, settings, fragments)?;
        let store = buffer(
            store_bytes,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuOnly,
            "fragment store",
        )?;
        targets.store = Some((&cursors, &store));
        let image = |format, name: &str| {
            Image::new(
                gpu,
                &ImageDesc::single_layer(format, width, height, FRAGMENT_LAYER_USAGE),
                name,
            )
        };
        let mut layers = Vec::with_capacity(settings.max_layers as usize);
        for _ in 0..settings.max_layers {
            layers.push(Layer {
                depth: image(DEPTH_FORMAT, "fragment layer depth")?,
                normal: match settings.normals {
                    true => Some(image(NORMAL_FORMAT, "fragment layer normal")?),
                    false => None,
                },
            });
        }
        let storing = self.pass(gpu, geometry, camera, settings, (width, height), fragments)?;
        timer.reset();
        gpu.submit_with(|rec| {
            rec.fill_buffer(&coverage, 0);
            rec.begin_region(&timer, "fragment store")?;
            let refs: Vec<LayerRef> = layers.iter().map(Layer::as_ref).collect();
            self.record_store(rec, &storing, &targets)?;
            self.record_resolve(rec, &storing, &targets, &refs)?;
            rec.end_region(&timer, "fragment store")?;
            rec.declare(&[
                Use::Buffer(&totals, Access::HOST_READ),
                Use::Buffer(&coverage, Access::HOST_READ),
            ]);
            Ok::<(), PeelError>(())
        })?;
        gbuffer_ms += timer.read()?.first().map_or(0.0, |t| t.ms);
        let incomplete_px = super::read_counts(&totals, 2)?[1];
        if incomplete_px > 0 {
            return Err(PeelError::FragmentsIncomplete {
                incomplete_px,
                fragments,
                capacity: fragments,
            });
        }
        let counts = super::read_counts(&coverage, settings.max_layers as usize)?;
        // As the peel reports them: every layer with coverage, then the empty probe if the
        // scene ran out before max_layers.
        let present = counts.iter().take_while(|&&c| c > 0).count();
        layers.truncate(present);
        let coverage_px = counts[..(present + 1).min(counts.len())].to_vec();
        Ok(LayeredGBuffer {
            width,
            height,
            layers,
            coverage_px,
            gbuffer_ms,
        })
    }
}

/// The blocks' places in their shaders, for the crate's block test.
#[cfg(test)]
pub(crate) const BLOCKS: &[crate::vk::BlockEntry] = &[
    crate::vk::BlockEntry::push::<FragmentDrawParams>(
        "FragmentDrawParams",
        &[
            "peel.vert",
            "fragments_count.vert",
            "fragments_count.frag",
            "fragments_store.frag",
            "fragments_store_depth_only.frag",
        ],
    ),
    crate::vk::BlockEntry::push::<ScanPush>("FragmentScanParams", &["fragments_scan.comp"]),
    crate::vk::BlockEntry::push::<ResolvePush>(
        "FragmentResolveParams",
        &["fragments_resolve.comp", "fragments_resolve_depth_only.comp"],
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generator_names_round_trip() {
        for g in [
            LayerGenerator::Peel,
            LayerGenerator::Fragments,
            LayerGenerator::Auto,
        ] {
            assert_eq!(LayerGenerator::parse(g.name()), Some(g));
        }
        assert_eq!(LayerGenerator::parse("depth"), None);
    }
}
