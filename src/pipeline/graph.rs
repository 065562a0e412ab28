//! One frame as declarations: from the pipeline's description and the layers this frame
//! records, the passes in recording order, every resource they use, and what a full-featured
//! frame would have that this one leaves out, with the reason. `record.rs` executes exactly
//! these passes on exactly these resources; the frame plan prints them.

use super::directional::{self as dir, FrameImages, TermImages};
use super::generator::{self, FragmentIds, FrameGenerator};
use super::resources::{BufferId, Declarations, ImageId, Lifetime};
use super::{InputDesc, OutputDesc, PipelineDesc, Resolution};
use crate::ao::tile_classify::{
    tile_buffer_bytes, tile_grid, DISPATCH_BUFFER_BYTES, DISPATCH_USAGE, TILES_USAGE,
};
use crate::ao::{AoParams, AoSettings, TileLists, OUTPUT_USAGE, PARAMS_USAGE};
use crate::dual::{half_size, DualSettings, HALF_USAGE};
use crate::engine::DirectionalOutput;
use crate::peel::{
    LayerGenerator, DEPTH_FORMAT, FRAGMENT_LAYER_USAGE, LAYER_USAGE, MAX_LAYERS, NORMAL_FORMAT,
    ZBUFFER_FORMAT,
};
use crate::temporal::HISTORY_USAGE;
use crate::vk::ash::vk;
use crate::vk::{ImageDesc, MemoryLocation};

/// Something a full-featured frame would have that this one does not.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LeftOut {
    pub what: String,
    pub why: String,
}

/// Which timing region a pass belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    GBuffer,
    Ao,
    Temporal,
    Output,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::GBuffer => "gbuffer",
            Stage::Ao => "ao",
            Stage::Temporal => "temporal",
            Stage::Output => "output",
        }
    }
}

/// One G-buffer layer's images.
#[derive(Clone, Copy, Debug)]
pub struct LayerIds {
    pub depth: ImageId,
    pub normal: Option<ImageId>,
    /// The peel's albedo of the layer (SSDO only).
    pub albedo: Option<ImageId>,
}

/// The tile lists of one AO term.
#[derive(Clone, Copy, Debug)]
pub struct TileIds {
    pub tiles: BufferId,
    pub dispatch: BufferId,
    pub single_params: BufferId,
    pub grid: (u32, u32),
}

/// What one AO term (one kernel over one G-buffer) writes.
#[derive(Clone, Copy, Debug)]
pub struct TermIds {
    pub image: ImageId,
    pub params: BufferId,
    pub blur_scratch: Option<ImageId>,
    pub tiles: Option<TileIds>,
    /// Bent normals and SSDO where the frame computes them.
    pub directional: Option<TermImages>,
}

/// Which G-buffer a term reads and with which settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TermKind {
    /// Full resolution, the method's settings.
    Full,
    /// Dual resolution's half-resolution, large-radius term.
    Large,
    /// Dual resolution's full-resolution, small-radius term.
    Small,
}

/// What a pass does; `record.rs` matches on it.
#[derive(Clone, Copy, Debug)]
pub enum PassKind {
    /// The engine's depth (and normals) into layer 0.
    Import,
    /// Depth peeling of this frame's layers, each followed by its coverage count.
    Peel,
    /// The fragment generator's count of every fragment per pixel and its prefix sum.
    FragmentCount,
    /// Every fragment into the store.
    FragmentStore,
    /// The peel's layers resolved per pixel from the stored fragments, with their coverage.
    FragmentResolve,
    /// Every layer to half resolution.
    Downsample,
    /// An AO kernel (with its tile classification and blur where planned).
    Term(TermKind, TermIds),
    /// Joint bilateral upsample and combination of the two dual terms.
    Upsample,
    Temporal,
    /// k_A into the engine's image.
    Output,
    /// Bent normals or SSDO radiance into the engine's image.
    DirectionalOutput(DirectionalOutput),
}

/// One pass of the frame, in recording order.
#[derive(Clone, Debug)]
pub struct Pass {
    pub name: &'static str,
    pub shaders: &'static str,
    /// Invocation extent in pixels (per layer for the peel).
    pub extent: (u32, u32),
    /// Dispatches or draws it records (peel: one draw pass per layer; a tiled kernel: one
    /// per tile list).
    pub repeats: u32,
    pub stage: Stage,
    pub kind: PassKind,
    /// Sub-passes it records besides its own (tile classification, blur), for the plan.
    pub also: Vec<(&'static str, &'static str, (u32, u32), u32)>,
}

/// The peel's own resources.
#[derive(Clone, Debug)]
pub struct PeelIds {
    /// The peel's draws' z-buffer and layer 0's "previous layer" (none in a fragment frame).
    pub zbuffer: Option<ImageId>,
    pub placeholder: Option<ImageId>,
    /// One coverage buffer per frame in flight.
    pub coverage: Vec<BufferId>,
}

/// Dual resolution's resources besides its two terms.
#[derive(Clone, Debug)]
pub struct DualIds {
    pub half: Vec<LayerIds>,
    /// Layer 0's half-resolution normal, or a 1x1 placeholder without normals.
    pub half_normal: ImageId,
    pub out: ImageId,
}

/// The temporal filter's two history slots.
#[derive(Clone, Copy, Debug)]
pub struct SlotIds {
    pub ao: ImageId,
    pub depth: ImageId,
    pub normal: ImageId,
    pub count: ImageId,
}

/// One frame: resources, passes, what is left out.
#[derive(Clone, Debug)]
pub struct FrameGraph {
    pub decls: Declarations,
    pub passes: Vec<Pass>,
    pub left_out: Vec<LeftOut>,
    /// G-buffer layers the frame records (peel) or imports.
    pub layers: u32,
    /// The crate's own layers (empty for a caller's G-buffer).
    pub gbuffer: Vec<LayerIds>,
    pub peel: Option<PeelIds>,
    /// The layer generator of a peeled frame, and the fragment generator's resources.
    pub generator: Option<FrameGenerator>,
    pub fragments: Option<FragmentIds>,
    pub dual: Option<DualIds>,
    pub history: Option<[SlotIds; 2]>,
    /// The AO result before temporal filtering.
    pub ao: ImageId,
    /// The frame's bent normals, SSDO radiance and direct light, those it computes.
    pub directional: FrameImages,
}

/// Usage of the imported layer 0: written by the import, read by the kernels and the blur,
/// read back by tests.
const IMPORT_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::STORAGE.as_raw()
        | vk::ImageUsageFlags::SAMPLED.as_raw()
        | vk::ImageUsageFlags::TRANSFER_SRC.as_raw(),
);

/// Usage of the peel's placeholder: cleared, then bound (never read) as layer 0's "previous
/// layer".
const PLACEHOLDER_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::SAMPLED.as_raw() | vk::ImageUsageFlags::TRANSFER_DST.as_raw(),
);

/// Usage of the blur's ping-pong image (written as storage, read as sampled).
const BLUR_SCRATCH_USAGE: vk::ImageUsageFlags = crate::ao::blur::SCRATCH_USAGE;

fn image2d(format: vk::Format, w: u32, h: u32, usage: vk::ImageUsageFlags) -> ImageDesc {
    ImageDesc::single_layer(format, w, h, usage)
}

/// Whether the G-buffer carries normals.
pub fn has_normals(desc: &PipelineDesc) -> bool {
    match desc.input {
        InputDesc::Depth { .. } => true,
        InputDesc::Peel { peel, .. } => peel.normals,
        InputDesc::Layers { normals, .. } => normals,
    }
}

/// Why a frame runs at full resolution: not asked for, or too small for dual to pay.
fn dual_left_out_reason(desc: &PipelineDesc) -> String {
    match desc.resolution {
        Resolution::Auto(_) => format!(
            "automatic resolution: at {}x{} px the smaller side is below {} px, where dual \
             resolution was measured more than 10% less accurate than full (tuning scenes: \
             hbao 1.14x the RMSE at 320x240, 1.23x at 160x120)",
            desc.width,
            desc.height,
            super::DUAL_MIN_SIDE_PX
        ),
        _ => "dual resolution is off".into(),
    }
}

/// The frame of `desc` with `layers` G-buffer layers (1..=MAX_LAYERS), its layers made by
/// `generator` (a peeled input's; ignored for the others).
pub fn build(desc: &PipelineDesc, layers: u32, generator: &FrameGenerator) -> FrameGraph {
    let (w, h) = (desc.width, desc.height);
    let layers = layers.clamp(1, MAX_LAYERS);
    let normals = has_normals(desc);
    let mut g = Builder::default();
    input(&mut g, desc, layers, normals, generator);
    guard_band(&mut g, desc);
    let ao = &desc.ao;
    let (ao_image, directional) = match desc.resolved_resolution() {
        Resolution::Full | Resolution::Auto(_) => {
            let mut term = term(&mut g, "ao", "", (w, h), ao, layers, ao.blur.is_some());
            term.directional = dir::term_images(&mut g.decls, desc, TermKind::Full, "", (w, h));
            g.passes.push(term_pass(
                "ao",
                ao,
                (w, h),
                Stage::Ao,
                PassKind::Term(TermKind::Full, term),
            ));
            g.left_out.push(LeftOut {
                what: "half-resolution targets".into(),
                why: dual_left_out_reason(desc),
            });
            (term.image, dir::frame_images(desc, term.directional))
        }
        Resolution::Dual(d) => dual(&mut g, desc, &d, layers, normals),
    };
    dir::left_out(desc, &mut g.left_out);
    if ao.blur.is_none() {
        g.left_out.push(LeftOut {
            what: "blur targets".into(),
            why: "the blur is off".into(),
        });
    }
    match desc.temporal {
        Some(_) => temporal(&mut g, w, h, normals),
        None => g.left_out.push(LeftOut {
            what: "history".into(),
            why: "temporal filtering is off".into(),
        }),
    }
    if let OutputDesc::Engine { .. } = desc.output {
        g.passes.push(Pass {
            name: "output",
            shaders: "ao_output.vert/ao_output.frag",
            extent: (w, h),
            repeats: 1,
            stage: Stage::Output,
            kind: PassKind::Output,
            also: Vec::new(),
        });
    }
    for (output, _) in desc.outputs.engine.targets() {
        g.passes.push(Pass {
            name: output.name(),
            shaders: "ao_output.vert/directional_output.frag",
            extent: (w, h),
            repeats: 1,
            stage: Stage::Output,
            kind: PassKind::DirectionalOutput(output),
            also: Vec::new(),
        });
    }
    g.left_out.push(LeftOut {
        what: "AO work on sky pixels".into(),
        why: "every kernel writes 1 and returns where layer 0 is empty".into(),
    });
    FrameGraph {
        decls: g.decls,
        passes: g.passes,
        left_out: g.left_out,
        layers,
        gbuffer: g.gbuffer,
        peel: g.peel,
        generator: g.generator,
        fragments: g.fragments,
        dual: g.dual,
        history: g.history,
        ao: ao_image,
        directional,
    }
}

/// A frame while it is declared.
#[derive(Default)]
struct Builder {
    decls: Declarations,
    passes: Vec<Pass>,
    left_out: Vec<LeftOut>,
    gbuffer: Vec<LayerIds>,
    peel: Option<PeelIds>,
    generator: Option<FrameGenerator>,
    fragments: Option<FragmentIds>,
    dual: Option<DualIds>,
    history: Option<[SlotIds; 2]>,
}

fn input(g: &mut Builder, desc: &PipelineDesc, layers: u32, normals: bool, generator: &FrameGenerator) {
    let (w, h) = (desc.width, desc.height);
    // The layers cover the frame and its guard band.
    let (gw, gh) = desc.gbuffer_size();
    match desc.input {
        InputDesc::Depth { .. } => {
            let depth = g.decls.image(
                "depth layer 0",
                image2d(DEPTH_FORMAT, w, h, IMPORT_USAGE),
                "depth import",
                Lifetime::Frame,
            );
            let normal = g.decls.image(
                "normal layer 0",
                image2d(NORMAL_FORMAT, w, h, IMPORT_USAGE),
                "depth import",
                Lifetime::Frame,
            );
            g.gbuffer.push(LayerIds {
                depth,
                normal: Some(normal),
                albedo: None,
            });
            g.passes.push(Pass {
                name: "depth import",
                shaders: "depth_import.comp",
                extent: (w, h),
                repeats: 1,
                stage: Stage::GBuffer,
                kind: PassKind::Import,
                also: Vec::new(),
            });
            g.left_out.push(LeftOut {
                what: "deeper layers".into(),
                why: "a depth buffer holds one layer; peel the geometry for more".into(),
            });
        }
        InputDesc::Peel { peel, .. } => {
            let stores = generator.stores();
            let zbuffer = (!stores).then(|| {
                g.decls.image(
                    "peel z-buffer",
                    image2d(
                        ZBUFFER_FORMAT,
                        gw,
                        gh,
                        vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
                    ),
                    "peel",
                    Lifetime::Frame,
                )
            });
            // One texel: sampled by layer 0's draw but never read (see `peel`).
            let placeholder = (!stores).then(|| {
                g.decls.image(
                    "peel placeholder",
                    image2d(DEPTH_FORMAT, 1, 1, PLACEHOLDER_USAGE),
                    "peel",
                    Lifetime::Frame,
                )
            });
            // The same layers whichever generator a frame uses, so a switch keeps them.
            let layer_usage = match peel.generator {
                LayerGenerator::Peel => LAYER_USAGE,
                _ => FRAGMENT_LAYER_USAGE,
            };
            let writer = if stores { "fragment resolve" } else { "peel" };
            for k in 0..layers {
                let depth = g.decls.image(
                    format!("depth layer {k}"),
                    image2d(DEPTH_FORMAT, gw, gh, layer_usage),
                    writer,
                    Lifetime::Frame,
                );
                let normal = normals.then(|| {
                    g.decls.image(
                        format!("normal layer {k}"),
                        image2d(NORMAL_FORMAT, gw, gh, layer_usage),
                        writer,
                        Lifetime::Frame,
                    )
                });
                let albedo = dir::ssdo_active(desc).then(|| {
                    g.decls.image(
                        format!("albedo layer {k}"),
                        image2d(crate::ao::directional::ALBEDO_FORMAT, gw, gh, LAYER_USAGE),
                        "peel",
                        Lifetime::Frame,
                    )
                });
                g.gbuffer.push(LayerIds {
                    depth,
                    normal,
                    albedo,
                });
            }
            let coverage = (0..desc.frames_in_flight)
                .map(|i| {
                    g.decls.buffer(
                        format!("peel coverage {i}"),
                        4 * MAX_LAYERS as u64,
                        vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
                        MemoryLocation::GpuToCpu,
                        "peel",
                        Lifetime::Persistent,
                    )
                })
                .collect();
            g.peel = Some(PeelIds {
                zbuffer,
                placeholder,
                coverage,
            });
            g.fragments = generator::declare(
                &mut g.decls,
                &mut g.passes,
                &mut g.left_out,
                desc,
                &peel,
                generator,
            );
            g.generator = Some(generator.clone());
            if !stores {
                g.passes.push(Pass {
                    name: "peel",
                    shaders: "peel.vert/peel.frag + peel_count.comp",
                    extent: (gw, gh),
                    repeats: layers,
                    stage: Stage::GBuffer,
                    kind: PassKind::Peel,
                    also: Vec::new(),
                });
            }
            if layers < peel.max_layers {
                g.left_out.push(LeftOut {
                    what: format!("layers {layers}..{}", peel.max_layers - 1),
                    why: format!(
                        "the scene had {} layer(s) when last counted; one probe layer is kept to notice growth",
                        layers - 1
                    ),
                });
            }
            if !normals {
                g.left_out.push(LeftOut {
                    what: "normal buffers".into(),
                    why: format!("{} reads no normals", desc.ao.method.name()),
                });
            }
        }
        InputDesc::Layers { .. } => {}
    }
}

/// Why a frame has no guard band, where it has none.
fn guard_band(g: &mut Builder, desc: &PipelineDesc) {
    if desc.guard_px() > 0 {
        return;
    }
    let why = match (&desc.input, desc.guard_band) {
        (InputDesc::Depth { .. }, super::GuardBand::Px(_) | super::GuardBand::Auto) => {
            "an engine depth buffer holds no pixels beyond the frame"
        }
        _ => "it is off: occluders beyond the frame are not seen",
    };
    g.left_out.push(LeftOut {
        what: "guard band".into(),
        why: why.into(),
    });
}

/// The pass of an AO term, with its tile classification and blur as sub-passes.
fn term_pass(name: &'static str, ao: &AoSettings, extent: (u32, u32), stage: Stage, kind: PassKind) -> Pass {
    let PassKind::Term(_, ids) = kind else {
        unreachable!("term_pass is only called with a term")
    };
    let mut also = Vec::new();
    if ids.tiles.is_some() {
        also.push((
            "tile classify",
            "tile_classify.comp",
            tile_grid(extent.0, extent.1),
            2,
        ));
    }
    if ids.blur_scratch.is_some() {
        also.push(("blur", "blur.comp", extent, 2));
    }
    let variant = match ids.directional {
        None => crate::ao::Variant::Ao,
        Some(TermImages { ssdo: None, .. }) => crate::ao::Variant::BentNormals,
        Some(_) => crate::ao::Variant::Ssdo,
    };
    Pass {
        name,
        shaders: ao.method.variant_shader(variant).unwrap_or(ao.method.shader()),
        extent,
        repeats: 1 + ids.tiles.is_some() as u32,
        stage,
        kind,
        also,
    }
}

/// Declares one AO term's resources at `size`; `label` tells the terms of dual resolution
/// apart in the names.
fn term(
    g: &mut Builder,
    image_name: &str,
    label: &str,
    (w, h): (u32, u32),
    ao: &AoSettings,
    layers: u32,
    blur: bool,
) -> TermIds {
    let image = g.decls.image(
        image_name,
        image2d(vk::Format::R32_SFLOAT, w, h, OUTPUT_USAGE),
        "ao",
        Lifetime::Frame,
    );
    let params = g.decls.buffer(
        format!("ao params{label}"),
        AoParams::SIZE_BYTES as u64,
        PARAMS_USAGE,
        MemoryLocation::GpuOnly,
        "ao",
        Lifetime::Frame,
    );
    let blur_scratch = blur.then(|| {
        g.decls.image(
            format!("blur scratch{label}"),
            image2d(vk::Format::R32_SFLOAT, w, h, BLUR_SCRATCH_USAGE),
            "blur",
            Lifetime::Frame,
        )
    });
    let tiles = tiles(g, label, (w, h), ao.tiles, layers);
    TermIds {
        image,
        params,
        blur_scratch,
        tiles,
        directional: None,
    }
}

/// Tile lists for a kernel over `w` x `h` that reads `layers` layers, where the rule uses them
/// (src/ao/tile_classify.rs); the reason where it does not.
fn tiles(g: &mut Builder, label: &str, (w, h): (u32, u32), rule: TileLists, layers: u32) -> Option<TileIds> {
    if rule == TileLists::Off {
        return None;
    }
    if layers < 2 {
        g.left_out.push(LeftOut {
            what: format!("tile lists{label}"),
            why: format!("the kernel reads {layers} layer(s): no deeper-layer work to leave out"),
        });
        return None;
    }
    if !rule.used(w, h, layers) {
        let (tx, ty) = tile_grid(w, h);
        g.left_out.push(LeftOut {
            what: format!("tile lists{label}"),
            why: format!(
                "{} tiles, below the {} from which they save more than their fixed cost",
                tx * ty,
                crate::ao::tile_classify::AUTO_MIN_TILES
            ),
        });
        return None;
    }
    let buffer = |g: &mut Builder, name: String, bytes, usage| {
        g.decls.buffer(
            name,
            bytes,
            usage,
            MemoryLocation::GpuOnly,
            "tile classify",
            Lifetime::Frame,
        )
    };
    let tiles = buffer(
        g,
        format!("ao tile lists{label}"),
        tile_buffer_bytes(w, h),
        TILES_USAGE,
    );
    let dispatch = buffer(
        g,
        format!("ao tile dispatch{label}"),
        DISPATCH_BUFFER_BYTES,
        DISPATCH_USAGE,
    );
    let single_params = buffer(
        g,
        format!("ao params (single-layer tiles){label}"),
        AoParams::SIZE_BYTES as u64,
        PARAMS_USAGE,
    );
    g.left_out.push(LeftOut {
        what: format!("deeper-layer AO work outside the multi-layer tiles{label}"),
        why: "8x8 tiles whose kernel reach holds no second layer read layer 0 only (tile lists, indirect dispatch)"
            .into(),
    });
    g.left_out.push(LeftOut {
        what: format!("AO work on sky-only tiles{label}"),
        why: "8x8 tiles without a surface are in no tile list; the classification writes their AO of 1"
            .into(),
    });
    Some(TileIds {
        tiles,
        dispatch,
        single_params,
        grid: tile_grid(w, h),
    })
}

fn dual(
    g: &mut Builder,
    desc: &PipelineDesc,
    d: &DualSettings,
    layers: u32,
    normals: bool,
) -> (ImageId, FrameImages) {
    let (w, h) = (desc.width, desc.height);
    let (hw, hh) = (half_size(w), half_size(h));
    // The half-resolution layers keep half the guard band (an even count of pixels).
    let (gw, gh) = desc.gbuffer_size();
    let (ghw, ghh) = (half_size(gw), half_size(gh));
    let half: Vec<LayerIds> = (0..layers)
        .map(|k| LayerIds {
            depth: g.decls.image(
                format!("half depth layer {k}"),
                image2d(DEPTH_FORMAT, ghw, ghh, HALF_USAGE),
                "downsample",
                Lifetime::Frame,
            ),
            normal: None,
            albedo: None,
        })
        .collect();
    // Only layer 0's normal is read (by the kernels and the upsample); without normals the
    // downsample's normal binding gets one texel it never writes.
    let half_normal = match normals {
        true => g.decls.image(
            "half normal layer 0",
            image2d(NORMAL_FORMAT, ghw, ghh, HALF_USAGE),
            "downsample",
            Lifetime::Frame,
        ),
        false => g.decls.image(
            "half normal placeholder",
            image2d(NORMAL_FORMAT, 1, 1, HALF_USAGE),
            "downsample",
            Lifetime::Frame,
        ),
    };
    g.passes.push(Pass {
        name: "downsample",
        shaders: "downsample.comp",
        extent: (ghw, ghh),
        repeats: 1,
        stage: Stage::Ao,
        kind: PassKind::Downsample,
        also: Vec::new(),
    });
    let ao = &desc.ao;
    let large_settings = d.large_settings(ao);
    let mut large = term(
        g,
        "half ao",
        " (half resolution)",
        (hw, hh),
        &large_settings,
        layers,
        ao.blur.is_some(),
    );
    large.directional = dir::term_images(
        &mut g.decls,
        desc,
        TermKind::Large,
        " (half resolution)",
        (hw, hh),
    );
    g.passes.push(term_pass(
        "ao (large radius, half resolution)",
        &large_settings,
        (hw, hh),
        Stage::Ao,
        PassKind::Term(TermKind::Large, large),
    ));
    let small_settings = d.small_settings(ao);
    let small_layers = layers.min(d.small_layers.max(1));
    let mut small = term(
        g,
        "small-radius ao",
        " (full resolution)",
        (w, h),
        &small_settings,
        small_layers,
        false,
    );
    small.directional = dir::term_images(&mut g.decls, desc, TermKind::Small, " (full resolution)", (w, h));
    g.passes.push(term_pass(
        "ao (small radius, full resolution)",
        &small_settings,
        (w, h),
        Stage::Ao,
        PassKind::Term(TermKind::Small, small),
    ));
    let out = g.decls.image(
        "ao",
        image2d(vk::Format::R32_SFLOAT, w, h, OUTPUT_USAGE),
        "upsample",
        Lifetime::Frame,
    );
    let directional = dir::upsample_images(&mut g.decls, desc);
    g.passes.push(Pass {
        name: "upsample",
        shaders: match dir::active(desc) {
            true => "upsample_directional.comp",
            false => "upsample.comp",
        },
        extent: (w, h),
        repeats: 1,
        stage: Stage::Ao,
        kind: PassKind::Upsample,
        also: Vec::new(),
    });
    g.dual = Some(DualIds {
        half,
        half_normal,
        out,
    });
    (out, directional)
}

fn temporal(g: &mut Builder, w: u32, h: u32, normals: bool) {
    let (nw, nh) = if normals { (w, h) } else { (1, 1) };
    let mut slot = |i: usize| {
        let mut image = |name: &str, format, (w, h): (u32, u32), usage| {
            g.decls.image(
                format!("history {name} {i}"),
                image2d(format, w, h, usage),
                "temporal",
                Lifetime::Persistent,
            )
        };
        SlotIds {
            // The AO slot is what a frame hands out: the usage of an AO output.
            ao: image("ao", vk::Format::R32_SFLOAT, (w, h), OUTPUT_USAGE),
            depth: image("depth", DEPTH_FORMAT, (w, h), HISTORY_USAGE),
            normal: image("normal", NORMAL_FORMAT, (nw, nh), HISTORY_USAGE),
            count: image("count", vk::Format::R32_SFLOAT, (w, h), HISTORY_USAGE),
        }
    };
    let slots = [slot(0), slot(1)];
    g.history = Some(slots);
    g.passes.push(Pass {
        name: "temporal",
        shaders: "temporal.comp",
        extent: (w, h),
        repeats: 1,
        stage: Stage::Temporal,
        kind: PassKind::Temporal,
        also: Vec::new(),
    });
}
