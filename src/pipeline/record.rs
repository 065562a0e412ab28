//! Recording one frame: the passes of the frame's graph, in order, on its resources.

use super::graph::{self, FrameGraph, LayerIds, PassKind, Stage, TermIds, TermKind};
use super::resources::{ImageId, Resources};
use super::{
    FrameInputs, FrameState, InputDesc, Passes, PipelineDesc, PipelineError, RecordedFrame, Resolution,
    Source, Timing,
};
use crate::ao::{AoSettings, TermTargets, TileTargets};
use crate::peel::{next_layer_count, read_counts, GBufferView, LayerRef, MAX_LAYERS};
use crate::temporal::{accumulating_settings, HistorySlot};
use crate::vk::{Access, Gpu, Recorder, Use};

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

fn term_targets<'a>(res: &'a Resources, ids: &TermIds) -> TermTargets<'a> {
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
            Ok((view.layers.len() as u32).clamp(1, MAX_LAYERS))
        }
        (InputDesc::Peel { peel, .. }, _) => {
            let index = (state.frames % desc.frames_in_flight as u64) as usize;
            if let Some(peel_ids) = &graph.peel {
                read_slot(peel.max_layers, res, peel_ids, index, state)?;
            }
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
    let (InputDesc::Peel { peel, .. }, Some(ids), Some(last)) =
        (&desc.input, &graph.peel, state.frames.checked_sub(1))
    else {
        return Ok(());
    };
    let index = (last % desc.frames_in_flight as u64) as usize;
    read_slot(peel.max_layers, res, ids, index, state)
}

/// Reads coverage slot `index` (its frame must have finished) unless newer counts were read
/// already (after `render` waited, the slot of an older frame comes round later), and sets
/// the layer count of the next frame from it.
fn read_slot(
    max_layers: u32,
    res: &Resources,
    ids: &graph::PeelIds,
    index: usize,
    state: &mut FrameState,
) -> Result<(), PipelineError> {
    let Some((frame, recorded)) = state.coverage_slots[index].recorded else {
        return Ok(());
    };
    if state.coverage_frame.is_some_and(|newest| newest >= frame) {
        return Ok(());
    }
    let counts = read_counts(res.buffer(ids.coverage[index]), recorded as usize)?;
    state.layers_next = next_layer_count(&counts, max_layers);
    state.coverage_px = Some(counts);
    state.coverage_frame = Some(frame);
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
    let new_graph = graph::build(desc, layers);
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
        peeler.pass(
            gpu,
            geometry,
            &peel_camera(desc, frame.camera),
            peel,
            res.image(ids.zbuffer),
        )?;
    }
    let engine_images = [
        match &frame.source {
            Source::Depth { depth, .. } => Some(depth),
            _ => None,
        },
        match &frame.source {
            Source::Depth { normals, .. } => normals.as_ref(),
            _ => None,
        },
        frame.output.as_ref(),
    ];
    for e in engine_images.iter().flatten() {
        e.image.set_external_state(e.before);
    }
    let res: &Resources = res;
    let own = gbuffer_view(desc, graph, res);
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
    if let (InputDesc::Peel { .. }, Some(ids)) = (&desc.input, &graph.peel) {
        let index = (next.frames % desc.frames_in_flight as u64) as usize;
        rec.declare(&[Use::Buffer(res.buffer(ids.coverage[index]), Access::HOST_READ)]);
        next.coverage_slots[index].recorded = Some((next.frames, layers));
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
                Source::Depth { depth, normals },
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
            let pass = peeler.pass(
                gpu,
                geometry,
                &peel_camera(desc, frame.camera),
                peel,
                res.image(ids.zbuffer),
            )?;
            let index = (state.frames % desc.frames_in_flight as u64) as usize;
            let coverage = res.buffer(ids.coverage[index]);
            let placeholder = res.image(ids.placeholder);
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
            let targets = term_targets(res, ids);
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
            dual.record_upsample(
                rec,
                *first,
                half0,
                full.guard_px,
                res.image(large.image),
                res.image(small.image),
                out,
                d,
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
            })
            .collect(),
    }
}

/// The camera the peel renders with: the frame's, widened over the guard band.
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
