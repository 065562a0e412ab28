//! Reliability on lavapipe, validated: invalid settings are typed errors, a long run of one
//! pipeline with periodic reconfiguration keeps host and device memory flat, two contexts
//! work on two threads, and running out of device memory is typed and recoverable.

mod common;

use common::frames::{layers_desc, read_ao, Mesh};
use common::Validated;
use layered_ao::ao::{AoError, AoMethod, AoSettings, Preset};
use layered_ao::peel::{DepthPeeler, GpuMesh, PeelError, PeelSettings, VertexLayout};
use layered_ao::pipeline::{
    AoPipeline, FrameInputs, InputDesc, PipelineDesc, PipelineError, Resolution, Source,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::temporal::TemporalSettings;
use layered_ao::vk::{Gpu, GpuOptions};

fn peel_input(max_layers: u32, min_separation: f32) -> InputDesc {
    InputDesc::Peel {
        peel: PeelSettings {
            max_layers,
            min_separation,
            normals: true,
        },
        layout: VertexLayout::CRATE,
    }
}

#[test]
fn invalid_settings_are_typed_errors() {
    let v = Validated::new();
    let scene = builtin("cornell").expect("scene");
    let flat = scene.scene.flatten();
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let gpu_mesh = GpuMesh::upload(&v.gpu, &flat).expect("mesh");
    let base = AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius);
    let good = PipelineDesc::for_mesh(16, 12, base, 4);
    // Peel settings, for the host-driven peel and for the pipeline alike.
    for (k, w, h, sep) in [
        (0, 8, 8, 0.0),
        (9, 8, 8, 0.0),
        (2, 0, 8, 0.0),
        (2, 8, 0, 0.0),
        (2, 8, 8, -1.0),
        (2, 8, 8, f32::NAN),
    ] {
        let peel = PeelSettings {
            max_layers: k,
            min_separation: sep,
            normals: true,
        };
        let r = peeler.peel(&v.gpu, &gpu_mesh, &scene.camera, w, h, &peel);
        assert!(
            matches!(r, Err(PeelError::InvalidSettings(_))),
            "K={k} {w}x{h} sep={sep}"
        );
        let desc = PipelineDesc {
            width: w,
            height: h,
            input: peel_input(k, sep),
            ..good
        };
        let r = AoPipeline::new(&v.gpu, &desc).err();
        assert!(
            matches!(
                r,
                Some(PipelineError::InvalidDesc(_) | PipelineError::Peel(PeelError::InvalidSettings(_)))
            ),
            "pipeline K={k} {w}x{h} sep={sep}: {r:?}"
        );
    }
    let bad = [
        AoSettings { radius: 0.0, ..base },
        AoSettings { radius: -1.0, ..base },
        AoSettings {
            radius: f32::NAN,
            ..base
        },
        AoSettings {
            radius: f32::INFINITY,
            ..base
        },
        AoSettings {
            directions: 0,
            ..base
        },
        AoSettings { steps: 0, ..base },
        AoSettings {
            directions: 100_000,
            steps: 100_000,
            ..base
        },
        AoSettings {
            intensity: 0.0,
            ..base
        },
        AoSettings {
            thickness: 0.0,
            ..base
        },
        AoSettings {
            radius_px_max: 0.5,
            ..base
        },
    ];
    let mesh = Mesh::upload(&v.gpu, &flat);
    let mut p = AoPipeline::new(&v.gpu, &good).expect("pipeline");
    for s in bad {
        let made = AoPipeline::new(&v.gpu, &PipelineDesc { ao: s, ..good }).err();
        assert!(
            matches!(made, Some(PipelineError::Ao(AoError::InvalidSettings(_)))),
            "{s:?}: {made:?}"
        );
        // A running pipeline refuses them too and keeps its settings.
        let set = p.set_ao(&s).err();
        assert!(
            matches!(set, Some(PipelineError::Ao(AoError::InvalidSettings(_)))),
            "{s:?}: {set:?}"
        );
        assert_eq!(p.desc(), &good);
    }
    assert!(AoMethod::parse("vxao").is_err() && Preset::parse("extreme").is_err());
    let bad_temporal = PipelineDesc {
        temporal: Some(TemporalSettings {
            history_weight: 1.5,
            ..Default::default()
        }),
        ..good
    };
    let r = AoPipeline::new(&v.gpu, &bad_temporal).err();
    assert!(
        matches!(r, Some(PipelineError::Ao(AoError::InvalidSettings(_)))),
        "{r:?}"
    );
    // A Crytek-style G-buffer (no normals) for a method that needs normals: refused when the
    // pipeline is made for one, and a frame of one given to a pipeline made for normals.
    let depth_only = peeler
        .peel(
            &v.gpu,
            &gpu_mesh,
            &scene.camera,
            16,
            12,
            &PeelSettings {
                normals: false,
                ..Default::default()
            },
        )
        .expect("peel");
    let view = depth_only.view();
    let without_normals = layers_desc(&view, &base);
    let r = AoPipeline::new(&v.gpu, &without_normals).err();
    assert!(matches!(r, Some(PipelineError::InvalidDesc(_))), "{r:?}");
    let with_normals = PipelineDesc {
        input: InputDesc::Layers {
            max_layers: 4,
            normals: true,
        },
        ..without_normals
    };
    let mut layers = AoPipeline::new(&v.gpu, &with_normals).expect("pipeline");
    let r = layers
        .render(&FrameInputs::new(&scene.camera, Source::Layers(&view)))
        .err();
    assert!(matches!(r, Some(PipelineError::InvalidInput(_))), "{r:?}");
    // After all of that the context and the pipeline still work.
    p.render(&mesh.frame(&scene.camera)).expect("still usable");
    assert!(read_ao(&v.gpu, &p).iter().any(|&k| k < 1.0));
    drop((p, layers, mesh, gpu_mesh, peeler));
    drop(depth_only);
    v.finish();
}

/// Resident host memory of this process in bytes (Linux), if it can be read.
fn resident_bytes() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

#[test]
fn soak_1000_frames_with_reconfiguration_stays_flat() {
    let v = Validated::new();
    let scenes: Vec<_> = ["cornell", "nested", "halo"]
        .iter()
        .map(|n| {
            let s = builtin(n).expect("scene");
            let mesh = Mesh::upload(&v.gpu, &s.scene.flatten());
            (s, mesh)
        })
        .collect();
    let baseline_allocations = v.gpu.live_allocations();
    let sizes = [(24u32, 16u32), (17, 13), (32, 24)];
    let mut pipeline: Option<AoPipeline> = None;
    let mut rss_after_warmup = None;
    let mut rss_max = 0;
    for frame in 0..1000u32 {
        // Reconfigure every 10 frames: method, layer count, resolution, size and scene, with
        // the temporal filter on throughout; a new scene is a camera cut.
        let era = frame / 10;
        let method = AoMethod::ALL[(era % 4) as usize];
        let layers = [1, 2, 4][(era % 3) as usize];
        let (w, h) = sizes[(era % 3) as usize];
        let (scene, mesh) = &scenes[(era % 3) as usize];
        let desc = PipelineDesc {
            resolution: if era.is_multiple_of(2) {
                Resolution::Full
            } else {
                Resolution::dual()
            },
            temporal: Some(TemporalSettings::default()),
            ..PipelineDesc::for_mesh(w, h, AoSettings::new(method, Preset::Low, scene.radius), layers)
        };
        let p = match &mut pipeline {
            Some(p) => {
                if frame.is_multiple_of(10) {
                    p.reconfigure(&desc).expect("reconfigure");
                }
                p
            }
            none => none.insert(AoPipeline::new(&v.gpu, &desc).expect("pipeline")),
        };
        let inputs = FrameInputs {
            camera_cut: frame.is_multiple_of(10),
            ..mesh.frame(&scene.camera)
        };
        p.render(&inputs).expect("frame");
        if frame.is_multiple_of(97) {
            let values = read_ao(&v.gpu, p);
            assert!(
                values.iter().all(|k| k.is_finite() && (0.0..=1.0).contains(k)),
                "frame {frame}"
            );
        }
        // Device memory: the frame's resources, and for one frame after a change of plan what
        // it retired; once an era's layer count has settled, exactly what the plan lists.
        let live = v.gpu.live_allocations() - baseline_allocations;
        let plan = p.plan();
        let planned = plan.images.len() + plan.buffers.len();
        if frame % 10 == 9 {
            assert_eq!(live, planned, "frame {frame}: {:?}", v.gpu.live_allocation_list());
        }
        assert!(
            live <= 2 * planned,
            "frame {frame}: {live} allocations live, {planned} planned"
        );
        if let Some(rss) = resident_bytes() {
            if frame == 100 {
                rss_after_warmup = Some(rss);
            }
            rss_max = rss_max.max(rss);
        }
    }
    // Host memory: after 100 warm-up frames (caches, pools and lavapipe's shader variants are
    // in place) the resident size may wander by allocator slack but not grow per frame; 32 MiB
    // over 900 frames would be a leak of 36 KiB per frame, far above any slack.
    if let Some(start) = rss_after_warmup {
        let growth = rss_max.saturating_sub(start);
        eprintln!("soak: resident {start} bytes after warm-up, peak {rss_max}, growth {growth}");
        assert!(
            growth < 32 << 20,
            "resident memory grew by {growth} bytes after warm-up"
        );
    }
    drop(pipeline);
    assert_eq!(
        v.gpu.live_allocations(),
        baseline_allocations,
        "the pipeline left allocations"
    );
    drop(scenes);
    v.finish();
}

#[test]
fn two_contexts_on_two_threads() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Gpu>();
    assert_send_sync::<DepthPeeler>();
    assert_send_sync::<AoPipeline>();
    assert_send_sync::<layered_ao::vk::Image>();
    let run = |name: &'static str| {
        std::thread::spawn(move || {
            let gpu = Gpu::new(&GpuOptions {
                validation: true,
                ..Default::default()
            })
            .expect("gpu");
            let monitor = gpu.validation().expect("monitor");
            let scene = builtin(name).expect("scene");
            let mesh = Mesh::upload(&gpu, &scene.scene.flatten());
            let settings = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, scene.radius);
            let mut p =
                AoPipeline::new(&gpu, &PipelineDesc::for_mesh(32, 24, settings, 4)).expect("pipeline");
            let mut mean = 0.0;
            for _ in 0..10 {
                p.render(&mesh.frame(&scene.camera)).expect("frame");
                let values = read_ao(&gpu, &p);
                mean = values.iter().sum::<f32>() / values.len() as f32;
            }
            drop((mesh, p, gpu));
            (mean, monitor.counts().total())
        })
    };
    let (a, b) = (run("cornell"), run("spheres"));
    for (name, handle) in [("cornell", a), ("spheres", b)] {
        let (mean, messages) = handle.join().expect("thread finished");
        assert!(mean > 0.0 && mean <= 1.0, "{name}: mean AO {mean}");
        assert_eq!(messages, 0, "{name}: validation messages");
    }
}

/// Device memory runs out: every request past the heap is a typed `OutOfDeviceMemory` that
/// allocates nothing, and the context goes on working once memory is freed. On lavapipe the
/// refusal comes from the crate's own account (its driver would accept far more than its heap,
/// backed by host memory); a discrete GPU's driver may refuse first, with `Allocation`.
#[test]
fn device_memory_exhaustion_is_typed_and_recoverable() {
    use layered_ao::vk::{ash::vk, Buffer, Image, ImageDesc, MemoryLocation, VkError};
    let v = Validated::new();
    let heap = v.gpu.device_heap_bytes();
    assert!(heap > 0, "the device reports a heap");
    let scene = builtin("cornell").expect("scene");
    let flat = scene.scene.flatten();
    let gpu_mesh = GpuMesh::upload(&v.gpu, &flat).expect("mesh");
    let mesh = Mesh::upload(&v.gpu, &flat);
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let desc = PipelineDesc::for_mesh(
        32,
        24,
        AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius),
        4,
    );
    // A pipeline made while memory is plentiful, to resize once it is not.
    let mut running = AoPipeline::new(&v.gpu, &desc).expect("pipeline");
    let held_at_start = v.gpu.device_bytes_held();
    let allocations_at_start = v.gpu.live_allocations();
    let out_of_memory = |e: &VkError| matches!(e, VkError::OutOfDeviceMemory { .. } | VkError::Allocation(_));

    // One buffer larger than the whole heap.
    match Buffer::new(
        &v.gpu,
        heap + 1,
        vk::BufferUsageFlags::STORAGE_BUFFER,
        MemoryLocation::GpuOnly,
        "too large",
    ) {
        Err(e) => assert!(out_of_memory(&e), "{e}"),
        Ok(_) => panic!("a buffer larger than the heap was accepted"),
    }

    // Fill the heap with 256 MiB images until a refusal; it must come by the heap size.
    let chunk = ImageDesc {
        format: vk::Format::R32_SFLOAT,
        width: 8192,
        height: 8192,
        layers: 1,
        usage: vk::ImageUsageFlags::STORAGE,
    };
    let mut held = Vec::new();
    let refusal = loop {
        match Image::new(&v.gpu, &chunk, "filler") {
            Ok(img) => held.push(img),
            Err(e) => break e,
        }
        assert!(
            (held.len() as u64) * 256 * 1024 * 1024 <= heap,
            "{} x 256 MiB accepted on a {heap}-byte heap",
            held.len()
        );
    };
    assert!(out_of_memory(&refusal), "{refusal}");
    println!(
        "heap {heap} bytes: {} x 256 MiB images fit; then: {refusal}",
        held.len()
    );

    // With the heap full, the crate refuses with typed errors and leaves nothing behind: the
    // host-driven peel, a new pipeline, and a running pipeline's resize (which keeps its size).
    let live_full = v.gpu.live_allocations();
    let peel = peeler.peel(
        &v.gpu,
        &gpu_mesh,
        &scene.camera,
        8192,
        8192,
        &PeelSettings::default(),
    );
    assert!(
        matches!(&peel, Err(PeelError::Vk(e)) if out_of_memory(e)),
        "peel with a full heap: {:?}",
        peel.as_ref().err()
    );
    let big = PipelineDesc {
        width: 8192,
        height: 8192,
        ..desc
    };
    let made = AoPipeline::new(&v.gpu, &big);
    assert!(
        matches!(&made, Err(PipelineError::Vk(e)) if out_of_memory(e)),
        "pipeline with a full heap: {:?}",
        made.as_ref().err()
    );
    let resized = running.resize(8192, 8192);
    assert!(
        matches!(&resized, Err(PipelineError::Vk(e)) if out_of_memory(e)),
        "resize with a full heap: {resized:?}"
    );
    assert_eq!(
        (running.desc().width, running.desc().height),
        (32, 24),
        "a refused size keeps the old one"
    );
    assert_eq!(
        v.gpu.live_allocations(),
        live_full,
        "a refused request left an allocation"
    );
    running
        .render(&mesh.frame(&scene.camera))
        .expect("the old size still renders");

    // Freed, the same context and pipeline go on as usual.
    drop(held);
    assert_eq!(v.gpu.device_bytes_held(), held_at_start);
    assert_eq!(v.gpu.live_allocations(), allocations_at_start);
    let g = peeler
        .peel(&v.gpu, &gpu_mesh, &scene.camera, 32, 24, &PeelSettings::default())
        .expect("peel after recovery");
    running.resize(48, 36).expect("resize after recovery");
    running
        .render(&mesh.frame(&scene.camera))
        .expect("AO after recovery");
    let values = read_ao(&v.gpu, &running);
    assert_eq!(values.len(), 48 * 36);
    assert!(values.iter().all(|k| (0.0..=1.0).contains(k)));
    assert!(values.iter().any(|k| *k < 1.0), "the room occludes somewhere");
    drop((running, g, mesh, gpu_mesh, peeler));
    v.finish();
}
