//! The one frame pipeline: the engine path (an engine's own device, command buffers and
//! vertex buffers, frames in flight) equals the crate's own path bit for bit with every
//! capability on; tile lists run on the engine path when the plan says so; the plan is what is
//! allocated; resizes and reconfigurations with every capability toggled leak nothing; frame
//! inputs that do not fit are typed errors. Validated, synchronization validation on.

mod common;

use common::engine::{Engine, ENGINE_LAYOUT};
use common::frames::{assert_planned_is_allocated, Mesh};
use common::Validated;
use glam::DMat4;
use layered_ao::ao::{AoMethod, AoSettings, BlurSettings, Preset, TileLists};
use layered_ao::camera::Camera;
use layered_ao::engine::OutputMode;
use layered_ao::peel::{GpuMesh, MeshDraw, PeelGeometry, PeelSettings, Placement, VertexLayout};
use layered_ao::pipeline::{
    AoPipeline, EngineImage, FrameInputs, GuardBand, InputDesc, OutputDesc, PipelineDesc, PipelineError,
    Resolution, Source,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::scene::FlatMesh;
use layered_ao::temporal::TemporalSettings;
use layered_ao::vk::ash::vk;
use layered_ao::vk::{Buffer, ExternalState, Image, ImageDesc};

/// `flat` in [`ENGINE_LAYOUT`] with u32 indices: the same f32 values as the crate's mesh.
fn engine_bytes(flat: &FlatMesh) -> (Vec<u8>, Vec<u8>) {
    let mut vertices = vec![0u8; flat.positions.len() * ENGINE_LAYOUT.stride_bytes as usize];
    for (i, (p, n)) in flat.positions.iter().zip(&flat.normals).enumerate() {
        let v = &mut vertices[i * 32..(i + 1) * 32];
        for (k, c) in p.to_array().iter().chain(&n.to_array()).enumerate() {
            let at = if k < 3 { 8 + 4 * k } else { 20 + 4 * (k - 3) };
            v[at..at + 4].copy_from_slice(&c.to_le_bytes());
        }
    }
    let indices = flat.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    (vertices, indices)
}

/// The engine's buffers wrapped for the crate.
struct EngineMesh {
    vertices: Buffer,
    indices: Buffer,
    draws: Vec<MeshDraw>,
}

impl EngineMesh {
    fn geometry(&self) -> PeelGeometry<'_> {
        PeelGeometry {
            vertices: &self.vertices,
            layout: ENGINE_LAYOUT,
            indices: &self.indices,
            index_type: vk::IndexType::UINT32,
            draws: &self.draws,
        }
    }
}

fn orbit(base: &Camera, frame: u32) -> Camera {
    // A slow orbit about the vertical axis through the origin: 2 degrees a frame.
    let turn = DMat4::from_rotation_y((2.0f64 * frame as f64).to_radians());
    Camera {
        view_from_world: (base.view_from_world.as_dmat4() * turn).as_mat4(),
        ..*base
    }
}

fn desc_with_everything(
    width: u32,
    height: u32,
    radius: f32,
    layout: VertexLayout,
    fif: u32,
) -> PipelineDesc {
    PipelineDesc {
        width,
        height,
        input: InputDesc::Peel {
            peel: PeelSettings::default(),
            layout,
        },
        ao: AoSettings {
            blur: Some(BlurSettings::default()),
            ..AoSettings::new(AoMethod::Gtao, Preset::Low, radius)
        },
        resolution: Resolution::dual(),
        temporal: Some(TemporalSettings::default()),
        output: OutputDesc::Own,
        frames_in_flight: fif,
        guard_band: GuardBand::Px(8),
        outputs: Default::default(),
    }
}

#[test]
fn the_engine_path_with_everything_and_two_frames_in_flight_equals_the_crate_path() {
    const FRAMES_IN_FLIGHT: usize = 2;
    const FRAMES: u32 = 6;
    let (w, h) = (96, 72);
    let cornell = builtin("cornell").expect("cornell");
    let flat = cornell.scene.flatten();
    let mut engine = Engine::new(FRAMES_IN_FLIGHT);
    let monitor = engine.validation.as_ref().expect("validation").monitor().clone();
    {
        // SAFETY: the context and everything made with it are dropped at the end of this block,
        // before the engine; the queue is used from this thread only.
        let gpu = unsafe { engine.context() };
        let (v, i) = engine_bytes(&flat);
        let wrap = |raw, size: usize, usage| {
            // SAFETY: the engine made `raw` on the device the context wraps, with this size and
            // usage, and destroys it only after the context is gone.
            unsafe { Buffer::from_external(&gpu, raw, size as u64, usage) }.expect("wrap")
        };
        let vertex_raw = engine.buffer(&v, vk::BufferUsageFlags::VERTEX_BUFFER);
        let index_raw = engine.buffer(&i, vk::BufferUsageFlags::INDEX_BUFFER);
        let mesh = EngineMesh {
            vertices: wrap(vertex_raw, v.len(), vk::BufferUsageFlags::VERTEX_BUFFER),
            indices: wrap(index_raw, i.len(), vk::BufferUsageFlags::INDEX_BUFFER),
            draws: vec![MeshDraw {
                first_index: 0,
                index_count: flat.indices.len() as u32,
                vertex_offset: 0,
                placement: Placement::WorldFromModel(DMat4::IDENTITY),
            }],
        };
        let output = Image::new(
            &gpu,
            &ImageDesc::single_layer(
                vk::Format::R32_SFLOAT,
                w,
                h,
                vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
            ),
            "engine output",
        )
        .expect("output");
        let engine_desc = PipelineDesc {
            output: OutputDesc::Engine {
                format: vk::Format::R32_SFLOAT,
                mode: OutputMode::Store,
            },
            ..desc_with_everything(w, h, cornell.radius, ENGINE_LAYOUT, FRAMES_IN_FLIGHT as u32)
        };
        let mut engine_pipeline = AoPipeline::new(&gpu, &engine_desc).expect("engine pipeline");
        let crate_desc = desc_with_everything(w, h, cornell.radius, VertexLayout::CRATE, 1);
        let mut crate_pipeline = AoPipeline::new(&gpu, &crate_desc).expect("crate pipeline");
        let crate_mesh = GpuMesh::upload(&gpu, &flat).expect("mesh");
        let crate_draws = [crate_mesh.draw()];
        let sampled_later = ExternalState::new(
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            vk::PipelineStageFlags2::COPY,
            vk::AccessFlags2::TRANSFER_READ,
        );
        for frame in 0..FRAMES {
            let camera = orbit(&cornell.camera, frame);
            let slot = frame as usize % FRAMES_IN_FLIGHT;
            let cmd = engine.begin(slot);
            let inputs = FrameInputs {
                output: Some(EngineImage {
                    image: &output,
                    before: ExternalState::UNDEFINED,
                    after: sampled_later,
                }),
                ..FrameInputs::new(&camera, Source::Geometry(mesh.geometry()))
            };
            // SAFETY: `cmd` is the engine's, recording, outside rendering, on this thread; the
            // crate's resources outlive its execution (the idle wait below).
            let recorded = unsafe { engine_pipeline.record(cmd, &inputs) }.expect("engine frame");
            engine.submit(slot);
            let crate_frame = crate_pipeline
                .render(&FrameInputs::new(
                    &camera,
                    Source::Geometry(crate_mesh.geometry(&crate_draws)),
                ))
                .expect("crate frame");
            // Cornell has three layers; with the probe every frame records the four allowed,
            // so the two paths, whatever their frames in flight, record the same frames.
            assert_eq!((recorded.layers, crate_frame.layers), (4, 4), "frame {frame}");
        }
        engine.wait_idle();
        let engine_ao = gpu.read_image_f32(engine_pipeline.ao_image(), 0).expect("read");
        let crate_ao = gpu.read_image_f32(crate_pipeline.ao_image(), 0).expect("read");
        let stored = gpu.read_image_f32(&output, 0).expect("read");
        assert!(crate_ao.iter().any(|&k| k < 0.9), "cornell is occluded somewhere");
        assert!(crate_pipeline.has_history() && engine_pipeline.has_history());
        let same = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(
            same(&engine_ao, &crate_ao),
            "the engine path's filtered AO is the crate path's"
        );
        assert!(same(&stored, &engine_ao), "the engine image got the filtered AO");
        drop((engine_pipeline, crate_pipeline, crate_mesh, mesh, output));
        assert_eq!(gpu.live_allocations(), 0, "{:?}", gpu.live_allocation_list());
    }
    drop(engine);
    monitor.assert_clean();
}

/// A floating slab over a floor: deeper layers only under the slab.
fn slab_scene() -> (FlatMesh, Camera, f32) {
    let halo = builtin("halo").expect("halo");
    (halo.scene.flatten(), halo.camera, halo.radius)
}

#[test]
fn tile_lists_run_where_the_plan_says_and_change_nothing() {
    let v = Validated::new();
    let (flat, camera, radius) = slab_scene();
    let mesh = GpuMesh::upload(&v.gpu, &flat).expect("mesh");
    let draws = [mesh.draw()];
    let mut outputs = Vec::new();
    for tiles in [TileLists::Auto, TileLists::Off] {
        let mut desc =
            PipelineDesc::for_mesh(320, 240, AoSettings::new(AoMethod::Hbao, Preset::Low, radius), 4);
        desc.ao.tiles = tiles;
        let mut p = AoPipeline::new(&v.gpu, &desc).expect("pipeline");
        for _ in 0..2 {
            p.render(&FrameInputs::new(
                &camera,
                Source::Geometry(mesh.geometry(&draws)),
            ))
            .expect("frame");
        }
        let plan = p.plan();
        let tiled = plan.passes.iter().any(|pass| pass.name == "tile classify");
        assert_eq!(
            tiled,
            tiles == TileLists::Auto,
            "{tiles:?}: 320x240 has 1200 tiles"
        );
        assert_eq!(tiled, plan.tile_bytes() > 0);
        assert_planned_is_allocated(&plan, p.bytes());
        outputs.push(v.gpu.read_image_f32(p.ao_image(), 0).expect("read"));
    }
    assert_eq!(outputs[0], outputs[1], "tile lists leave every pixel as it was");
    drop((mesh,));
    v.finish();
}

#[test]
fn ten_resize_and_reconfigure_cycles_with_every_capability_toggled_leak_nothing() {
    let v = Validated::new();
    let (flat, camera, radius) = slab_scene();
    let mesh = GpuMesh::upload(&v.gpu, &flat).expect("mesh");
    let draws = [mesh.draw()];
    let base_allocations = v.gpu.live_allocations();
    let sizes = [(64, 48), (80, 64), (48, 40)];
    let mut pipeline = AoPipeline::new(
        &v.gpu,
        &PipelineDesc::for_mesh(64, 48, AoSettings::new(AoMethod::Gtao, Preset::Low, radius), 4),
    )
    .expect("pipeline");
    for cycle in 0..10u32 {
        let method = AoMethod::ALL[cycle as usize % 4];
        let (w, h) = sizes[cycle as usize % sizes.len()];
        let engine_output = cycle % 3 == 1;
        let mut desc = PipelineDesc {
            resolution: if cycle.is_multiple_of(2) {
                Resolution::Full
            } else {
                Resolution::dual()
            },
            temporal: (!cycle.is_multiple_of(3)).then(TemporalSettings::default),
            output: match engine_output {
                true => OutputDesc::Engine {
                    format: vk::Format::R8G8B8A8_UNORM,
                    mode: OutputMode::Multiply,
                },
                false => OutputDesc::Own,
            },
            ..PipelineDesc::for_mesh(w, h, AoSettings::new(method, Preset::Low, radius), 1 + cycle % 4)
        };
        desc.ao.blur = (cycle % 2 == 1).then(BlurSettings::default);
        desc.ao.tiles = if cycle % 4 == 3 {
            TileLists::On
        } else {
            TileLists::Auto
        };
        if cycle % 5 == 4 {
            pipeline.resize(w, h).expect("resize");
        }
        pipeline.reconfigure(&desc).expect("reconfigure");
        let target = Image::new(
            &v.gpu,
            &ImageDesc::single_layer(
                vk::Format::R8G8B8A8_UNORM,
                w,
                h,
                vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_DST,
            ),
            "engine target",
        )
        .expect("target");
        for frame in 0..3 {
            let camera = orbit(&camera, frame);
            let inputs = FrameInputs {
                output: engine_output.then_some(EngineImage {
                    image: &target,
                    before: ExternalState::new(
                        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                        vk::PipelineStageFlags2::CLEAR,
                        vk::AccessFlags2::TRANSFER_WRITE,
                    ),
                    after: ExternalState::UNDEFINED,
                }),
                ..FrameInputs::new(&camera, Source::Geometry(mesh.geometry(&draws)))
            };
            v.gpu
                .submit_once(|rec| {
                    if engine_output {
                        rec.clear_color(&target, [1.0; 4]);
                    }
                    Ok(())
                })
                .expect("clear");
            pipeline
                .render(&inputs)
                .unwrap_or_else(|e| panic!("cycle {cycle}: {e}"));
        }
        let ao = v.gpu.read_image_f32(pipeline.ao_image(), 0).expect("read");
        assert!(
            ao.iter().all(|k| k.is_finite() && (0.0..=1.0).contains(k)),
            "cycle {cycle}"
        );
        let plan = pipeline.plan();
        // The plan lists what the frame holds, and nothing else is alive but the mesh.
        assert_eq!(
            plan.images.len() + plan.buffers.len() + base_allocations + 1,
            v.gpu.live_allocations(),
            "cycle {cycle}: {:?}",
            v.gpu.live_allocation_list()
        );
        drop(target);
    }
    drop(pipeline);
    assert_eq!(
        v.gpu.live_allocations(),
        base_allocations,
        "only the mesh is left"
    );
    drop(mesh);
    v.finish();
}

#[test]
fn inputs_that_do_not_fit_are_typed_errors_and_record_nothing() {
    let v = Validated::new();
    let (flat, camera, radius) = slab_scene();
    let mesh = GpuMesh::upload(&v.gpu, &flat).expect("mesh");
    let draws = [mesh.draw()];
    let desc = PipelineDesc::for_mesh(32, 24, AoSettings::new(AoMethod::Gtao, Preset::Low, radius), 2);
    // Refused descriptions.
    let bad = [
        PipelineDesc { width: 0, ..desc },
        PipelineDesc {
            frames_in_flight: 0,
            ..desc
        },
        PipelineDesc {
            input: InputDesc::Peel {
                peel: PeelSettings {
                    normals: false,
                    ..PeelSettings::default()
                },
                layout: VertexLayout::CRATE,
            },
            ..desc
        },
    ];
    for d in bad {
        assert!(
            matches!(AoPipeline::new(&v.gpu, &d), Err(PipelineError::InvalidDesc(_))),
            "{d:?}"
        );
    }
    let mut p = AoPipeline::new(&v.gpu, &desc).expect("pipeline");
    // A source of another kind, an output the description has not.
    let depth = Image::new(
        &v.gpu,
        &ImageDesc::single_layer(vk::Format::D32_SFLOAT, 32, 24, vk::ImageUsageFlags::SAMPLED),
        "depth",
    )
    .expect("depth");
    let engine_depth = EngineImage {
        image: &depth,
        before: ExternalState::UNDEFINED,
        after: ExternalState::UNDEFINED,
    };
    let wrong_kind = FrameInputs::new(
        &camera,
        Source::Depth {
            depth: engine_depth,
            normals: None,
            surface: None,
        },
    );
    let extra_output = FrameInputs {
        output: Some(engine_depth),
        ..FrameInputs::new(&camera, Source::Geometry(mesh.geometry(&draws)))
    };
    for inputs in [wrong_kind, extra_output] {
        let mut recorded = None;
        v.gpu
            .submit_once(|rec| {
                recorded = Some(p.record_with(rec, &inputs).map(|_| rec.dispatches_recorded()));
                Ok(())
            })
            .expect("submit");
        assert!(
            matches!(recorded, Some(Err(PipelineError::InvalidInput(_)))),
            "{:?}",
            recorded.map(|r| r.map_err(|e| e.to_string()))
        );
    }
    // A refused reconfiguration keeps the old description.
    assert!(p
        .set_ao(&AoSettings {
            radius: -1.0,
            ..desc.ao
        })
        .is_err());
    assert_eq!(p.desc(), &desc);
    p.render(&FrameInputs::new(
        &camera,
        Source::Geometry(mesh.geometry(&draws)),
    ))
    .expect("still works");
    drop((p, depth, mesh));
    v.finish();
}

#[test]
fn a_plane_is_open_and_its_plan_leaves_out_what_it_does_not_need() {
    let v = Validated::new();
    let plane = builtin("plane").expect("plane");
    let mesh = GpuMesh::upload(&v.gpu, &plane.scene.flatten()).expect("mesh");
    let draws = [mesh.draw()];
    let desc = PipelineDesc::for_mesh(
        64,
        48,
        AoSettings::new(AoMethod::Ssao, Preset::Low, plane.radius),
        8,
    );
    let first = AoPipeline::plan_for(&desc).expect("plan");
    assert_eq!(first.layers_planned, 8, "nothing known: every layer");
    let mut p = AoPipeline::new(&v.gpu, &desc).expect("pipeline");
    for _ in 0..2 {
        p.render(&FrameInputs::new(
            &plane.camera,
            Source::Geometry(mesh.geometry(&draws)),
        ))
        .expect("frame");
    }
    let plan = p.plan();
    assert_eq!(plan.layers_planned, 2, "one plane and the probe");
    assert!(
        plan.images.iter().all(|i| !i.name.contains("normal")),
        "ssao peels no normals"
    );
    for what in [
        "normal buffers",
        "history",
        "half-resolution targets",
        "blur targets",
        "layers 2..7",
    ] {
        assert!(plan.left_out.iter().any(|l| l.what == what), "{what}: {plan}");
    }
    assert_planned_is_allocated(&plan, p.bytes());
    let ao = v.gpu.read_image_f32(p.ao_image(), 0).expect("read");
    assert!(ao.iter().all(|&k| k >= 0.99), "an open plane is not occluded");
    drop((p, mesh));
    v.finish();
}

#[test]
fn timers_get_one_region_per_stage_or_per_recorded_pass() {
    use layered_ao::pipeline::Timing;
    use layered_ao::vk::GpuTimer;
    let v = Validated::new();
    let (flat, camera, radius) = slab_scene();
    let mesh = Mesh::upload(&v.gpu, &flat);
    let (w, h) = (64, 48);
    let desc = PipelineDesc {
        output: OutputDesc::Engine {
            format: vk::Format::R32_SFLOAT,
            mode: OutputMode::Store,
        },
        ..desc_with_everything(w, h, radius, VertexLayout::CRATE, 1)
    };
    let mut p = AoPipeline::new(&v.gpu, &desc).expect("pipeline");
    let output = Image::new(
        &v.gpu,
        &ImageDesc::single_layer(
            vk::Format::R32_SFLOAT,
            w,
            h,
            vk::ImageUsageFlags::COLOR_ATTACHMENT,
        ),
        "engine output",
    )
    .expect("output");
    let timer = GpuTimer::new(&v.gpu, 16).expect("timer");
    let mut regions = |timing| {
        timer.reset();
        let inputs = FrameInputs {
            output: Some(EngineImage {
                image: &output,
                before: ExternalState::UNDEFINED,
                after: ExternalState::UNDEFINED,
            }),
            timer: Some((&timer, timing)),
            ..mesh.frame(&camera)
        };
        p.render(&inputs).expect("frame");
        let times = timer.read().expect("timestamps");
        assert!(times.iter().all(|t| t.ms.is_finite() && t.ms >= 0.0), "{times:?}");
        times.into_iter().map(|t| t.name).collect::<Vec<_>>()
    };
    assert_eq!(regions(Timing::Stages), ["gbuffer", "ao", "temporal", "output"]);
    let passes = regions(Timing::Passes);
    // The plan lists the blur after its kernel (and a tile classification before it) as
    // passes of their own; they are recorded by their kernel's pass and timed in its region.
    let plan = p.plan();
    let planned: Vec<&str> = plan
        .passes
        .iter()
        .map(|pass| pass.name)
        .filter(|name| !matches!(*name, "blur" | "tile classify"))
        .collect();
    assert!(plan.passes.iter().any(|pass| pass.name == "blur"), "{plan}");
    assert_eq!(passes, planned);
    drop((p, output, mesh, timer));
    v.finish();
}

#[test]
fn with_frames_in_flight_every_frame_records_what_the_plan_said() {
    // `render` waits, so the newest counts are the last frame's; a slot of an older frame that
    // comes round later must not overwrite them.
    let v = Validated::new();
    let plane = builtin("plane").expect("plane");
    let nested = builtin("nested").expect("nested");
    let meshes = [&plane, &nested].map(|s| GpuMesh::upload(&v.gpu, &s.scene.flatten()).expect("mesh"));
    let draws = [[meshes[0].draw()], [meshes[1].draw()]];
    let desc = PipelineDesc {
        frames_in_flight: 2,
        ..PipelineDesc::for_mesh(
            96,
            72,
            AoSettings::new(AoMethod::Gtao, Preset::Low, nested.radius),
            4,
        )
    };
    let mut p = AoPipeline::new(&v.gpu, &desc).expect("pipeline");
    let mut layers = Vec::new();
    for (frame, s) in [0, 0, 1, 1, 1, 1, 1, 0, 0, 0].into_iter().enumerate() {
        let camera = if s == 0 { &plane.camera } else { &nested.camera };
        let planned = p.plan().layers_planned;
        assert_eq!(planned, p.layers_next());
        let recorded = p
            .render(&FrameInputs::new(
                camera,
                Source::Geometry(meshes[s].geometry(&draws[s])),
            ))
            .expect("frame");
        assert_eq!(recorded.layers, planned, "frame {frame}");
        layers.push(recorded.layers);
    }
    // nested has six layers at its camera, plane one: grow by one a frame, shrink at once.
    assert_eq!(layers, [4, 2, 2, 3, 4, 4, 4, 4, 2, 2]);
    drop((p, meshes));
    v.finish();
}
