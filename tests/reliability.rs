//! Reliability on lavapipe, validated: invalid settings are typed errors, a long run with
//! periodic reconfiguration keeps host and device memory flat, and two contexts work on two
//! threads.

mod common;

use common::Validated;
use layered_ao::ao::{AoError, AoMethod, AoPass, AoSettings, Preset};
use layered_ao::dual::{DualPass, DualSettings};
use layered_ao::peel::{DepthPeeler, GpuMesh, PeelError, PeelSettings};
use layered_ao::scene::builtin::builtin;
use layered_ao::temporal::{TemporalFilter, TemporalSettings};
use layered_ao::vk::{Gpu, GpuOptions};

#[test]
fn invalid_settings_are_typed_errors() {
    let v = Validated::new();
    let scene = builtin("cornell").expect("scene");
    let mesh = GpuMesh::upload(&v.gpu, &scene.scene.flatten()).expect("mesh");
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let pass = AoPass::new(&v.gpu).expect("ao");
    for (k, w, h, sep) in [
        (0, 8, 8, 0.0),
        (9, 8, 8, 0.0),
        (2, 0, 8, 0.0),
        (2, 8, 0, 0.0),
        (2, 8, 8, -1.0),
        (2, 8, 8, f32::NAN),
    ] {
        let r = peeler.peel(
            &v.gpu,
            &mesh,
            &scene.camera,
            w,
            h,
            &PeelSettings {
                max_layers: k,
                min_separation: sep,
                normals: true,
            },
        );
        assert!(
            matches!(r, Err(PeelError::InvalidSettings(_))),
            "K={k} {w}x{h} sep={sep}"
        );
    }
    let g = peeler
        .peel(&v.gpu, &mesh, &scene.camera, 16, 12, &PeelSettings::default())
        .expect("peel");
    let base = AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius);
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
    for s in bad {
        assert!(
            matches!(
                pass.run(&v.gpu, &g, &scene.camera, &s),
                Err(AoError::InvalidSettings(_))
            ),
            "{s:?}"
        );
    }
    assert!(AoMethod::parse("vxao").is_err() && Preset::parse("extreme").is_err());
    assert!(TemporalFilter::new(
        &v.gpu,
        TemporalSettings {
            history_weight: 1.5,
            ..Default::default()
        }
    )
    .is_err());
    // Crytek-style G-buffer (no normals) given to a method that needs normals.
    let depth_only = peeler
        .peel(
            &v.gpu,
            &mesh,
            &scene.camera,
            16,
            12,
            &PeelSettings {
                normals: false,
                ..Default::default()
            },
        )
        .expect("peel");
    assert!(matches!(
        pass.run(&v.gpu, &depth_only, &scene.camera, &base),
        Err(AoError::MissingInput(_))
    ));
    // After all of that the context still works.
    let ok = pass.run(&v.gpu, &g, &scene.camera, &base).expect("still usable");
    drop((ok, g, depth_only, mesh, peeler, pass));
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
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let pass = AoPass::new(&v.gpu).expect("ao");
    let dual = DualPass::new(&v.gpu).expect("dual");
    let mut temporal = TemporalFilter::new(&v.gpu, TemporalSettings::default()).expect("temporal");
    let scenes: Vec<_> = ["cornell", "nested", "halo"]
        .iter()
        .map(|n| {
            let s = builtin(n).expect("scene");
            let mesh = GpuMesh::upload(&v.gpu, &s.scene.flatten()).expect("mesh");
            (s, mesh)
        })
        .collect();
    let baseline_allocations = v.gpu.live_allocations();
    let sizes = [(24u32, 16u32), (17, 13), (32, 24)];
    let mut rss_after_warmup = None;
    let mut rss_max = 0;
    for frame in 0..1000u32 {
        // Reconfigure every 10 frames: method, layer count, resolution, size and scene.
        let era = frame / 10;
        let method = AoMethod::ALL[(era % 4) as usize];
        let layers = [1, 2, 4][(era % 3) as usize];
        let (w, h) = sizes[(era % 3) as usize];
        let (scene, mesh) = &scenes[(era % 3) as usize];
        let peel = PeelSettings {
            max_layers: layers,
            min_separation: 0.0,
            normals: method.uses_normals(),
        };
        let g = peeler
            .peel(&v.gpu, mesh, &scene.camera, w, h, &peel)
            .expect("peel");
        let mut settings = AoSettings::new(method, Preset::Low, scene.radius);
        settings.frame_index = frame;
        let out = if era % 2 == 0 {
            pass.run(&v.gpu, &g, &scene.camera, &settings).expect("ao")
        } else {
            dual.run(
                &v.gpu,
                &pass,
                &g,
                &scene.camera,
                &settings,
                &DualSettings::default(),
            )
            .expect("dual")
        };
        let filtered = temporal.apply(&v.gpu, &out, &g, &scene.camera).expect("temporal");
        if frame % 97 == 0 {
            let values = v.gpu.read_image_f32(&filtered.image, 0).expect("read");
            assert!(
                values.iter().all(|k| k.is_finite() && (0.0..=1.0).contains(k)),
                "frame {frame}"
            );
        }
        drop((filtered, out, g));
        // Everything of the frame is freed; only the temporal history remains: two alternating
        // slots of four images each (AO, depth, normal, frame count).
        let live = v.gpu.live_allocations();
        assert!(
            live <= baseline_allocations + 2 * 4,
            "frame {frame}: {live} allocations live"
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
    drop((temporal, dual, pass, peeler, scenes));
    v.finish();
}

#[test]
fn two_contexts_on_two_threads() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Gpu>();
    assert_send_sync::<DepthPeeler>();
    assert_send_sync::<AoPass>();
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
            let mesh = GpuMesh::upload(&gpu, &scene.scene.flatten()).expect("mesh");
            let peeler = DepthPeeler::new(&gpu).expect("peeler");
            let pass = AoPass::new(&gpu).expect("ao");
            let mut mean = 0.0;
            for _ in 0..10 {
                let g = peeler
                    .peel(&gpu, &mesh, &scene.camera, 32, 24, &PeelSettings::default())
                    .expect("peel");
                let out = pass
                    .run(
                        &gpu,
                        &g,
                        &scene.camera,
                        &AoSettings::new(AoMethod::SsaoNormal, Preset::Low, scene.radius),
                    )
                    .expect("ao");
                let values = gpu.read_image_f32(&out.image, 0).expect("read");
                mean = values.iter().sum::<f32>() / values.len() as f32;
            }
            drop((mesh, peeler, pass, gpu));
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
    use layered_ao::ao::AoTargets;
    use layered_ao::vk::{ash::vk, Buffer, Image, ImageDesc, MemoryLocation, VkError};
    let v = Validated::new();
    let heap = v.gpu.device_heap_bytes();
    assert!(heap > 0, "the device reports a heap");
    let scene = builtin("cornell").expect("scene");
    let mesh = GpuMesh::upload(&v.gpu, &scene.scene.flatten()).expect("mesh");
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let pass = AoPass::new(&v.gpu).expect("ao");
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

    // With the heap full, the crate's passes refuse with typed errors and leave nothing behind.
    let live_full = v.gpu.live_allocations();
    let peel = peeler.peel(&v.gpu, &mesh, &scene.camera, 8192, 8192, &PeelSettings::default());
    assert!(
        matches!(&peel, Err(PeelError::Vk(e)) if out_of_memory(e)),
        "peel with a full heap: {:?}",
        peel.as_ref().err()
    );
    let targets = AoTargets::new(&v.gpu, 8192, 8192, true);
    assert!(
        matches!(&targets, Err(AoError::Vk(e)) if out_of_memory(e)),
        "AO targets with a full heap: {:?}",
        targets.as_ref().err()
    );
    assert_eq!(
        v.gpu.live_allocations(),
        live_full,
        "a refused request left an allocation"
    );

    // Freed, the same context peels and computes AO as usual.
    drop(held);
    assert_eq!(v.gpu.device_bytes_held(), held_at_start);
    assert_eq!(v.gpu.live_allocations(), allocations_at_start);
    let g = peeler
        .peel(&v.gpu, &mesh, &scene.camera, 32, 24, &PeelSettings::default())
        .expect("peel after recovery");
    let ao = pass
        .run(
            &v.gpu,
            &g,
            &scene.camera,
            &AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius),
        )
        .expect("AO after recovery");
    let values = v.gpu.read_image_f32(&ao.image, 0).expect("read");
    assert!(values.iter().all(|k| (0.0..=1.0).contains(k)));
    assert!(values.iter().any(|k| *k < 1.0), "the room occludes somewhere");
    drop((ao, g, mesh, peeler, pass));
    v.finish();
}
