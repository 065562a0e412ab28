//! Recording one frame: the passes of the frame's graph, in order, on its resources.

use super::generator::{self, FragmentOverflow, FrameGenerator};
use super::graph::{self, FrameGraph, LayerIds, PassKind, Stage, TermIds, TermKind};
use super::resources::{ImageId, Resources};
use super::{
    FrameInputs, FrameState, InputDesc, Passes, PipelineDesc, PipelineError, RecordedFrame, Resolution,
    Source, Timing,
};
use crate::ao::directional::{layer_slots, DirectionalPush};
use crate::ao::{AoSettings, DirectionalTargets, SsdoTargets, TermTargets, TileTargets};
use crate::dual::DirectionalUpsample;
use crate::engine::DirectionalOutput;
use crate::peel::{
    next_layer_count, read_counts, FragmentPass, FragmentTargets, GBufferView, LayerRef, MAX_LAYERS,
};
use crate::temporal::{accumulating_settings, HistorySlot};
use crate::vk::{Access, Gpu, Image, Recorder, Use};

/// The image that holds the last recorded frame's result.
pub(super) fn final_ao(graph: &FrameGraph, state: &FrameState) -> ImageId {
    match &graph.history {
        Some(slots) => slots[state.latest_slot].ao,
        None => graph.ao,
    }
}

fn layer_view<'a>(res: &'a Resources, ids: &LayerIds) -> LayerRef<'a> {
    LayerRef {
        depth: res.image(ids.depth),
        normal: ids.normal.map(|n| res.image(n)),
        albedo: ids.albedo.map(|a| res.image(a)),
    }
}

/// The crate's own layers of the current graph.
pub(super) fn gbuffer_view<'a>(
    desc: &PipelineDesc,
    graph: &FrameGraph,
    res: &'a Resources,
) -> GBufferView<'a> {
    let (width, height) = desc.gbuffer_size();
    GBufferView {
        width,
        height,
        guard_px: desc.guard_px(),
        layers: graph.gbuffer.iter().map(|ids| layer_view(res, ids)).collect(),
    }
}

/// A term's targets; `directional` its bent normals and SSDO targets where it computes them.
fn term_targets<'a>(
    res: &'a Resources,
    ids: &TermIds,
    directional: Option<DirectionalTargets<'a>>,
) -> TermTargets<'a> {
    TermTargets {
        image: res.image(ids.image),
        params: res.buffer(ids.params),
        blur_scratch: ids.blur_scratch.map(|i| res.image(i)),
        tiles: ids.tiles.map(|t| TileTargets {
            tiles: res.buffer(t.tiles),
            dispatch: res.buffer(t.dispatch),
            single_params: res.buffer(t.single_params),
            grid: t.grid,
        }),
        directional,
    }
}

/// The directional targets of a term of `kind`: its own images, and for SSDO every layer's
/// normal and albedo at full resolution (the half-resolution term reads them at twice its
/// texel coordinates).
fn directional_targets<'a>(
    desc: &PipelineDesc,
    res: &'a Resources,
    ids: &TermIds,
    kind: TermKind,
    full: &GBufferView<'a>,
    engine_direct: Option<&'a Image>,
    camera: &crate::camera::Camera,
) -> Result<Option<DirectionalTargets<'a>>, PipelineError> {
    let Some(images) = ids.directional else {
        return Ok(None);
    };
    let mut push = DirectionalPush::new(camera, &desc.outputs.lighting);
    let compose = kind == TermKind::Full;
    push.flags = [
        desc.outputs.bent_normals as i32,
        compose as i32,
        engine_direct.is_some() as i32,
        if kind == TermKind::Large { 2 } else { 1 },
    ];
    push.surface_size_px = [full.width as i32, full.height as i32];
    let ssdo = match images.ssdo {
        None => None,
        Some((ssdo, aux)) => {
            let missing = || PipelineError::InvalidInput("SSDO needs every layer's normal and albedo".into());
            let normals: Option<Vec<_>> = full.layers.iter().map(|l| l.normal).collect();
            let albedo: Option<Vec<_>> = full.layers.iter().map(|l| l.albedo).collect();
            let (normals, albedo) = (normals.ok_or_else(missing)?, albedo.ok_or_else(missing)?);
            match (layer_slots(&normals), layer_slots(&albedo)) {
                (Some(normals), Some(albedo)) => Some(SsdoTargets {
                    ssdo: res.image(ssdo),
                    aux: res.image(aux),
                    // Bound either way; read only when flags.z says it is the engine's.
                    direct0: engine_direct.unwrap_or(albedo[0]),
                    normals,
                    albedo,
                }),
                // No layer: the kernel clears its outputs without binding anything.
                _ => Some(SsdoTargets {
                    ssdo: res.image(ssdo),
                    aux: res.image(aux),
                    direct0: res.image(ssdo),
                    normals: Vec::new(),
                    albedo: Vec::new(),
                }),
            }
        }
    };
    Ok(Some(DirectionalTargets {
        bent: res.image(images.bent),
        ssdo,
        push,
    }))
}

/// The engine's direct light of layer 0, where the frame's source has one.
fn engine_direct<'a>(frame: &FrameInputs<'a>) -> Option<&'a Image> {
    match &frame.source {
        Source::Depth { surface: Some(s), .. } => s.direct_light.map(|d| d.image),
        _ => None,
    }
}

/// Reads the coverage of the slot this frame reuses (written `frames_in_flight` frames ago)
/// and returns the layers this frame records.
fn layers_this_frame(
    desc: &PipelineDesc,
    graph: &FrameGraph,
    res: &Resources,
    state: &mut FrameState,
    frame: &FrameInputs<'_>,
) -> Result<u32, PipelineError> {
    match (&desc.input, &frame.source) {
        (InputDesc::Depth { .. }, _) => Ok(1),
        (InputDesc::Layers { .. }, Source::Layers(view)) => {
            let layers = (view.layers.len() as u32).clamp(1, MAX_LAYERS);
            // The plan of the next frame expects the engine's layer count to stay.
            state.layers_next = layers;
            Ok(layers)
        }
        (InputDesc::Peel { .. }, _) => {
            let index = (state.frames % desc.frames_in_flight as u64) as usize;
            read_slot(desc, res, graph, index, state)?;
            Ok(state.layers_next)
        }
        _ => Err(PipelineError::InvalidInput(
            "the frame's source does not fit the input".into(),
        )),
    }
}

/// After the GPU has finished the last recorded frame: its coverage counts, and the layer count
/// they ask of the next frame.
pub(super) fn read_finished_coverage(
    desc: &PipelineDesc,
    graph: &FrameGraph,
    res: &Resources,
    state: &mut FrameState,
) -> Result<(), PipelineError> {
    let (InputDesc::Peel { .. }, Some(last)) = (&desc.input, state.frames.checked_sub(1)) else {
        return Ok(());
    };
    let index = (last % desc.frames_in_flight as u64) as usize;
    read_slot(desc, res, graph, index, state)
}

/// Reads coverage slot `index` (its frame must have finished) unless newer counts were read
/// already (after `render` waited, the slot of an older frame comes round later), and sets
/// the layer count of the next frame from it.
fn read_slot(
    desc: &PipelineDesc,
    res: &Resources,
    graph: &FrameGraph,
    index: usize,
    state: &mut FrameState,
) -> Result<(), PipelineError> {
    let (InputDesc::Peel { peel, .. }, Some(ids)) = (&desc.input, &graph.peel) else {
        return Ok(());
    };
    let slot = &state.coverage_slots[index];
    let Some((frame, recorded)) = slot.recorded else {
        return Ok(());
    };
    if state.coverage_frame.is_some_and(|newest| newest >= frame) {
        return Ok(());
    }
    let generator = slot.generator.clone();
    let counts = read_counts(res.buffer(ids.coverage[index]), recorded as usize)?;
    state.layers_next = next_layer_count(&counts, peel.max_layers);
    let (gw, gh) = desc.gbuffer_size();
    let pixels = (gw as u64 * gh as u64).max(1);
    // Layered surfaces per pixel: what the fragments are at least (merged coincident
    // surfaces aside), for a choice before any count.
    state.fragments.coverage_estimate = Some(counts.iter().sum::<u64>() as f64 / pixels as f64);
    state.coverage_px = Some(counts);
    state.coverage_frame = Some(frame);
    read_fragment_totals(res, graph, index, frame, generator.as_ref(), state)
}

/// The fragment count and incomplete pixels of the frame of slot `index`, where it counted.
fn read_fragment_totals(
    res: &Resources,
    graph: &FrameGraph,
    index: usize,
    frame: u64,
    generator: Option<&FrameGenerator>,
    state: &mut FrameState,
) -> Result<(), PipelineError> {
    let (Some(g), Some(ids)) = (generator, &graph.fragments) else {
        return Ok(());
    };
    if !g.counts {
        state.fragments.total = None;
        return Ok(());
    }
    let totals = read_counts(res.buffer(ids.totals[index]), 2)?;
    state.fragments.total = Some(totals[0]);
    if g.stores() && totals[1] > 0 {
        state.fragments.overflow = Some(FragmentOverflow {
            frame,
            fragments: totals[0],
            capacity: g.capacity,
            incomplete_px: totals[1],
        });
    }
    Ok(())
}

/// The AO settings of this frame: with temporal filtering the noise turns every frame and the
/// young history's frames keep the preset (see [`accumulating_settings`]).
fn frame_settings(desc: &PipelineDesc, state: &FrameState) -> AoSettings {
    match desc.temporal {
        Some(_) => accumulating_settings(&AoSettings {
            frame_index: state.history_frames,
            ..desc.ao
        }),
        None => desc.ao,
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn record_frame(
    gpu: &Gpu,
    rec: &mut Recorder<'_>,
    desc: &PipelineDesc,
    passes: &Passes,
    res: &mut Resources,
    graph: &mut FrameGraph,
    state: &mut FrameState,
    frame: &FrameInputs<'_>,
) -> Result<RecordedFrame, PipelineError> {
    let mut next = state.clone();
    let layers = layers_this_frame(desc, graph, res, &mut next, frame)?;
    let range = gpu.properties().limits.max_storage_buffer_range as u64;
    let chosen = generator::choose(desc, layers, &next.fragments, range);
    let new_graph = graph::build(desc, layers, &chosen);
    res.sync(gpu, &new_graph.decls, next.frames, desc.frames_in_flight)?;
    *graph = new_graph;
    if frame.camera_cut {
        next.history_camera = None;
        next.history_frames = 0;
    }
    let settings = frame_settings(desc, &next);
    // Everything that can be refused is checked before the first command.
    if let (Some(peeler), Source::Geometry(geometry), InputDesc::Peel { peel, .. }) =
        (&passes.peeler, &frame.source, &desc.input)
    {
        let ids = graph
            .peel
            .as_ref()
            .ok_or_else(|| PipelineError::InvalidInput("peel resources missing".into()))?;
        let camera = peel_camera(desc, frame.camera);
        let albedo = graph.gbuffer.iter().any(|l| l.albedo.is_some());
        match ids.zbuffer {
            Some(zbuffer) => {
                peeler.pass(gpu, geometry, &camera, peel, albedo, res.image(zbuffer))?;
            }
            None => {
                fragment_pass(gpu, desc, passes, graph, geometry, frame)?;
            }
        }
    }
    let (depth, normals, surface) = match &frame.source {
        Source::Depth {
            depth,
            normals,
            surface,
        } => (Some(depth), normals.as_ref(), surface.as_ref()),
        _ => (None, None, None),
    };
    let engine_images = [
        depth,
        normals,
        surface.map(|s| &s.albedo),
        surface.and_then(|s| s.direct_light.as_ref()),
        frame.output.as_ref(),
        frame.directional_outputs.bent_normals.as_ref(),
        frame.directional_outputs.ssdo.as_ref(),
    ];
    for e in engine_images.iter().flatten() {
        e.image.set_external_state(e.before);
    }
    let res: &Resources = res;
    let mut own = gbuffer_view(desc, graph, res);
    if let (Some(s), Some(layer0)) = (surface, own.layers.first_mut()) {
        // A depth buffer's layer 0 is the engine's surface: its albedo is the engine's.
        layer0.albedo = Some(s.albedo.image);
    }
    let full: GBufferView<'_> = match &frame.source {
        Source::Layers(view) => (*view).clone(),
        _ => own,
    };
    let mut open_stage: Option<Stage> = None;
    for pass in &graph.passes {
        if let Some((timer, Timing::Stages)) = frame.timer {
            if open_stage != Some(pass.stage) {
                if let Some(s) = open_stage {
                    rec.end_region(timer, s.name())?;
                }
                rec.begin_region(timer, pass.stage.name())?;
                open_stage = Some(pass.stage);
            }
        }
        if let Some((timer, Timing::Passes)) = frame.timer {
            rec.begin_region(timer, pass.name)?;
        }
        record_pass(
            gpu, rec, desc, passes, res, graph, &next, frame, &full, &settings, &pass.kind,
        )?;
        if let Some((timer, Timing::Passes)) = frame.timer {
            rec.end_region(timer, pass.name)?;
        }
    }
    if let (Some((timer, Timing::Stages)), Some(s)) = (frame.timer, open_stage) {
        rec.end_region(timer, s.name())?;
    }
    for e in engine_images.iter().flatten() {
        rec.release(e.image, e.after);
    }
    // The frame is recorded: carry its state to the next one.
    if let (InputDesc::Peel { peel, .. }, Some(ids)) = (&desc.input, &graph.peel) {
        let index = (next.frames % desc.frames_in_flight as u64) as usize;
        rec.declare(&[Use::Buffer(res.buffer(ids.coverage[index]), Access::HOST_READ)]);
        // A fragment frame counts every layer the settings allow; a peel, its recorded ones.
        let counted = match chosen.stores() {
            true => generator::counted_layers(peel),
            false => layers,
        };
        next.coverage_slots[index].recorded = Some((next.frames, counted));
        if let (true, Some(f)) = (chosen.counts, &graph.fragments) {
            rec.declare(&[Use::Buffer(res.buffer(f.totals[index]), Access::HOST_READ)]);
        }
        if chosen.stores() {
            next.fragments.capacity = chosen.capacity;
        }
        next.coverage_slots[index].generator = Some(chosen);
    }
    if graph.history.is_some() {
        next.latest_slot = 1 - next.latest_slot;
        next.history_camera = full.layers.first().map(|_| *frame.camera);
        next.history_frames = if next.history_camera.is_some() {
            next.history_frames.saturating_add(1)
        } else {
            0
        };
    }
    let recorded = RecordedFrame {
        frame: next.frames,
        layers,
    };
    next.frames += 1;
    *state = next;
    Ok(recorded)
}

#[allow(clippy::too_many_arguments)]
fn record_pass(
    gpu: &Gpu,
    rec: &mut Recorder<'_>,
    desc: &PipelineDesc,
    passes: &Passes,
    res: &Resources,
    graph: &FrameGraph,
    state: &FrameState,
    frame: &FrameInputs<'_>,
    full: &GBufferView<'_>,
    settings: &AoSettings,
    kind: &PassKind,
) -> Result<(), PipelineError> {
    let missing = |what: &str| PipelineError::InvalidInput(format!("{what} was not prepared"));
    match kind {
        PassKind::Import => {
            let (
                Source::Depth { depth, normals, .. },
                InputDesc::Depth {
                    normals: normals_desc,
                    ..
                },
            ) = (&frame.source, &desc.input)
            else {
                return Err(PipelineError::InvalidInput(
                    "a depth import needs a depth source".into(),
                ));
            };
            let import = passes
                .import
                .as_ref()
                .ok_or_else(|| missing("the depth import"))?;
            let layer0 = full.layers.first().copied().ok_or_else(|| missing("layer 0"))?;
            let normals = normals.as_ref().map(|n| n.image).zip(normals_desc.as_ref());
            import.record(rec, frame.camera, depth.image, normals, layer0)?;
        }
        PassKind::Peel => {
            let (Source::Geometry(geometry), InputDesc::Peel { peel, .. }) = (&frame.source, &desc.input)
            else {
                return Err(PipelineError::InvalidInput("a peel needs geometry".into()));
            };
            let peeler = passes.peeler.as_ref().ok_or_else(|| missing("the peel"))?;
            let ids = graph
                .peel
                .as_ref()
                .ok_or_else(|| missing("the peel's resources"))?;
            let (Some(zbuffer), Some(placeholder)) = (ids.zbuffer, ids.placeholder) else {
                return Err(missing("the peel's z-buffer"));
            };
            let pass = peeler.pass(
                gpu,
                geometry,
                &peel_camera(desc, frame.camera),
                peel,
                graph.gbuffer.iter().any(|l| l.albedo.is_some()),
                res.image(zbuffer),
            )?;
            let index = (state.frames % desc.frames_in_flight as u64) as usize;
            let coverage = res.buffer(ids.coverage[index]);
            let placeholder = res.image(placeholder);
            rec.clear_color(placeholder, [0.0; 4]);
            rec.fill_buffer(coverage, 0);
            for (k, layer) in full.layers.iter().enumerate() {
                let previous = match k {
                    0 => placeholder,
                    _ => full.layers[k - 1].depth,
                };
                peeler.record_layer(rec, &pass, k as u32, previous, *layer, (coverage, k as u32))?;
            }
        }
        PassKind::FragmentCount | PassKind::FragmentStore | PassKind::FragmentResolve => {
            let Source::Geometry(geometry) = &frame.source else {
                return Err(PipelineError::InvalidInput(
                    "the fragment generator needs geometry".into(),
                ));
            };
            let fragments = passes
                .fragments
                .as_ref()
                .ok_or_else(|| missing("the fragment generator"))?;
            let pass = fragment_pass(gpu, desc, passes, graph, geometry, frame)?;
            let index = (state.frames % desc.frames_in_flight as u64) as usize;
            let targets =
                fragment_targets(res, graph, index).ok_or_else(|| missing("the fragment buffers"))?;
            match kind {
                PassKind::FragmentCount => fragments.record_count(rec, &pass, &targets)?,
                PassKind::FragmentStore => fragments.record_store(rec, &pass, &targets)?,
                _ => {
                    rec.fill_buffer(targets.coverage, 0);
                    fragments.record_resolve(rec, &pass, &targets, &full.layers)?;
                }
            }
        }
        PassKind::Downsample => {
            let dual = passes.dual.as_ref().ok_or_else(|| missing("dual resolution"))?;
            let ids = graph
                .dual
                .as_ref()
                .ok_or_else(|| missing("the half-resolution layers"))?;
            if full.layers.is_empty() {
                return Ok(());
            }
            let half = half_view(desc, res, ids, false);
            dual.record_downsample(rec, full, &half, res.image(ids.half_normal))?;
        }
        PassKind::Term(term, ids) => {
            let directional =
                directional_targets(desc, res, ids, *term, full, engine_direct(frame), frame.camera)?;
            let targets = term_targets(res, ids, directional);
            match (term, &desc.resolved_resolution()) {
                (TermKind::Full, _) => {
                    passes
                        .ao
                        .record(rec, full, frame.camera, settings, MAX_LAYERS, &targets)?
                }
                (TermKind::Large, Resolution::Dual(d)) => {
                    let dual_ids = graph
                        .dual
                        .as_ref()
                        .ok_or_else(|| missing("the half-resolution layers"))?;
                    let half = match full.layers.is_empty() {
                        true => GBufferView {
                            layers: Vec::new(),
                            ..half_view(desc, res, dual_ids, true)
                        },
                        false => half_view(desc, res, dual_ids, true),
                    };
                    let layers = half.layers.len() as u32;
                    passes.ao.record(
                        rec,
                        &half,
                        frame.camera,
                        &d.large_settings(settings),
                        layers,
                        &targets,
                    )?
                }
                (TermKind::Small, Resolution::Dual(d)) => passes.ao.record(
                    rec,
                    full,
                    frame.camera,
                    &d.small_settings(settings),
                    d.small_layers,
                    &targets,
                )?,
                _ => return Err(missing("a dual-resolution term outside dual resolution")),
            }
        }
        PassKind::Upsample => {
            let (dual, Resolution::Dual(d)) = (
                passes.dual.as_ref().ok_or_else(|| missing("dual resolution"))?,
                &desc.resolved_resolution(),
            ) else {
                return Err(missing("dual resolution"));
            };
            let ids = graph
                .dual
                .as_ref()
                .ok_or_else(|| missing("the half-resolution layers"))?;
            let out = res.image(ids.out);
            let (Some(first), Some(half0)) = (
                full.layers.first(),
                half_view(desc, res, ids, true).layers.first().copied(),
            ) else {
                // All sky: AO 1 everywhere, and no kernel ran.
                rec.clear_color(out, [1.0; 4]);
                return Ok(());
            };
            let (large, small) = dual_terms(graph).ok_or_else(|| missing("the dual terms"))?;
            let directional = upsample_directional(
                desc,
                res,
                graph,
                (&large, &small),
                first,
                engine_direct(frame),
                frame.camera,
            );
            dual.record_upsample(
                rec,
                *first,
                half0,
                full.guard_px,
                res.image(large.image),
                res.image(small.image),
                out,
                d,
                directional.as_ref(),
            )?;
        }
        PassKind::Temporal => {
            let (Some(filter), Some(slots), Some(t)) = (&passes.temporal, &graph.history, &desc.temporal)
            else {
                return Err(missing("the temporal filter"));
            };
            let slot = |s: &graph::SlotIds| HistorySlot {
                ao: res.image(s.ao),
                depth: res.image(s.depth),
                normal: res.image(s.normal),
                count: res.image(s.count),
            };
            let read = slot(&slots[state.latest_slot]);
            let write = slot(&slots[1 - state.latest_slot]);
            filter.record(
                rec,
                res.image(graph.ao),
                full.layers.first().copied(),
                full.guard_px,
                &read,
                &write,
                frame.camera,
                state.history_camera.as_ref(),
                t,
            )?;
        }
        PassKind::Output => {
            let output = passes.output.as_ref().ok_or_else(|| missing("the output pass"))?;
            let target = frame
                .output
                .as_ref()
                .ok_or_else(|| missing("the engine's output image"))?;
            // The image this frame's filter writes, or the AO itself.
            let result = match &graph.history {
                Some(slots) => slots[1 - state.latest_slot].ao,
                None => graph.ao,
            };
            output.record(rec, res.image(result), target.image)?;
        }
        PassKind::DirectionalOutput(which) => {
            let pass = passes
                .directional_outputs
                .iter()
                .find(|p| p.made_for().0 == *which)
                .ok_or_else(|| missing("the directional output pass"))?;
            let target = frame
                .directional_outputs
                .get(*which)
                .ok_or_else(|| missing("the engine's directional output image"))?;
            let images = &graph.directional;
            let source = match which {
                DirectionalOutput::BentNormals => images.bent,
                DirectionalOutput::Ssdo => images.ssdo,
            }
            .ok_or_else(|| missing("the directional image"))?;
            pass.record(rec, res.image(source), target.image)?;
        }
    }
    Ok(())
}

/// The half-resolution layers, with layer 0's normal where the G-buffer has normals and
/// `with_normal` asks for it (the downsample writes the normal through its own binding).
fn half_view<'a>(
    desc: &PipelineDesc,
    res: &'a Resources,
    ids: &graph::DualIds,
    with_normal: bool,
) -> GBufferView<'a> {
    let normals = graph::has_normals(desc);
    let (gw, gh) = desc.gbuffer_size();
    GBufferView {
        width: crate::dual::half_size(gw),
        height: crate::dual::half_size(gh),
        guard_px: desc.guard_px() / 2,
        layers: ids
            .half
            .iter()
            .enumerate()
            .map(|(k, l)| LayerRef {
                depth: res.image(l.depth),
                normal: (k == 0 && normals && with_normal).then(|| res.image(ids.half_normal)),
                albedo: None,
            })
            .collect(),
    }
}

/// The camera the peel renders with: the frame's, widened over the guard band.
/// What the fragment generator's passes of this frame share (checks the geometry).
fn fragment_pass<'a>(
    gpu: &Gpu,
    desc: &PipelineDesc,
    passes: &'a Passes,
    graph: &FrameGraph,
    geometry: &'a crate::peel::PeelGeometry<'a>,
    frame: &FrameInputs<'_>,
) -> Result<FragmentPass<'a>, PipelineError> {
    let (InputDesc::Peel { peel, .. }, Some(fragments), Some(generator)) =
        (&desc.input, &passes.fragments, &graph.generator)
    else {
        return Err(PipelineError::InvalidInput(
            "the fragment generator was not prepared".into(),
        ));
    };
    Ok(fragments.pass(
        gpu,
        geometry,
        &peel_camera(desc, frame.camera),
        peel,
        desc.gbuffer_size(),
        generator.capacity,
    )?)
}

/// The fragment generator's buffers of this frame (slot `index` of the host-read ones).
fn fragment_targets<'a>(res: &'a Resources, graph: &FrameGraph, index: usize) -> Option<FragmentTargets<'a>> {
    let ids = graph.fragments.as_ref()?;
    let count = ids.count?;
    Some(FragmentTargets {
        counts: res.buffer(count.counts),
        offsets: res.buffer(count.offsets),
        rows: res.buffer(count.rows),
        store: ids.store.map(|(c, s)| (res.buffer(c), res.buffer(s))),
        totals: res.buffer(ids.totals[index]),
        coverage: res.buffer(graph.peel.as_ref()?.coverage[index]),
    })
}

fn peel_camera(desc: &PipelineDesc, camera: &crate::camera::Camera) -> crate::camera::Camera {
    camera.with_guard_band(desc.guard_px(), desc.height)
}

/// The two terms of dual resolution.
fn dual_terms(graph: &FrameGraph) -> Option<(TermIds, TermIds)> {
    let find = |want: TermKind| {
        graph.passes.iter().find_map(|p| match p.kind {
            PassKind::Term(k, ids) if k == want => Some(ids),
            _ => None,
        })
    };
    Some((find(TermKind::Large)?, find(TermKind::Small)?))
}

/// What the directional upsample of dual resolution reads and writes, where the frame
/// computes bent normals or SSDO (placeholders stand in for what it does not write or read).
fn upsample_directional<'a>(
    desc: &PipelineDesc,
    res: &'a Resources,
    graph: &FrameGraph,
    (large, small): (&TermIds, &TermIds),
    first: &LayerRef<'a>,
    engine_direct: Option<&'a Image>,
    camera: &crate::camera::Camera,
) -> Option<DirectionalUpsample<'a>> {
    let (l, s) = (large.directional?, small.directional?);
    let out = &graph.directional;
    // Sampled stand-ins may be any image the pass reads; written ones need the placeholder.
    let any = res.image(l.bent);
    let placeholder = out.placeholder.map(|i| res.image(i)).unwrap_or(any);
    let image = |id: Option<ImageId>| id.map(|i| res.image(i)).unwrap_or(placeholder);
    let (half_sky, half_bounce) = l
        .ssdo
        .map(|(a, b)| (res.image(a), res.image(b)))
        .unwrap_or((any, any));
    let (small_sky, small_bounce) = s
        .ssdo
        .map(|(a, b)| (res.image(a), res.image(b)))
        .unwrap_or((any, any));
    let albedo = first.albedo.unwrap_or(any);
    let push = DirectionalPush::new(camera, &desc.outputs.lighting);
    let params = crate::ao::AoParams::for_frame(camera, desc.width, desc.height, 1, &desc.ao);
    let [px, py] = params.half_extent_per_depth;
    let [cx, cy] = params.half_extent_const;
    Some(DirectionalUpsample {
        half_bent: res.image(l.bent),
        small_bent: res.image(s.bent),
        half_sky,
        half_bounce,
        small_sky,
        small_bounce,
        albedo,
        direct0: engine_direct.unwrap_or(albedo),
        out_bent: image(out.bent),
        out_ssdo: image(out.ssdo),
        out_direct: image(out.direct),
        write_bent: out.bent.is_some(),
        write_ssdo: out.ssdo.is_some(),
        direct_from_image: engine_direct.is_some(),
        projection: [px, py, cx, cy],
        sun_view: push.sun_view,
        sun_irradiance: push.sun_irradiance,
    })
}
