//! The frame plan against what the passes really allocate (read from the allocator), sky-only
//! frames, and layers growing and shrinking as the scene changes, validated on lavapipe.

mod common;

use common::Validated;
use glam::Vec3;
use layered_ao::ao::{AoMethod, AoPass, AoSettings, AoTargets, Preset};
use layered_ao::camera::Camera;
use layered_ao::peel::{DepthPeeler, GpuMesh, PeelSettings};
use layered_ao::plan::{FramePlan, FrameRequest, Resolution, SceneFacts};
use layered_ao::scene::builtin::{builtin, BUILTIN_NAMES};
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
