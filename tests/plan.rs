//! The frame plan against what the passes really allocate (read from the allocator), sky-only
//! frames, and layers growing and shrinking as the scene changes, validated on lavapipe.

mod common;

use common::Validated;
use glam::Vec3;
use layered_ao::ao::{AoMethod, AoPass, AoSettings, AoTargets, Preset, TileLists};
use layered_ao::camera::Camera;
use layered_ao::peel::{DepthPeeler, GpuMesh, PeelSettings};
use layered_ao::plan::{FramePlan, FrameRequest, Resolution, SceneFacts};
use layered_ao::scene::builtin::{builtin, plane_with_floating_box, BUILTIN_NAMES};
use layered_ao::vk::VkError;

const SIZE: (u32, u32) = (64, 48);

fn request(method: AoMethod, max_layers: u32) -> FrameRequest {
    FrameRequest {
        width: SIZE.0,
        height: SIZE.1,
        peel: PeelSettings {
            max_layers,
            min_separation: 0.0,
            normals: method.uses_normals(),
        },
        ao: AoSettings::new(method, Preset::Low, 0.5),
        resolution: Resolution::Full,
        temporal: None,
    }
}

#[test]
fn planned_bytes_equal_allocated_bytes_on_every_scene() {
    let v = Validated::new();
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let pass = AoPass::new(&v.gpu).expect("ao");
    for name in BUILTIN_NAMES {
        let scene = builtin(name).expect("scene");
        let mesh = GpuMesh::upload(&v.gpu, &scene.scene.flatten()).expect("mesh");
        for method in [AoMethod::Ssao, AoMethod::Gtao] {
            // Frame 1 knows nothing; frame 2 plans from frame 1's count.
            let first = FramePlan::new(&request(method, 8), &SceneFacts::default()).expect("plan");
            let g = peeler
                .peel(&v.gpu, &mesh, &scene.camera, SIZE.0, SIZE.1, &first.request.peel)
                .expect("peel");
            let facts = SceneFacts {
                layers_present: Some(g.layers_used()),
            };
            drop(g);
            let plan = FramePlan::new(&request(method, 8), &facts).expect("plan");
            let before = v.gpu.live_allocation_bytes();
            let g = peeler
                .peel(
                    &v.gpu,
                    &mesh,
                    &scene.camera,
                    SIZE.0,
                    SIZE.1,
                    &PeelSettings {
                        max_layers: plan.layers_planned,
                        ..plan.request.peel
                    },
                )
                .expect("peel");
            let allocated = v.gpu.live_allocation_bytes() - before;
            assert_eq!(plan.layers_kept(), g.layers_used(), "{name} {}", method.name());
            // `bytes()` sums each image's `Allocation::size()`, the allocator's own figure.
            assert_eq!(plan.gbuffer_bytes(), g.bytes(), "{name} {}", method.name());
            // The allocator's report also counts the padding it put in front of an allocation
            // to align it inside its memory block (seen: 60 bytes on one image); anything
            // beyond that would be an allocation the plan does not know about.
            let images = g
                .layers
                .iter()
                .map(|l| 1 + l.normal.is_some() as u64)
                .sum::<u64>();
            assert!(
                allocated >= g.bytes() && allocated - g.bytes() < 256 * images,
                "{name} {}: allocator reports {allocated} bytes for {} planned",
                method.name(),
                g.bytes()
            );
            // At most 8 bytes per pixel per layer actually used.
            assert!(plan.bytes_per_pixel_per_layer() <= 8.0);
            if !method.uses_normals() {
                assert!(
                    g.layers.iter().all(|l| l.normal.is_none()),
                    "{name}: Crytek SSAO got normals"
                );
            }
            let out = pass.run(&v.gpu, &g, &scene.camera, &plan.request.ao).expect("ao");
            let ao_image = plan.images.iter().find(|i| i.name == "ao").expect("ao planned");
            assert_eq!(ao_image.bytes, out.image.size_bytes(), "{name}: ao image");
            if *name == "plane" {
                assert_eq!(g.layers_used(), 1, "plane has one layer");
                assert_eq!(plan.layers_planned, 2, "one layer plus the probe");
            }
        }
    }
    drop((peeler, pass));
    v.finish();
}

#[test]
fn sky_only_frames_dispatch_no_ao_work() {
    let v = Validated::new();
    let scene = builtin("cornell").expect("scene");
    let mesh = GpuMesh::upload(&v.gpu, &scene.scene.flatten()).expect("mesh");
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let pass = AoPass::new(&v.gpu).expect("ao");
    // Looking away from the room: nothing in view.
    let away = Camera::look_at(
        Vec3::new(0.0, 0.0, 50.0),
        Vec3::new(0.0, 0.0, 100.0),
        Vec3::Y,
        scene.camera.projection,
    );
    let g = peeler
        .peel(&v.gpu, &mesh, &away, SIZE.0, SIZE.1, &PeelSettings::default())
        .expect("peel");
    assert_eq!(g.layers_used(), 0);
    assert_eq!(g.coverage_px, vec![0], "only the probe layer was peeled");
    for method in AoMethod::ALL {
        let mut settings = AoSettings::new(method, Preset::Ultra, scene.radius);
        settings.blur = Some(Default::default());
        let targets = AoTargets::new(&v.gpu, SIZE.0, SIZE.1, true).expect("targets");
        let dispatches = v
            .gpu
            .submit_once(|rec| {
                pass.record(rec, &g, &away, &settings, 8, &targets)
                    .map_err(|e| VkError::InvalidArgument(e.to_string()))?;
                Ok(rec.dispatches_recorded())
            })
            .expect("ao");
        assert_eq!(dispatches, 0, "{}: no kernel or blur dispatch", method.name());
        let values = v.gpu.read_image_f32(&targets.image, 0).expect("read");
        assert!(values.iter().all(|k| *k == 1.0), "sky is fully visible");
    }
    drop((g, mesh, peeler, pass));
    v.finish();
}

#[test]
fn layers_grow_and_shrink_with_the_scene_without_leaks() {
    let v = Validated::new();
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let baseline = v.gpu.live_allocations();
    let mut facts = SceneFacts::default();
    let mut planned = Vec::new();
    for name in [
        "plane", "nested", "nested", "nested", "nested", "nested", "plane", "plane",
    ] {
        let scene = builtin(name).expect("scene");
        let mesh = GpuMesh::upload(&v.gpu, &scene.scene.flatten()).expect("mesh");
        let plan = FramePlan::new(&request(AoMethod::Gtao, 8), &facts).expect("plan");
        let peel = PeelSettings {
            max_layers: plan.layers_planned,
            ..plan.request.peel
        };
        let g = peeler
            .peel(&v.gpu, &mesh, &scene.camera, SIZE.0, SIZE.1, &peel)
            .expect("peel");
        planned.push(plan.layers_planned);
        facts = SceneFacts {
            layers_present: Some(g.layers_used()),
        };
    }
    // plane: 8 (unknown) -> 2; nested grows one probe layer per frame until its 6 layers fit,
    // then plans 6 + probe; back to plane it shrinks to 1 + probe at once.
    assert_eq!(planned, vec![8, 2, 3, 4, 5, 6, 7, 2]);
    assert_eq!(
        v.gpu.live_allocations(),
        baseline,
        "every frame's images were freed"
    );
    drop(peeler);
    v.finish();
}

/// Big enough that tile counts mean something (16 x 12 tiles).
const TILE_TEST_SIZE: (u32, u32) = (128, 96);

/// Counted on the CPU from the read-back G-buffer: tiles with a surface on layer 0, and tiles
/// with a surface on layer 1.
fn cpu_tile_counts(v: &Validated, g: &layered_ao::peel::LayeredGBuffer) -> (u32, u32) {
    let (w, h) = (g.width as usize, g.height as usize);
    let tile = layered_ao::limits::TILE_PX as usize;
    let (tx, ty) = (w.div_ceil(tile), h.div_ceil(tile));
    let tiles_with_surface = |layer: usize| {
        let Some(l) = g.layers.get(layer) else {
            return 0;
        };
        let depth = v.gpu.read_image_f32(&l.depth, 0).expect("read depth");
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
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let pass = AoPass::new(&v.gpu).expect("ao");
    let scenes = [
        ("plane + box", plane_with_floating_box()),
        ("halo", builtin("halo").expect("halo")),
        ("cornell", builtin("cornell").expect("cornell")),
    ];
    for (name, scene) in &scenes {
        let mesh = GpuMesh::upload(&v.gpu, &scene.scene.flatten()).expect("mesh");
        for method in AoMethod::ALL {
            let peel = PeelSettings {
                max_layers: 4,
                min_separation: 0.0,
                normals: method.uses_normals(),
            };
            let g = peeler
                .peel(&v.gpu, &mesh, &scene.camera, w, h, &peel)
                .expect("peel");
            assert!(g.layers_used() >= 2, "{name}: the test needs deeper layers");
            let mut settings = AoSettings::new(method, Preset::Medium, scene.radius);
            settings.tiles = TileLists::Off;
            let whole = pass.run(&v.gpu, &g, &scene.camera, &settings).expect("untiled");
            let whole = v.gpu.read_image_f32(&whole.image, 0).expect("read");
            settings.tiles = TileLists::On;
            let targets = AoTargets::for_settings(&v.gpu, w, h, &settings, g.layers_used()).expect("targets");
            let tiles = targets.tiles().expect("tile lists for 2+ layers");
            v.gpu
                .submit_once(|rec| {
                    pass.record(rec, &g, &scene.camera, &settings, 8, &targets)
                        .map_err(|e| VkError::InvalidArgument(e.to_string()))
                })
                .expect("tiled");
            let tiled = v.gpu.read_image_f32(&targets.image, 0).expect("read");
            // Same fetches, same arithmetic, same order: the single-layer tiles' parameter
            // block makes the kernels read the missing deeper layers as the empty layers they
            // are, so nothing may differ, not even in the last bit.
            let differing = whole
                .iter()
                .zip(&tiled)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            assert_eq!(differing, 0, "{name} {}: pixels differ", method.name());
            let [single, multi] = tiles.read_dispatch(&v.gpu).expect("dispatch");
            let count = tiles.tile_count();
            let (covered, deeper) = cpu_tile_counts(&v, &g);
            assert_eq!(
                single[0] + multi[0],
                covered,
                "{name} {}: exactly the tiles with a surface are dispatched",
                method.name()
            );
            // The multi-layer list holds every tile with a second layer, and more: the tiles
            // whose kernel reach holds one.
            assert!(
                multi[0] >= deeper && multi[0] <= covered,
                "{name}: {} multi-layer tiles",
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
    }
    drop((peeler, pass));
    v.finish();
}

#[test]
fn plans_list_the_tile_pass_only_where_deeper_layers_are_read() {
    let v = Validated::new();
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let boxed = plane_with_floating_box();
    let plane = builtin("plane").expect("plane");
    for (scene, method, expect_layers, expect_tiles) in [
        (&plane, AoMethod::Gtao, 1, false),
        (&plane, AoMethod::Ssao, 1, false),
        (&boxed, AoMethod::Gtao, 3, true),
        (&boxed, AoMethod::Ssao, 3, true),
    ] {
        let mesh = GpuMesh::upload(&v.gpu, &scene.scene.flatten()).expect("mesh");
        let g = peeler
            .peel(
                &v.gpu,
                &mesh,
                &scene.camera,
                SIZE.0,
                SIZE.1,
                &request(method, 8).peel,
            )
            .expect("peel");
        assert_eq!(g.layers_used(), expect_layers, "{}", scene.name);
        let facts = SceneFacts {
            layers_present: Some(g.layers_used()),
        };
        // Forced on: at this test's size `Auto` leaves them out (checked below).
        let mut req = request(method, 8);
        req.ao.tiles = TileLists::On;
        let plan = FramePlan::new(&req, &facts).expect("plan");
        let names: Vec<&str> = plan.passes.iter().map(|p| p.name).collect();
        let expected: &[&str] = if expect_tiles {
            &["peel", "tile classify", "ao"]
        } else {
            &["peel", "ao"]
        };
        assert_eq!(names, expected, "{} {}", scene.name, method.name());
        let ao = plan.passes.iter().find(|p| p.name == "ao").expect("ao pass");
        assert_eq!(
            ao.repeats,
            1 + expect_tiles as u32,
            "one kernel dispatch per tile list"
        );
        let before = v.gpu.live_allocation_bytes();
        let targets = AoTargets::for_settings(&v.gpu, SIZE.0, SIZE.1, &plan.request.ao, g.layers_used())
            .expect("targets");
        let allocated = v.gpu.live_allocation_bytes() - before;
        assert_eq!(targets.tiles().is_some(), expect_tiles);
        let tile_bytes = targets.tiles().map_or(0, |t| t.bytes());
        assert_eq!(
            plan.tile_bytes(),
            tile_bytes,
            "{}: planned tile bytes",
            scene.name
        );
        // The allocator's own figure: the output image, the parameter block and the tile
        // buffers, with at most the alignment padding seen in front of an allocation.
        let planned = plan.images.iter().find(|i| i.name == "ao").expect("ao").bytes
            + targets.tiles().map_or(0, |t| t.bytes())
            + layered_ao::ao::AoParams::SIZE_BYTES as u64;
        let allocations = 2 + 3 * expect_tiles as u64;
        assert!(
            allocated >= planned && allocated - planned < 256 * allocations,
            "{}: allocator {allocated} for {planned} planned",
            scene.name
        );
        let left_out_tiles = plan
            .left_out
            .iter()
            .any(|l| l.what.starts_with("deeper-layer AO work"));
        assert_eq!(left_out_tiles, expect_tiles);
    }
    drop(peeler);
    v.finish();
}

#[test]
fn auto_tile_lists_follow_the_image_size() {
    let facts = SceneFacts {
        layers_present: Some(3),
    };
    let tile_passes = |width: u32, height: u32| {
        let req = FrameRequest {
            width,
            height,
            ..request(AoMethod::Gtao, 8)
        };
        assert_eq!(req.ao.tiles, TileLists::Auto, "the default");
        let plan = FramePlan::new(&req, &facts).expect("plan");
        let why = plan
            .left_out
            .iter()
            .find(|l| l.what == "tile lists")
            .map(|l| l.why.clone());
        (plan.passes.iter().any(|p| p.name == "tile classify"), why)
    };
    // 40 x 30 = 1200 tiles: the threshold itself uses them; one tile row fewer does not, and
    // the plan says why.
    assert_eq!(layered_ao::ao::tile_classify::AUTO_MIN_TILES, 1200);
    assert_eq!(tile_passes(320, 240), (true, None));
    let (used, why) = tile_passes(320, 232);
    assert!(!used);
    assert!(why.is_some_and(|w| w.starts_with("1160 tiles, below the 1200")));
    assert!(TileLists::On.used(8, 8, 2) && !TileLists::On.used(4096, 4096, 1));
    assert!(!TileLists::Off.used(4096, 4096, 8));
}
