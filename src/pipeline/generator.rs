//! Which layer generator a peeled frame uses, and the fragment generator's part of the frame:
//! its resources and passes as declarations, their recording, and what the host learns from
//! each frame's counts when its slot comes round.
//!
//! The fragment store must hold every fragment of the frame, but a recorded frame cannot wait
//! for its own count: the store is sized from the newest count read back (frames in flight
//! ago), with headroom, and kept while it fits (so it is not remade every frame). A frame with
//! no count yet, or whose fragments exceed the budget, peels and counts its fragments, so the
//! next frames can size the store (or notice that the scene fits again). A frame whose
//! fragments outgrew its store leaves those pixels empty, is reported
//! ([`super::AoPipeline::fragment_overflow`]) and sizes the next store from its exact count;
//! [`super::AoPipeline::render`], which waits for its frame, records such a frame again by
//! peeling, so what it returns is always right.

use super::graph::{Pass, PassKind, Stage};
use super::resources::{BufferId, Declarations, Lifetime};
use super::{InputDesc, LeftOut, PipelineDesc};
use crate::peel::{
    auto_prefers_fragments, fragment_bytes, LayerGenerator, PeelSettings, AUTO_MAX_FRAGMENTS_PER_PX,
    AUTO_MIN_LAYERS, MAX_LAYERS, PIXEL_BUFFER_USAGE, TOTALS_BYTES,
};
use crate::vk::ash::vk;
use crate::vk::MemoryLocation;

/// Headroom of a store sized from a count read back: the fragments of a frame may grow by a
/// quarter before the store it was sized for overflows.
const HEADROOM_NUM: u64 = 5;
const HEADROOM_DEN: u64 = 4;
/// Fragments every store holds beyond the count, so that a nearly empty frame gets a store that
/// a few new surfaces do not overflow.
const MIN_SLACK_FRAGMENTS: u64 = 4096;
/// A store is kept while the count asks for at least 1/KEEP_OVERSIZE of it: it is not remade
/// every frame, nor kept at a size the scene left long ago.
const KEEP_OVERSIZE: u64 = 2;

/// What one peeled frame's layer generator is, and why.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct FrameGenerator {
    /// The setting (`PeelSettings::generator`).
    pub requested: LayerGenerator,
    /// What the frame runs: [`LayerGenerator::Peel`] or [`LayerGenerator::Fragments`].
    pub used: LayerGenerator,
    /// The frame counts its fragments (every fragment frame, and the peel frames that size a
    /// store for later frames).
    pub counts: bool,
    /// Fragments the store holds (0 without a store).
    pub capacity: u64,
    pub why: String,
}

impl FrameGenerator {
    fn peel(requested: LayerGenerator, counts: bool, why: String) -> Self {
        Self {
            requested,
            used: LayerGenerator::Peel,
            counts,
            capacity: 0,
            why,
        }
    }

    /// Whether the frame stores fragments (and resolves its layers from them).
    pub fn stores(&self) -> bool {
        self.used == LayerGenerator::Fragments
    }
}

/// A frame whose fragments did not all fit its store, as read back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FragmentOverflow {
    /// Its frame number ([`super::RecordedFrame::frame`]).
    pub frame: u64,
    /// Its fragments (counted in full) and the store's capacity.
    pub fragments: u64,
    pub capacity: u64,
    /// Pixels left empty because their fragments did not all fit.
    pub incomplete_px: u64,
}

/// What the host knows of the fragments, carried from frame to frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FragmentState {
    /// The fragment count of the newest frame read back, if that frame counted.
    pub total: Option<u64>,
    /// The store's capacity in fragments (0: none yet).
    pub capacity: u64,
    /// The newest frame read back that overflowed its store.
    pub overflow: Option<FragmentOverflow>,
    /// Fragments per pixel estimated from the newest peel's coverage (a lower bound: merged
    /// coincident surfaces and layers past the recorded ones are not in it).
    pub coverage_estimate: Option<f64>,
    /// The next frame peels whatever the setting says (a frame [`super::AoPipeline::render`]
    /// records again after an overflow).
    pub force_peel: bool,
}

/// The store's capacity for a frame whose newest count is `total`, given the current
/// `capacity`: kept while it holds the count with headroom and is not far oversized, else the
/// count with headroom rounded up to an eighth of its power of two. `None` when even `total`
/// does not fit `max_fragments` (the budget).
pub fn capacity_for(total: u64, capacity: u64, max_fragments: u64) -> Option<u64> {
    if total > max_fragments {
        return None;
    }
    let required = (total.saturating_mul(HEADROOM_NUM) / HEADROOM_DEN).saturating_add(MIN_SLACK_FRAGMENTS);
    let required = required.min(max_fragments);
    if capacity >= required && capacity <= required.saturating_mul(KEEP_OVERSIZE) {
        return Some(capacity);
    }
    let step = (required.next_power_of_two() / 8).max(1);
    Some(required.div_ceil(step).saturating_mul(step).min(max_fragments))
}

/// The generator of the next frame of `desc`, which records `layers` layers.
pub fn choose(
    desc: &PipelineDesc,
    layers: u32,
    state: &FragmentState,
    max_storage_bytes: u64,
) -> FrameGenerator {
    let InputDesc::Peel { peel, .. } = &desc.input else {
        return FrameGenerator::peel(LayerGenerator::Peel, false, "the input is not peeled".into());
    };
    let requested = peel.generator;
    if requested == LayerGenerator::Peel {
        return FrameGenerator::peel(requested, false, "the setting is peel".into());
    }
    if super::directional::ssdo_active(desc) {
        let why = "SSDO reads each layer's albedo, which only the peel writes".into();
        return FrameGenerator::peel(requested, false, why);
    }
    if state.force_peel {
        let why = "the frame is recorded again by peeling: its fragments overflowed the store".into();
        return FrameGenerator::peel(requested, true, why);
    }
    let (gw, gh) = desc.gbuffer_size();
    let pixels = (gw as u64 * gh as u64).max(1);
    let bytes = fragment_bytes(peel.normals);
    let budget_bytes = peel.fragment_budget_bytes.min(max_storage_bytes);
    let Some(total) = state.total else {
        // Nothing counted lately: count this frame while it peels, if fragments could win.
        // Before any peel's coverage, judged by the layer count alone.
        let estimate = state.coverage_estimate.unwrap_or(0.0);
        if requested == LayerGenerator::Auto && !auto_prefers_fragments(layers, estimate) {
            let how = match state.coverage_estimate {
                Some(_) => "estimated from the peel's coverage",
                None => "nothing counted yet",
            };
            return FrameGenerator::peel(requested, false, auto_peels(layers, estimate, how));
        }
        let why = "no fragment count read back yet: this frame peels and counts its fragments to size the \
                   store of the next frames"
            .into();
        return FrameGenerator::peel(requested, true, why);
    };
    let per_px = total as f64 / pixels as f64;
    if requested == LayerGenerator::Auto && !auto_prefers_fragments(layers, per_px) {
        return FrameGenerator::peel(requested, false, auto_peels(layers, per_px, "counted"));
    }
    let Some(capacity) = capacity_for(total, state.capacity, budget_bytes / bytes) else {
        let why = format!(
            "{total} fragments ({per_px:.1} per pixel) need {} bytes, over the {budget_bytes}-byte budget: \
             this frame peels, and counts its fragments to notice when they fit again",
            total.saturating_mul(bytes)
        );
        return FrameGenerator::peel(requested, true, why);
    };
    let mut why = format!(
        "{total} fragments ({per_px:.1} per pixel) counted {} frame(s) ago; a store of {capacity} ({} bytes)",
        desc.frames_in_flight,
        capacity * bytes
    );
    if requested == LayerGenerator::Auto {
        why = format!("auto: measured faster than peeling {layers} layer(s) at this depth; {why}");
    }
    if let Some(o) = state
        .overflow
        .filter(|o| o.capacity < capacity && o.fragments == total)
    {
        why.push_str(&format!(
            " (frame {} had {} fragments for a store of {}: {} pixel(s) were left empty and reported)",
            o.frame, o.fragments, o.capacity, o.incomplete_px
        ));
    }
    FrameGenerator {
        requested,
        used: LayerGenerator::Fragments,
        counts: true,
        capacity,
        why,
    }
}

fn auto_peels(layers: u32, per_px: f64, how: &str) -> String {
    format!(
        "auto: peeling {layers} layer(s) at {per_px:.1} fragments per pixel ({how}); fragments were measured \
         faster only from {AUTO_MIN_LAYERS} recorded layers on, up to {AUTO_MAX_FRAGMENTS_PER_PX} fragments per pixel"
    )
}

/// The fragment generator's resources of one frame.
#[derive(Clone, Debug)]
pub struct FragmentIds {
    /// One per frame in flight, host-visible: declared whenever the setting is not peel, so a
    /// frame's counts can be read when its slot comes round whatever later frames chose.
    pub totals: Vec<BufferId>,
    /// A frame that counts: the per-pixel counts and offsets, and the row sums.
    pub count: Option<CountIds>,
    /// A frame that stores: the per-pixel cursors and the store.
    pub store: Option<(BufferId, BufferId)>,
}

/// The count pass's buffers.
#[derive(Clone, Copy, Debug)]
pub struct CountIds {
    pub counts: BufferId,
    pub offsets: BufferId,
    pub rows: BufferId,
}

/// Declares the fragment generator's part of a frame of `desc` (a `size` G-buffer), if it has
/// one, with its passes and what the frame leaves out.
pub fn declare(
    decls: &mut Declarations,
    passes: &mut Vec<Pass>,
    left_out: &mut Vec<LeftOut>,
    desc: &PipelineDesc,
    peel: &PeelSettings,
    generator: &FrameGenerator,
) -> Option<FragmentIds> {
    if generator.requested == LayerGenerator::Peel {
        return None;
    }
    let totals = (0..desc.frames_in_flight)
        .map(|i| {
            decls.buffer(
                format!("fragment totals {i}"),
                TOTALS_BYTES,
                vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuToCpu,
                "fragment count",
                Lifetime::Persistent,
            )
        })
        .collect();
    if !generator.counts {
        left_out.push(LeftOut {
            what: "fragment count and store".into(),
            why: generator.why.clone(),
        });
        return Some(FragmentIds {
            totals,
            count: None,
            store: None,
        });
    }
    let (gw, gh) = desc.gbuffer_size();
    let pixels = gw as u64 * gh as u64;
    let mut per_pixel = |name: &str, written_by| {
        decls.buffer(
            name,
            4 * pixels,
            PIXEL_BUFFER_USAGE,
            MemoryLocation::GpuOnly,
            written_by,
            Lifetime::Frame,
        )
    };
    let counts = per_pixel("fragment counts", "fragment count");
    let offsets = per_pixel("fragment offsets", "fragment count");
    let rows = decls.buffer(
        "fragment row sums",
        4 * gh as u64,
        vk::BufferUsageFlags::STORAGE_BUFFER,
        MemoryLocation::GpuOnly,
        "fragment count",
        Lifetime::Frame,
    );
    passes.push(Pass {
        name: "fragment count",
        shaders: "fragments_count.vert/fragments_count.frag",
        extent: (gw, gh),
        repeats: 1,
        stage: Stage::GBuffer,
        kind: PassKind::FragmentCount,
        // One invocation per row, then one over the row sums.
        also: vec![("fragment scan", "fragments_scan.comp", (gh, 1), 2)],
    });
    let store = generator.stores().then(|| {
        let cursors = decls.buffer(
            "fragment cursors",
            4 * pixels,
            PIXEL_BUFFER_USAGE,
            MemoryLocation::GpuOnly,
            "fragment store",
            Lifetime::Frame,
        );
        let store = decls.buffer(
            "fragment store",
            (generator.capacity * fragment_bytes(peel.normals)).max(4),
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuOnly,
            "fragment store",
            Lifetime::Frame,
        );
        (cursors, store)
    });
    match store {
        Some(_) => {
            let (store_shaders, resolve_shader) = match peel.normals {
                true => ("peel.vert/fragments_store.frag", "fragments_resolve.comp"),
                false => (
                    "peel_depth_only.vert/fragments_store_depth_only.frag",
                    "fragments_resolve_depth_only.comp",
                ),
            };
            for (name, shaders, kind) in [
                ("fragment store", store_shaders, PassKind::FragmentStore),
                ("fragment resolve", resolve_shader, PassKind::FragmentResolve),
            ] {
                passes.push(Pass {
                    name,
                    shaders,
                    extent: (gw, gh),
                    repeats: 1,
                    stage: Stage::GBuffer,
                    kind,
                    also: Vec::new(),
                });
            }
            left_out.push(LeftOut {
                what: "peel passes and z-buffer".into(),
                why: format!(
                    "the fragment generator makes the layers from 2 rasterisations of the mesh ({})",
                    generator.why
                ),
            });
        }
        None => left_out.push(LeftOut {
            what: "fragment store".into(),
            why: generator.why.clone(),
        }),
    }
    Some(FragmentIds {
        totals,
        count: Some(CountIds {
            counts,
            offsets,
            rows,
        }),
        store,
    })
}

/// Layers a fragment frame counts into the coverage buffer: every layer the settings allow.
pub fn counted_layers(peel: &PeelSettings) -> u32 {
    peel.max_layers.min(MAX_LAYERS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn desc(generator: LayerGenerator, layers: u32) -> PipelineDesc {
        let ao = crate::ao::AoSettings::new(crate::ao::AoMethod::Gtao, crate::ao::Preset::Low, 1.0);
        let mut desc = PipelineDesc::for_mesh(100, 100, ao, layers);
        if let InputDesc::Peel { peel, .. } = &mut desc.input {
            peel.generator = generator;
        }
        desc
    }

    #[test]
    fn auto_follows_the_measured_rule_and_every_refusal_peels() {
        let counted = |per_px: f64| FragmentState {
            total: Some((per_px * 100.0 * 100.0) as u64),
            ..FragmentState::default()
        };
        let range = u64::MAX;
        let auto = LayerGenerator::Auto;
        // Below the measured break-even: peel, and no count.
        let g = choose(&desc(auto, 4), 4, &FragmentState::default(), range);
        assert_eq!((g.used, g.counts), (LayerGenerator::Peel, false), "{}", g.why);
        // Deep enough but nothing counted: peel and count.
        let g = choose(&desc(auto, 8), 8, &FragmentState::default(), range);
        assert_eq!((g.used, g.counts), (LayerGenerator::Peel, true), "{}", g.why);
        // Counted within the measured range: fragments, with room for the count.
        let g = choose(&desc(auto, 8), 8, &counted(1.0), range);
        assert_eq!(g.used, LayerGenerator::Fragments, "{}", g.why);
        assert!(g.capacity >= 10_000);
        // Beyond the measured range: the peel.
        let g = choose(
            &desc(auto, 8),
            8,
            &counted(AUTO_MAX_FRAGMENTS_PER_PX + 1.0),
            range,
        );
        assert_eq!((g.used, g.counts), (LayerGenerator::Peel, false), "{}", g.why);
        // Fragments asked for but over the budget: peel, keep counting, say why.
        let mut small = desc(LayerGenerator::Fragments, 4);
        if let InputDesc::Peel { peel, .. } = &mut small.input {
            peel.fragment_budget_bytes = 1000;
        }
        let g = choose(&small, 4, &counted(1.0), range);
        assert_eq!((g.used, g.counts), (LayerGenerator::Peel, true));
        assert!(g.why.contains("budget"), "{}", g.why);
        // The device's storage-buffer range caps the budget too.
        let g = choose(&desc(LayerGenerator::Fragments, 4), 4, &counted(1.0), 1000);
        assert_eq!(g.used, LayerGenerator::Peel, "{}", g.why);
    }

    #[test]
    fn the_store_keeps_its_size_while_it_fits() {
        let budget = 1 << 30;
        let first = capacity_for(100_000, 0, budget).expect("fits");
        assert!(first >= 100_000 * 5 / 4 + MIN_SLACK_FRAGMENTS, "{first}");
        // A little growth or shrinkage keeps the store.
        assert_eq!(capacity_for(101_000, first, budget), Some(first));
        assert_eq!(capacity_for(60_000, first, budget), Some(first));
        // Growth past the headroom or a scene far smaller remakes it.
        assert!(capacity_for(200_000, first, budget).expect("fits") > first);
        assert!(capacity_for(10_000, first, budget).expect("fits") < first);
        // The budget caps the headroom, and refuses a count it cannot hold.
        assert_eq!(capacity_for(900, 0, 1000), Some(1000));
        assert_eq!(capacity_for(1001, 0, 1000), None);
    }
}
