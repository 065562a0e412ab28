//! The frame plan, read off the pipeline's own frame graph, against what the pipeline really
//! allocates (its resources by name, their bytes, the allocator's own figures); what it leaves
//! out and why; sky frames; layers growing and shrinking with the scene; tile lists, which
//! change no pixel. Validated on lavapipe (synchronization validation on).

mod common;

use common::frames::{assert_planned_is_allocated, layers_desc, Mesh};
use common::Validated;
use glam::Vec3;
use layered_ao::ao::tile_classify::{read_dispatch, tile_grid, AUTO_MIN_TILES};
use layered_ao::ao::{AoMethod, AoSettings, BlurSettings, Preset, TileLists};
use layered_ao::camera::Camera;
use layered_ao::peel::{DepthPeeler, GpuMesh, PeelSettings, VertexLayout};
use layered_ao::pipeline::{
    AoPipeline, FrameInputs, InputDesc, PipelineDesc, PipelineError, Resolution, Source, DUAL_MIN_SIDE_PX,
};
use layered_ao::plan::FramePlan;
use layered_ao::scene::builtin::{builtin, plane_with_floating_box, BUILTIN_NAMES};
use layered_ao::temporal::TemporalSettings;
use layered_ao::vk::Gpu;
use serde_json::{json, Value};

const SIZE: (u32, u32) = (64, 48);

/// A peel of the crate's mesh into up to `max_layers` layers, normals where the method reads
/// them, preset low.
fn desc(method: AoMethod, max_layers: u32) -> PipelineDesc {
    PipelineDesc::for_mesh(
        SIZE.0,
        SIZE.1,
        AoSettings::new(method, Preset::Low, 0.5),
        max_layers,
    )
}

/// Every image and buffer the plan lists exists in the pipeline under its name, with the
/// planned format, extent and size, the pipeline holds nothing else, and (at sizes whose
/// images lavapipe does not pad, see [`dual_plans_half_resolution_targets_rounded_up_and_allocates_them`])
/// the planned bytes are the allocated ones.
#[track_caller]
fn assert_plan_is_what_exists(
    gpu: &Gpu,
    plan: &FramePlan,
    p: &AoPipeline,
    allocations_before: usize,
    what: &str,
) {
    for i in &plan.images {
        let image = p
            .planned_image(&i.name)
            .unwrap_or_else(|| panic!("{what}: planned image {} does not exist", i.name));
        assert_eq!(
            (image.format, image.width, image.height, image.layers),
            (i.format, i.width, i.height, i.layers),
            "{what}: {}",
            i.name
        );
    }
    for b in &plan.buffers {
        let buffer = p
            .planned_buffer(&b.name)
            .unwrap_or_else(|| panic!("{what}: planned buffer {} does not exist", b.name));
        assert_eq!(buffer.size_bytes(), b.bytes, "{what}: {}", b.name);
    }
    assert_eq!(
        gpu.live_allocations() - allocations_before,
        plan.images.len() + plan.buffers.len(),
        "{what}: allocations beside the plan: {:?}",
        gpu.live_allocation_list()
    );
    if plan
        .images
        .iter()
        .all(|i| i.width.is_multiple_of(16) && i.height.is_multiple_of(16) || i.width * i.height == 1)
    {
        assert_planned_is_allocated(plan, p.bytes());
    } else {
        assert!(
            p.bytes() >= plan.total_bytes(),
            "{what}: allocated less than planned"
        );
    }
}

#[test]
fn planned_resources_are_what_is_allocated_on_every_scene() {
    let v = Validated::new();
    for name in BUILTIN_NAMES {
        let scene = builtin(name).expect("scene");
        let mesh = Mesh::upload(&v.gpu, &scene.scene.flatten());
        for method in [AoMethod::Ssao, AoMethod::Gtao] {
            let what = format!("{name} {}", method.name());
            let d = desc(method, 8);
            let first = AoPipeline::plan_for(&d).expect("plan");
            assert_eq!(first.layers_planned, 8, "{what}: nothing known: every layer");
            let allocations_before = v.gpu.live_allocations();
            let bytes_before = v.gpu.live_allocation_bytes();
            let mut p = AoPipeline::new(&v.gpu, &d).expect("pipeline");
            assert_plan_is_what_exists(&v.gpu, &first, &p, allocations_before, &what);
            // Frame 0 records all 8 layers; frame 1 the layers with coverage plus the probe
            // (the plan after frame 0 says so); frame 2 again, and the layers frame 0 had
            // beyond them, retired by frame 1, are freed by then.
            let mut recorded = Vec::new();
            for _ in 0..3 {
                recorded.push(p.render(&mesh.frame(&scene.camera)).expect("frame").layers);
            }
            let coverage = p.coverage_px().expect("counts read back").to_vec();
            let present = coverage.iter().take_while(|&&c| c > 0).count() as u32;
            let plan = p.plan();
            println!(
                "{what}: recorded {recorded:?}, coverage {coverage:?}, {} bytes planned, {} allocated",
                plan.total_bytes(),
                p.bytes()
            );
            assert_eq!(
                recorded,
                vec![8, plan.layers_planned, plan.layers_planned],
                "{what}"
            );
            assert_eq!(
                plan.layers_planned,
                (present + 1).min(8),
                "{what}: layers with coverage + probe"
            );
            assert_plan_is_what_exists(&v.gpu, &plan, &p, allocations_before, &what);
            // The allocator's own report also counts what it put around an allocation to
            // align it inside its memory block: at most a page over the whole frame.
            let allocated = v.gpu.live_allocation_bytes() - bytes_before;
            assert!(
                allocated >= plan.total_bytes() && allocated - plan.total_bytes() < 4096,
                "{what}: allocator reports {allocated} bytes for {} planned",
                plan.total_bytes()
            );
            // At most 8 bytes per pixel per layer.
            assert!(plan.bytes_per_pixel_per_layer() <= 8.0, "{what}");
            if !method.uses_normals() {
                assert!(
                    plan.images.iter().all(|i| !i.name.contains("normal")),
                    "{what}: normals planned"
                );
                assert!(
                    p.gbuffer().layers.iter().all(|l| l.normal.is_none()),
                    "{what}: Crytek SSAO got normals"
                );
            }
            let ao = plan.images.iter().find(|i| i.name == "ao").expect("ao planned");
            assert_eq!(ao.bytes, p.ao_image().size_bytes(), "{what}: ao image");
            if *name == "plane" {
                assert_eq!(present, 1, "plane has one layer");
                assert_eq!(plan.layers_planned, 2, "one layer plus the probe");
            }
            drop(p);
            assert_eq!(v.gpu.live_allocations(), allocations_before, "{what}: leaked");
        }
    }
    v.finish();
}

/// 160 x 120, preset high: the size of the plan checks that allocate nothing.
fn plain_desc(method: AoMethod, max_layers: u32, resolution: Resolution) -> PipelineDesc {
    PipelineDesc {
        resolution,
        ..PipelineDesc::for_mesh(160, 120, AoSettings::new(method, Preset::High, 0.5), max_layers)
    }
}

#[test]
fn crytek_ssao_plans_no_normals_and_full_resolution_no_half_targets() {
    let plan = AoPipeline::plan_for(&plain_desc(AoMethod::Ssao, 4, Resolution::Full)).expect("plan");
    assert!(plan.images.iter().all(|i| !i.name.contains("normal")), "{plan}");
    assert!(plan.images.iter().all(|i| !i.name.contains("half")), "{plan}");
    for what in ["normal buffers", "history", "half-resolution targets"] {
        assert!(plan.left_out.iter().any(|l| l.what == what), "{what}: {plan}");
    }
    // 4 bytes of depth per pixel per layer without normals, 8 with.
    assert_eq!(plan.bytes_per_pixel_per_layer(), 4.0);
    let gtao = AoPipeline::plan_for(&plain_desc(AoMethod::Gtao, 4, Resolution::Full)).expect("plan");
    assert_eq!(gtao.bytes_per_pixel_per_layer(), 8.0);
}

/// Lavapipe lays optimally tiled images out in 16 x 16 texel tiles, so an image whose extent
/// is not a multiple of 16 takes more than its texels: the plan's bytes (texels x extent) are
/// then a lower bound. Measured here: 641 x 479 R32F is planned at 1228156 bytes and
/// allocated at 1259520 = 4 x 656 x 480; the whole frame 9903232 planned, 10180632 allocated
/// (+2.8%).
#[test]
fn dual_plans_half_resolution_targets_rounded_up_and_allocates_them() {
    let v = Validated::new();
    let desc = PipelineDesc {
        width: 641,
        height: 479,
        ..plain_desc(AoMethod::Gtao, 2, Resolution::dual())
    };
    let plan = AoPipeline::plan_for(&desc).expect("plan");
    for name in ["half depth layer 1", "half normal layer 0", "half ao"] {
        let half = plan.images.iter().find(|i| i.name == name).expect(name);
        assert_eq!((half.width, half.height), (321, 240), "{name}");
    }
    assert!(!plan.left_out.iter().any(|l| l.what == "half-resolution targets"));
    let allocations_before = v.gpu.live_allocations();
    let p = AoPipeline::new(&v.gpu, &desc).expect("pipeline");
    assert_plan_is_what_exists(&v.gpu, &plan, &p, allocations_before, "dual 641x479");
    // The padding to whole tiles, and nothing more.
    let tiles = |n: u32| n.div_ceil(16) as u64 * 16;
    let padded: u64 = plan
        .images
        .iter()
        .map(|i| match i.width * i.height {
            1 => 256,
            _ => i.bytes / (i.width as u64 * i.height as u64) * tiles(i.width) * tiles(i.height),
        })
        .sum::<u64>()
        + plan.buffers.iter().map(|b| b.bytes).sum::<u64>();
    println!(
        "641x479 dual: planned {} bytes, allocated {}, padded to tiles {padded}",
        plan.total_bytes(),
        p.bytes()
    );
    assert!(
        p.bytes() >= padded && p.bytes() - padded < 4096,
        "allocated {} bytes",
        p.bytes()
    );
    drop(p);
    v.finish();
}

/// Automatic resolution: full below the size at which dual stops paying, with the reason in the
/// plan; dual from that size on, planned exactly as an explicit dual request; an explicit dual
/// request honoured below it.
#[test]
fn auto_resolution_leaves_dual_out_below_its_size_and_says_why() {
    let at = |side: u32, resolution: Resolution| {
        let desc = PipelineDesc {
            width: side * 4 / 3,
            height: side,
            ..plain_desc(AoMethod::Hbao, 4, resolution)
        };
        (desc, AoPipeline::plan_for(&desc).expect("plan"))
    };
    let has_half = |plan: &FramePlan| plan.images.iter().any(|i| i.name == "half ao");
    let small = DUAL_MIN_SIDE_PX - 2;
    let (desc, plan) = at(small, Resolution::auto());
    assert_eq!(desc.resolved_resolution(), Resolution::Full);
    assert!(!has_half(&plan), "{plan}");
    let why = &plan
        .left_out
        .iter()
        .find(|l| l.what == "half-resolution targets")
        .expect("dual left out")
        .why;
    assert!(
        why.contains("automatic") && why.contains(&format!("{DUAL_MIN_SIDE_PX} px")),
        "{why}"
    );
    assert!(plan.to_string().contains("auto: full"), "{plan}");
    let (_, plan) = at(small, Resolution::dual());
    assert!(has_half(&plan), "an explicit dual request stays dual: {plan}");
    let (desc, plan) = at(DUAL_MIN_SIDE_PX, Resolution::auto());
    assert_eq!(desc.resolved_resolution(), Resolution::dual());
    let (_, dual) = at(DUAL_MIN_SIDE_PX, Resolution::dual());
    assert_eq!(plan.images, dual.images);
    assert_eq!(plan.total_bytes(), dual.total_bytes());
    assert!(plan.to_string().contains("auto: dual"), "{plan}");
}

/// The value under `key` of a JSON object.
fn field<'a>(j: &'a Value, key: &str) -> Option<&'a Value> {
    j.as_object().and_then(|fields| fields.get(key))
}

fn items(j: Option<&Value>) -> &[Value] {
    j.and_then(Value::as_array).map_or(&[], Vec::as_slice)
}

fn named<'a>(list: &'a [Value], name: &str) -> Option<&'a Value> {
    list.iter().find(|i| field(i, "name") == Some(&json!(name)))
}

/// The plan as `plan.json` holds it.
fn plan_json(plan: &FramePlan) -> Value {
    serde_json::to_value(plan).expect("the plan serializes")
}

#[test]
fn json_lists_every_image_and_every_left_out_item() {
    let desc = PipelineDesc {
        temporal: Some(TemporalSettings::default()),
        ..plain_desc(AoMethod::Ssao, 3, Resolution::dual())
    };
    let plan = AoPipeline::plan_for(&desc).expect("plan");
    let j = plan_json(&plan);
    let images = items(field(&j, "images"));
    assert_eq!(images.len(), plan.images.len());
    for (json, image) in images.iter().zip(&plan.images) {
        assert_eq!(field(json, "name"), Some(&json!(&image.name)));
        assert_eq!(field(json, "bytes"), Some(&json!(image.bytes)));
        assert_eq!(field(json, "width"), Some(&json!(image.width)));
        assert_eq!(field(json, "written_by"), Some(&json!(image.written_by)));
        assert!(field(json, "lifetime").is_some(), "{}", image.name);
    }
    let placeholder = named(images, "half normal placeholder").expect("the dual placeholder is listed");
    assert_eq!(field(placeholder, "format"), Some(&json!("R16G16_SFLOAT")));
    for slot in ["history ao 0", "history ao 1"] {
        let history = named(images, slot).expect(slot);
        assert_eq!(field(history, "lifetime"), Some(&json!("persistent")), "{slot}");
    }
    let buffers = items(field(&j, "buffers"));
    assert_eq!(buffers.len(), plan.buffers.len());
    for (json, b) in buffers.iter().zip(&plan.buffers) {
        assert_eq!(field(json, "name"), Some(&json!(&b.name)));
        assert_eq!(field(json, "bytes"), Some(&json!(b.bytes)));
    }
    let left_out = items(field(&j, "left_out"));
    assert_eq!(left_out.len(), plan.left_out.len());
    for (json, l) in left_out.iter().zip(&plan.left_out) {
        assert_eq!(field(json, "what"), Some(&json!(&l.what)));
        assert_eq!(field(json, "why"), Some(&json!(&l.why)));
    }
    assert!(left_out
        .iter()
        .any(|l| field(l, "what") == Some(&json!("normal buffers"))));
    assert_eq!(field(&j, "total_bytes"), Some(&json!(plan.total_bytes())));
    assert_eq!(field(&j, "gbuffer_bytes"), Some(&json!(plan.gbuffer_bytes())));
    assert_eq!(field(&j, "layers_planned"), Some(&json!(3u32)));
    assert_eq!(items(field(&j, "passes")).len(), plan.passes.len());
    let asked = field(&j, "request").expect("request");
    let resolution = field(asked, "resolution").expect("resolution");
    assert_eq!(field(resolution, "mode"), Some(&json!("dual")));
    assert!(field(asked, "temporal").is_some_and(|t| *t != Value::Null));
    // Without temporal filtering the request says so, and the history is left out.
    let plain =
        plan_json(&AoPipeline::plan_for(&plain_desc(AoMethod::Gtao, 4, Resolution::Full)).expect("plan"));
    assert_eq!(
        field(field(&plain, "request").expect("request"), "temporal"),
        Some(&Value::Null)
    );
    assert!(items(field(&plain, "left_out"))
        .iter()
        .any(|l| field(l, "what") == Some(&json!("history"))));
}

#[test]
fn bad_descriptions_are_errors_for_the_plan_too() {
    let good = plain_desc(AoMethod::Gtao, 2, Resolution::Full);
    assert!(AoPipeline::plan_for(&good).is_ok());
    let peel = |max_layers, normals| InputDesc::Peel {
        peel: PeelSettings {
            max_layers,
            normals,
            ..PeelSettings::default()
        },
        layout: VertexLayout::CRATE,
    };
    let bad = [
        (
            "gtao without normals",
            PipelineDesc {
                input: peel(2, false),
                ..good
            },
        ),
        (
            "no layers",
            PipelineDesc {
                input: peel(0, true),
                ..good
            },
        ),
        (
            "9 layers",
            PipelineDesc {
                input: peel(9, true),
                ..good
            },
        ),
        ("zero width", PipelineDesc { width: 0, ..good }),
        (
            "no frames in flight",
            PipelineDesc {
                frames_in_flight: 0,
                ..good
            },
        ),
    ];
    for (what, d) in bad {
        let r = AoPipeline::plan_for(&d);
        assert!(
            matches!(r, Err(PipelineError::InvalidDesc(_))),
            "{what}: {:?}",
            r.err()
        );
    }
    let r = AoPipeline::plan_for(&PipelineDesc {
        temporal: Some(TemporalSettings {
            history_weight: 1.5,
            ..TemporalSettings::default()
        }),
        ..good
    });
    assert!(matches!(r, Err(PipelineError::Ao(_))), "{:?}", r.err());
}

#[test]
fn a_callers_layers_plan_the_count_it_last_gave() {
    let v = Validated::new();
    let scene = builtin("nested").expect("scene");
    let gpu_mesh = GpuMesh::upload(&v.gpu, &scene.scene.flatten()).expect("mesh");
    let settings = PeelSettings {
        max_layers: 3,
        ..PeelSettings::default()
    };
    let g = DepthPeeler::new(&v.gpu)
        .expect("peeler")
        .peel(&v.gpu, &gpu_mesh, &scene.camera, SIZE.0, SIZE.1, &settings)
        .expect("peel");
    let view = g.view();
    let given = view.layers.len() as u32;
    assert!(
        given >= 2,
        "nested holds several layers at this camera, got {given}"
    );
    let ao = AoSettings::new(AoMethod::Gtao, Preset::High, scene.radius);
    let mut p = AoPipeline::new(&v.gpu, &layers_desc(&view, &ao)).expect("pipeline");
    // Before any frame nothing is known: every layer the input allows.
    assert_eq!(p.plan().layers_planned, layered_ao::limits::MAX_LAYERS);
    p.render(&FrameInputs::new(&scene.camera, Source::Layers(&view)))
        .expect("frame");
    assert_eq!(p.plan().layers_planned, given);
}

#[test]
fn sky_frames_run_no_ao_work_on_a_callers_empty_gbuffer_and_probe_one_layer() {
    let v = Validated::new();
    let scene = builtin("cornell").expect("scene");
    // Looking away from the room: nothing in view.
    let away = Camera::look_at(
        Vec3::new(0.0, 0.0, 50.0),
        Vec3::new(0.0, 0.0, 100.0),
        Vec3::Y,
        scene.camera.projection,
    );
    let flat = scene.scene.flatten();
    // A caller's G-buffer of the host-driven peel: no layer at all, so no kernel or blur runs.
    let gpu_mesh = GpuMesh::upload(&v.gpu, &flat).expect("mesh");
    let g = DepthPeeler::new(&v.gpu)
        .expect("peeler")
        .peel(&v.gpu, &gpu_mesh, &away, SIZE.0, SIZE.1, &PeelSettings::default())
        .expect("peel");
    assert_eq!(g.layers_used(), 0);
    assert_eq!(g.coverage_px, vec![0], "only the probe layer was peeled");
    let view = g.view();
    for method in AoMethod::ALL {
        let mut settings = AoSettings::new(method, Preset::Ultra, scene.radius);
        settings.blur = Some(BlurSettings::default());
        let mut p = AoPipeline::new(&v.gpu, &layers_desc(&view, &settings)).expect("pipeline");
        let dispatches = v
            .gpu
            .submit_with(|rec| {
                p.record_with(rec, &FrameInputs::new(&away, Source::Layers(&view)))?;
                Ok::<_, PipelineError>(rec.dispatches_recorded())
            })
            .expect("frame");
        assert_eq!(dispatches, 0, "{}: no kernel or blur dispatch", method.name());
        let values = v.gpu.read_image_f32(p.ao_image(), 0).expect("read");
        assert!(values.iter().all(|k| *k == 1.0), "sky is fully visible");
    }
    // The crate's own peel records every layer of the first frame (nothing is known), finds
    // none covered and plans one probe layer from then on; the AO is 1 everywhere.
    let mesh = Mesh::upload(&v.gpu, &flat);
    let mut p = AoPipeline::new(&v.gpu, &desc(AoMethod::Gtao, 4)).expect("pipeline");
    let layers: Vec<u32> = (0..2)
        .map(|_| p.render(&mesh.frame(&away)).expect("frame").layers)
        .collect();
    assert_eq!(layers, vec![4, 1]);
    assert_eq!(p.coverage_px(), Some(&[0u64][..]));
    let plan = p.plan();
    assert_eq!(plan.layers_planned, 1);
    let why = |what: &str| {
        plan.left_out
            .iter()
            .find(|l| l.what == what)
            .map(|l| l.why.clone())
    };
    assert!(
        why("layers 1..3").is_some_and(|w| w.starts_with("the scene had 0 layer(s)")),
        "{plan}"
    );
    assert!(why("AO work on sky pixels").is_some(), "{plan}");
    let values = v.gpu.read_image_f32(p.ao_image(), 0).expect("read");
    assert!(values.iter().all(|k| *k == 1.0), "sky is fully visible");
    drop((p, mesh, g, gpu_mesh));
    v.finish();
}

#[test]
fn layers_grow_and_shrink_with_the_scene_without_leaks() {
    let v = Validated::new();
    let plane = builtin("plane").expect("plane");
    let nested = builtin("nested").expect("nested");
    let meshes = [
        Mesh::upload(&v.gpu, &plane.scene.flatten()),
        Mesh::upload(&v.gpu, &nested.scene.flatten()),
    ];
    let views = [(&meshes[0], &plane.camera), (&meshes[1], &nested.camera)];
    let baseline = v.gpu.live_allocations();
    let mut p = AoPipeline::new(&v.gpu, &desc(AoMethod::Gtao, 8)).expect("pipeline");
    let (mut planned, mut recorded) = (Vec::new(), Vec::new());
    for s in [0, 1, 1, 1, 1, 1, 0, 0] {
        let (mesh, camera) = views[s];
        let plan = p.plan();
        planned.push(plan.layers_planned);
        recorded.push(p.render(&mesh.frame(camera)).expect("frame").layers);
        // What the frame retired (the layers it no longer records) is freed when the next
        // frame is recorded.
        assert!(
            v.gpu.live_allocations() >= baseline + plan.images.len() + plan.buffers.len(),
            "the frame holds its plan's resources"
        );
    }
    // Another frame of the same layers frees what the last change of plan retired.
    p.render(&views[0].0.frame(views[0].1)).expect("frame");
    let plan = p.plan();
    assert_eq!(
        v.gpu.live_allocations(),
        baseline + plan.images.len() + plan.buffers.len(),
        "the retired layers were freed: {:?}",
        v.gpu.live_allocation_list()
    );
    // plane: 8 (unknown) -> 2; nested grows one probe layer per frame until its 6 layers fit,
    // then plans 6 + probe; back to plane it shrinks to 1 + probe at once.
    assert_eq!(planned, vec![8, 2, 3, 4, 5, 6, 7, 2]);
    assert_eq!(recorded, planned, "each frame records what its plan said");
    drop(p);
    assert_eq!(
        v.gpu.live_allocations(),
        baseline,
        "every frame's resources were freed"
    );
    drop(meshes);
    v.finish();
}

/// Big enough that tile counts mean something (16 x 12 tiles).
const TILE_TEST_SIZE: (u32, u32) = (128, 96);

/// Counted on the CPU from the read-back G-buffer: tiles with a surface on layer 0, and tiles
/// with a surface on layer 1.
fn cpu_tile_counts(gpu: &Gpu, p: &AoPipeline) -> (u32, u32) {
    let g = p.gbuffer();
    let (w, h) = (g.width as usize, g.height as usize);
    let tile = layered_ao::limits::TILE_PX as usize;
    let (tx, ty) = (w.div_ceil(tile), h.div_ceil(tile));
    let tiles_with_surface = |layer: usize| {
        let Some(l) = g.layers.get(layer) else {
            return 0;
        };
        let depth = gpu.read_image_f32(l.depth, 0).expect("read depth");
        let mut hit = vec![false; tx * ty];
        for (i, d) in depth.iter().enumerate() {
            if d.is_finite() {
                hit[(i / w / tile) * tx + (i % w) / tile] = true;
            }
        }
        hit.iter().filter(|&&b| b).count() as u32
    };
    (tiles_with_surface(0), tiles_with_surface(1))
}

#[test]
fn tiled_and_untiled_ao_are_bit_identical() {
    let (w, h) = TILE_TEST_SIZE;
    let v = Validated::new();
    let scenes = [
        ("plane + box", plane_with_floating_box()),
        ("halo", builtin("halo").expect("halo")),
        ("cornell", builtin("cornell").expect("cornell")),
    ];
    for (name, scene) in &scenes {
        let mesh = Mesh::upload(&v.gpu, &scene.scene.flatten());
        for method in AoMethod::ALL {
            let what = format!("{name} {}", method.name());
            let mut images = Vec::new();
            for tiles in [TileLists::Off, TileLists::On] {
                let mut settings = AoSettings::new(method, Preset::Medium, scene.radius);
                settings.tiles = tiles;
                let mut p =
                    AoPipeline::new(&v.gpu, &PipelineDesc::for_mesh(w, h, settings, 4)).expect("pipeline");
                p.render(&mesh.frame(&scene.camera)).expect("frame");
                let coverage = p.coverage_px().expect("counts").to_vec();
                assert!(coverage[1] > 0, "{what}: the test needs deeper layers");
                images.push(v.gpu.read_image_f32(p.ao_image(), 0).expect("read"));
                let tiled = p.plan().passes.iter().any(|pass| pass.name == "tile classify");
                assert_eq!(tiled, tiles == TileLists::On, "{what} {tiles:?}");
                if tiles == TileLists::Off {
                    continue;
                }
                let dispatch = p
                    .planned_buffer("ao tile dispatch")
                    .expect("tile lists for 2+ layers");
                let [single, multi] = read_dispatch(&v.gpu, dispatch).expect("dispatch");
                let (tx, ty) = tile_grid(w, h);
                let count = tx * ty;
                let (covered, deeper) = cpu_tile_counts(&v.gpu, &p);
                assert_eq!(
                    single[0] + multi[0],
                    covered,
                    "{what}: exactly the tiles with a surface are dispatched"
                );
                // The multi-layer list holds every tile with a second layer, and more: the
                // tiles whose kernel reach holds one.
                assert!(
                    multi[0] >= deeper && multi[0] <= covered,
                    "{what}: {} multi-layer tiles",
                    multi[0]
                );
                assert_eq!((single[1], single[2], multi[1], multi[2]), (1, 1, 1, 1));
                if *name == "plane + box" {
                    // Sky above the plane's far edge: those tiles must not be dispatched.
                    assert!(covered < count, "{name}: the test needs sky tiles");
                    // The box and the tiles within the radius of it: a minority of the screen.
                    assert!(
                        multi[0] > 0 && multi[0] * 2 < count,
                        "{name}: {} of {count} tiles multi-layer",
                        multi[0]
                    );
                }
            }
            // Same fetches, same arithmetic, same order: the single-layer tiles' parameter
            // block makes the kernels read the missing deeper layers as the empty layers they
            // are, so nothing may differ, not even in the last bit.
            let differing = images[0]
                .iter()
                .zip(&images[1])
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            assert_eq!(differing, 0, "{what}: pixels differ");
        }
    }
    v.finish();
}

#[test]
fn plans_list_the_tile_pass_only_where_deeper_layers_are_read() {
    let v = Validated::new();
    let boxed = plane_with_floating_box();
    let plane = builtin("plane").expect("plane");
    // (scene, method, layers allowed, layers the second frame records, tile lists). The plane
    // with 8 layers allowed records its layer and the probe, which the kernels read: the tile
    // lists leave the probe out where it is empty.
    for (scene, method, max_layers, expect_layers, expect_tiles) in [
        (&plane, AoMethod::Gtao, 1, 1, false),
        (&plane, AoMethod::Ssao, 1, 1, false),
        (&plane, AoMethod::Gtao, 8, 2, true),
        (&boxed, AoMethod::Gtao, 8, 4, true),
        (&boxed, AoMethod::Ssao, 8, 4, true),
    ] {
        let what = format!("{} {} K={max_layers}", scene.name, method.name());
        let mesh = Mesh::upload(&v.gpu, &scene.scene.flatten());
        // Forced on: at this test's size `Auto` leaves them out (checked below).
        let mut d = desc(method, max_layers);
        d.ao.tiles = TileLists::On;
        let allocations_before = v.gpu.live_allocations();
        let mut p = AoPipeline::new(&v.gpu, &d).expect("pipeline");
        // The third frame: what the second retired of the first is freed by then.
        let mut recorded = 0;
        for _ in 0..3 {
            recorded = p.render(&mesh.frame(&scene.camera)).expect("frame").layers;
        }
        assert_eq!(recorded, expect_layers, "{what}");
        let plan = p.plan();
        let names: Vec<&str> = plan.passes.iter().map(|p| p.name).collect();
        let expected: &[&str] = if expect_tiles {
            &["peel", "tile classify", "ao"]
        } else {
            &["peel", "ao"]
        };
        assert_eq!(names, expected, "{what}");
        let ao = plan.passes.iter().find(|p| p.name == "ao").expect("ao pass");
        assert_eq!(
            ao.repeats,
            1 + expect_tiles as u32,
            "one kernel dispatch per tile list"
        );
        assert_eq!(
            p.planned_buffer("ao tile dispatch").is_some(),
            expect_tiles,
            "{what}"
        );
        let tile_bytes: u64 = plan
            .buffers
            .iter()
            .filter(|b| b.written_by == "tile classify")
            .map(|b| p.planned_buffer(&b.name).expect("allocated").size_bytes())
            .sum();
        assert_eq!(plan.tile_bytes(), tile_bytes, "{what}: planned tile bytes");
        assert_eq!(tile_bytes > 0, expect_tiles, "{what}");
        assert_plan_is_what_exists(&v.gpu, &plan, &p, allocations_before, &what);
        let left_out_tiles = plan
            .left_out
            .iter()
            .any(|l| l.what.starts_with("deeper-layer AO work"));
        assert_eq!(left_out_tiles, expect_tiles, "{what}");
        if !expect_tiles {
            let why = plan
                .left_out
                .iter()
                .find(|l| l.what == "tile lists")
                .map(|l| l.why.clone());
            assert!(
                why.is_some_and(|w| w.starts_with("the kernel reads 1 layer(s)")),
                "{plan}"
            );
        }
    }
    v.finish();
}

#[test]
fn auto_tile_lists_follow_the_image_size() {
    let tile_passes = |width: u32, height: u32, max_layers: u32| {
        let d = PipelineDesc {
            width,
            height,
            ..desc(AoMethod::Gtao, max_layers)
        };
        assert_eq!(d.ao.tiles, TileLists::Auto, "the default");
        let plan = AoPipeline::plan_for(&d).expect("plan");
        let why = plan
            .left_out
            .iter()
            .find(|l| l.what == "tile lists")
            .map(|l| l.why.clone());
        (plan.passes.iter().any(|p| p.name == "tile classify"), why)
    };
    // 40 x 30 = 1200 tiles: the threshold itself uses them; one tile row fewer does not, and
    // the plan says why.
    assert_eq!(AUTO_MIN_TILES, 1200);
    assert_eq!(tile_passes(320, 240, 8), (true, None));
    let (used, why) = tile_passes(320, 232, 8);
    assert!(!used);
    assert!(why.is_some_and(|w| w.starts_with("1160 tiles, below the 1200")));
    assert!(TileLists::On.used(8, 8, 2) && !TileLists::On.used(4096, 4096, 1));
    assert!(!TileLists::Off.used(4096, 4096, 8));
    // A description that allows one layer never plans them.
    let (used, why) = tile_passes(320, 240, 1);
    assert!(!used && why.is_some(), "{why:?}");
}
