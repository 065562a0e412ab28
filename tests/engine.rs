//! Engine integration: the test is an engine. It creates its own instance (with the
//! validation layer and synchronization validation), device, allocator and depth pre-pass
//! (examples/integrate/engine.rs), renders a built-in scene with a reversed-infinite
//! projection, hands an [`AoPipeline`] made for its depth (`InputDesc::Depth`) its depth,
//! normals and output image (`OutputDesc::Engine`), and compares the AO with the crate's own
//! path (the same pipeline over the crate's peel, K = 1) on the same scene and camera. Every
//! test ends with zero validation messages, object tracking at the engine's device
//! destruction included, and no live allocation.

#[path = "../examples/integrate/engine.rs"]
mod engine;
#[path = "common/engine_io.rs"]
mod engine_io;

use engine::{Engine, EngineImage as RawImage, NORMAL_FORMAT};
use engine_io::{
    depth_next, depth_written, expect_err, finish, reversed_infinite_camera, NORMALS_WRITTEN,
    SAMPLED_BY_ENGINE,
};
use layered_ao::ao::{AoMethod, AoSettings, BlurSettings, Preset};
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::engine::{NormalEncoding, NormalSpace, NormalsDesc, OutputMode};
use layered_ao::peel::{GpuMesh, MeshDraw};
use layered_ao::pipeline::{
    AoPipeline, EngineImage, FrameInputs, GuardBand, InputDesc, OutputDesc, PipelineDesc, PipelineError,
    Resolution, Source,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::vk::ash::vk;
use layered_ao::vk::{ExternalState, Gpu, Image, ImageDesc, VkError};

const WIDTH: u32 = 160;
const HEIGHT: u32 = 120;

/// The engine's images for one size, and the crate's wrappers of them.
struct Targets {
    depth: RawImage,
    normals: RawImage,
    output: RawImage,
}

struct Wrapped {
    depth: Image,
    normals: Image,
    output: Image,
}

impl Targets {
    fn new(engine: &Engine, depth_format: vk::Format, width: u32, height: u32) -> engine::EngineResult<Self> {
        Ok(Self {
            depth: engine.create_image(
                depth_format,
                width,
                height,
                vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | vk::ImageUsageFlags::SAMPLED,
            )?,
            normals: engine.create_image(
                NORMAL_FORMAT,
                width,
                height,
                vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::SAMPLED,
            )?,
            output: engine.create_image(
                vk::Format::R32_SFLOAT,
                width,
                height,
                // Sampled by the engine's lighting, read back by the test.
                vk::ImageUsageFlags::COLOR_ATTACHMENT
                    | vk::ImageUsageFlags::SAMPLED
                    | vk::ImageUsageFlags::TRANSFER_SRC,
            )?,
        })
    }

    fn wrap(&self, gpu: &Gpu) -> Result<Wrapped, VkError> {
        Ok(Wrapped {
            depth: self.depth.wrap(gpu, "engine depth")?,
            normals: self.normals.wrap(gpu, "engine normals")?,
            output: self.output.wrap(gpu, "engine output")?,
        })
    }

    fn destroy(self, engine: &Engine) {
        for img in [self.depth, self.normals, self.output] {
            engine.destroy_image(img).expect("engine image freed");
        }
    }
}

/// Renders the engine's depth and normals and records the crate's AO into the output, one
/// frame; returns the output read back.
#[allow(clippy::too_many_arguments)]
fn engine_frame(
    engine: &Engine,
    gpu: &Gpu,
    pass: &engine::DepthPass,
    mesh: &engine::Mesh,
    targets: &Targets,
    wrapped: &Wrapped,
    renderer: &mut AoPipeline,
    camera: &Camera,
    fov_y_rad: f32,
    near: f32,
    use_normals: bool,
) -> Vec<f32> {
    record_engine_frame(
        engine,
        pass,
        mesh,
        targets,
        wrapped,
        renderer,
        camera,
        fov_y_rad,
        near,
        use_normals,
    );
    gpu.read_image_f32(&wrapped.output, 0).expect("output readback")
}

/// The frame of [`engine_frame`], submitted by the engine and waited for, without readback.
#[allow(clippy::too_many_arguments)]
fn record_engine_frame(
    engine: &Engine,
    pass: &engine::DepthPass,
    mesh: &engine::Mesh,
    targets: &Targets,
    wrapped: &Wrapped,
    renderer: &mut AoPipeline,
    camera: &Camera,
    fov_y_rad: f32,
    near: f32,
    use_normals: bool,
) {
    let aspect = targets.depth.width as f32 / targets.depth.height as f32;
    let clip_from_world = engine::reversed_infinite(fov_y_rad, aspect, near) * camera.view_from_world;
    let depth_format = targets.depth.format;
    engine
        .run_frame(|cmd| {
            engine.record_depth_pass(
                cmd,
                pass,
                mesh,
                &targets.depth,
                &targets.normals,
                clip_from_world,
                camera.view_from_world,
            );
            let frame = engine_inputs(
                camera,
                EngineImage {
                    image: &wrapped.depth,
                    before: depth_written(depth_format),
                    after: depth_next(depth_format),
                },
                use_normals.then_some(EngineImage {
                    image: &wrapped.normals,
                    before: NORMALS_WRITTEN,
                    after: NORMALS_WRITTEN,
                }),
                EngineImage {
                    image: &wrapped.output,
                    before: ExternalState::UNDEFINED,
                    after: SAMPLED_BY_ENGINE,
                },
            );
            // SAFETY: `cmd` is the engine's, recording, outside rendering; everything lives
            // until run_frame's fence wait returns.
            unsafe { renderer.record(cmd, &frame) }?;
            Ok(())
        })
        .expect("engine frame");
}

/// An engine's frame: its depth (`InputDesc::Depth`), with its normals or normals
/// reconstructed from depth, k_A stored into its R32F image.
fn desc(
    settings: AoSettings,
    depth_format: vk::Format,
    normals: bool,
    width: u32,
    height: u32,
) -> PipelineDesc {
    PipelineDesc {
        width,
        height,
        input: InputDesc::Depth {
            format: depth_format,
            normals: normals.then_some(NormalsDesc {
                format: NORMAL_FORMAT,
                encoding: NormalEncoding::SignedXyz,
                space: NormalSpace::View,
            }),
            surface: None,
        },
        ao: settings,
        resolution: Resolution::Full,
        temporal: None,
        output: output_desc(vk::Format::R32_SFLOAT, OutputMode::Store),
        frames_in_flight: 1,
        // A depth buffer has no pixels beyond the frame.
        guard_band: GuardBand::Off,
        outputs: Default::default(),
    }
}

fn output_desc(format: vk::Format, mode: OutputMode) -> OutputDesc {
    OutputDesc::Engine { format, mode }
}

/// One engine frame's inputs: its depth and normals, and the image the AO goes into.
fn engine_inputs<'a>(
    camera: &'a Camera,
    depth: EngineImage<'a>,
    normals: Option<EngineImage<'a>>,
    output: EngineImage<'a>,
) -> FrameInputs<'a> {
    FrameInputs {
        output: Some(output),
        ..FrameInputs::new(
            camera,
            Source::Depth {
                depth,
                normals,
                surface: None,
            },
        )
    }
}

/// `frame` with the engine's normals as well.
fn with_normals<'a>(frame: FrameInputs<'a>, normals: EngineImage<'a>) -> FrameInputs<'a> {
    let Source::Depth { depth, .. } = frame.source else {
        unreachable!("an engine frame has a depth source")
    };
    FrameInputs {
        source: Source::Depth {
            depth,
            normals: Some(normals),
            surface: None,
        },
        ..frame
    }
}

/// Mean and 99th percentile of |a - b| over the pixels where `mask` holds.
fn diff_stats(a: &[f32], b: &[f32], mask: &[bool]) -> (f64, f64, usize) {
    let mut d: Vec<f64> = a
        .iter()
        .zip(b)
        .zip(mask)
        .filter(|(_, m)| **m)
        .map(|((x, y), _)| (*x as f64 - *y as f64).abs())
        .collect();
    d.sort_by(|x, y| x.total_cmp(y));
    let n = d.len();
    let mean = d.iter().sum::<f64>() / n.max(1) as f64;
    let p99 = d
        .get((n * 99 / 100).min(n.saturating_sub(1)))
        .copied()
        .unwrap_or(0.0);
    (mean, p99, n)
}

/// The engine path against the crate's own path on one scene, with the engine's normals and
/// with normals reconstructed from its depth.
fn compare_with_crate_path(scene: &str, share_allocator: bool, depth_format: vk::Format) {
    let engine = Engine::new(true).expect("engine");
    let gpu = engine
        .layered_ao(share_allocator)
        .expect("context over the engine's device");
    assert_eq!(gpu.uses_shared_allocator(), share_allocator);
    let b = builtin(scene).expect("scene");
    let flat = b.scene.flatten();
    let (camera, fov_y_rad, near) = reversed_infinite_camera(scene);
    let settings = AoSettings::new(AoMethod::Gtao, Preset::Medium, b.radius);

    // The crate's own path, on the engine's device: the pipeline over the crate's peel of
    // one layer with normals.
    let gpu_mesh = GpuMesh::upload(&gpu, &flat).expect("mesh");
    let draws: [MeshDraw; 1] = [gpu_mesh.draw()];
    let mut own =
        AoPipeline::new(&gpu, &PipelineDesc::for_mesh(WIDTH, HEIGHT, settings, 1)).expect("pipeline");
    own.render(&FrameInputs::new(
        &camera,
        Source::Geometry(gpu_mesh.geometry(&draws)),
    ))
    .expect("AO");
    let own_ao = gpu.read_image_f32(own.ao_image(), 0).expect("readback");
    let own_layer = own.gbuffer().read_layer(&gpu, 0).expect("layer");

    // The engine path.
    let pass = engine.create_depth_pass(depth_format).expect("depth pass");
    let mesh = engine.upload_mesh(&flat).expect("engine mesh");
    let targets = Targets::new(&engine, depth_format, WIDTH, HEIGHT).expect("engine images");
    let wrapped = targets.wrap(&gpu).expect("wrapped");
    let mut results = Vec::new();
    for use_normals in [true, false] {
        let mut renderer = AoPipeline::new(&gpu, &desc(settings, depth_format, use_normals, WIDTH, HEIGHT))
            .expect("pipeline");
        let ao = engine_frame(
            &engine,
            &gpu,
            &pass,
            &mesh,
            &targets,
            &wrapped,
            &mut renderer,
            &camera,
            fov_y_rad,
            near,
            use_normals,
        );
        let imported = renderer.gbuffer().read_layer(&gpu, 0).expect("imported layer");
        results.push((use_normals, ao, imported));
    }
    let geometry: Vec<bool> = own_layer.depth.iter().map(|d| d.is_finite()).collect();
    for (use_normals, ao, imported) in &results {
        // Depth: same triangles through two projection matrices built differently (the crate's
        // and glam's), so a silhouette pixel may flip between surfaces; everywhere else the
        // reconstruction is n / z, one rounding of the stored depth.
        let both: Vec<bool> = own_layer
            .depth
            .iter()
            .zip(&imported.depth)
            .map(|(a, b)| a.is_finite() && b.is_finite())
            .collect();
        let rel: Vec<f32> = own_layer
            .depth
            .iter()
            .zip(&imported.depth)
            .map(|(a, b)| ((a - b) / a).abs())
            .collect();
        let zeros = vec![0.0f32; rel.len()];
        let (mean_rel, p99_rel, n) = diff_stats(&rel, &zeros, &both);
        let sky_flips = own_layer
            .depth
            .iter()
            .zip(&imported.depth)
            .filter(|(a, b)| a.is_finite() != b.is_finite())
            .count();
        let (mean, p99, _) = diff_stats(ao, &own_ao, &geometry);
        eprintln!(
            "{scene} {depth_format:?} shared={share_allocator} normals={}: depth rel mean {mean_rel:.2e} p99 \
             {p99_rel:.2e} over {n} px, {sky_flips} sky flips; AO |diff| mean {mean:.4} p99 {p99:.4}",
            if *use_normals { "engine" } else { "reconstructed" }
        );
        // D32: the interpolated depth of the two rasterisations agrees to f32 rounding (1e-6
        // relative); D24 holds z = n/d in 24 bits (step 6e-8, relative dz/z = 6e-8 d/n: 1e-5 at
        // the far wall of these scenes, d/n < 200).
        let depth_tolerance = if depth_format == vk::Format::D32_SFLOAT {
            1e-5
        } else {
            1e-4
        };
        assert!(p99_rel < depth_tolerance, "depth p99 relative error {p99_rel}");
        // At most the silhouette pixels (a 1-px band) may disagree on sky vs geometry.
        assert!(sky_flips * 100 < n, "{sky_flips} pixels disagree on sky");
        // AO: the engine's normals are the same interpolated normals as the peel's (f16 xyz
        // against octahedral RG16F, both about 1e-3), so only single pixels may differ, and a
        // depth decoded with the wrong projection shifts the whole image by far more than 0.01.
        // Reconstructed normals are face normals: flat faces agree, pixels beside a crease
        // take the neighbour on their own face, and curved surfaces (spheres) are faceted.
        // Measured on lavapipe: engine normals mean <= 1e-4, p99 0; reconstructed mean <= 0.0014,
        // p99 <= 0.037 (spheres, faceted). The bounds are about 3x that and still far below a
        // systematic error.
        let (mean_max, p99_max) = if *use_normals { (0.002, 0.01) } else { (0.005, 0.1) };
        assert!(mean < mean_max && p99 < p99_max, "AO mean {mean} p99 {p99}");
    }
    drop(wrapped);
    targets.destroy(&engine);
    engine.destroy_mesh(mesh).expect("mesh freed");
    engine.destroy_depth_pass(pass);
    drop((own, gpu_mesh));
    assert_eq!(gpu.live_allocations(), 0, "crate allocations left");
    drop(gpu);
    finish(engine);
}

#[test]
fn engine_depth_matches_the_crates_own_path_with_a_shared_allocator() {
    compare_with_crate_path("cornell", true, vk::Format::D32_SFLOAT);
}

#[test]
fn engine_depth_matches_the_crates_own_path_with_the_crates_allocator() {
    compare_with_crate_path("spheres", false, vk::Format::D32_SFLOAT);
}

#[test]
fn d24_s8_depth_matches_too() {
    compare_with_crate_path("stairs", true, vk::Format::D24_UNORM_S8_UINT);
}

/// A fresh engine with validation, the crate's context over it, and one set of its images.
struct Rig {
    gpu: Gpu,
    targets: Option<Targets>,
    wrapped: Option<Wrapped>,
    engine: Engine,
}

impl Rig {
    fn new(share_allocator: bool, depth_format: vk::Format, width: u32, height: u32) -> Self {
        let engine = Engine::new(true).expect("engine");
        let gpu = engine.layered_ao(share_allocator).expect("context");
        let targets = Targets::new(&engine, depth_format, width, height).expect("images");
        let wrapped = targets.wrap(&gpu).expect("wrapped");
        Self {
            gpu,
            targets: Some(targets),
            wrapped: Some(wrapped),
            engine,
        }
    }

    fn wrapped(&self) -> &Wrapped {
        self.wrapped.as_ref().expect("images")
    }

    fn replace_targets(&mut self, depth_format: vk::Format, width: u32, height: u32) {
        drop(self.wrapped.take());
        if let Some(t) = self.targets.take() {
            t.destroy(&self.engine);
        }
        let targets = Targets::new(&self.engine, depth_format, width, height).expect("images");
        self.wrapped = Some(targets.wrap(&self.gpu).expect("wrapped"));
        self.targets = Some(targets);
    }

    fn finish(mut self) {
        drop(self.wrapped.take());
        if let Some(t) = self.targets.take() {
            t.destroy(&self.engine);
        }
        assert_eq!(self.gpu.live_allocations(), 0, "crate allocations left");
        let Rig { gpu, engine, .. } = self;
        drop(gpu);
        finish(engine);
    }
}

/// A D32 depth and a stored output for `camera`, without normals.
fn frame_for<'a>(camera: &'a Camera, depth: &'a Image, output: &'a Image) -> FrameInputs<'a> {
    engine_inputs(
        camera,
        EngineImage {
            image: depth,
            before: depth_written(vk::Format::D32_SFLOAT),
            after: depth_next(vk::Format::D32_SFLOAT),
        },
        None,
        EngineImage {
            image: output,
            before: ExternalState::UNDEFINED,
            after: SAMPLED_BY_ENGINE,
        },
    )
}

type ErrorCheck = fn(&PipelineError) -> bool;

#[test]
fn misuse_gets_typed_errors_and_records_nothing() {
    let rig = Rig::new(true, vk::Format::D32_SFLOAT, WIDTH, HEIGHT);
    let gpu = &rig.gpu;
    let settings = AoSettings::new(AoMethod::Hbao, Preset::Low, 0.5);
    let good = desc(settings, vk::Format::D32_SFLOAT, false, WIDTH, HEIGHT);

    // Formats the renderer does not take.
    let unsupported = |e: &PipelineError| matches!(e, PipelineError::Vk(VkError::UnsupportedFormat { .. }));
    let bad_depth = PipelineDesc {
        input: InputDesc::Depth {
            format: vk::Format::R32_SFLOAT,
            normals: None,
            surface: None,
        },
        ..good
    };
    expect_err(
        AoPipeline::new(gpu, &bad_depth),
        "colour format as depth",
        unsupported,
    );
    let bad_output = PipelineDesc {
        output: output_desc(vk::Format::R8G8B8A8_UNORM, OutputMode::Store),
        ..good
    };
    expect_err(
        AoPipeline::new(gpu, &bad_output),
        "RGBA8 stored output",
        unsupported,
    );
    let bad_normals = PipelineDesc {
        input: InputDesc::Depth {
            format: vk::Format::D32_SFLOAT,
            normals: Some(NormalsDesc {
                format: vk::Format::R8_UNORM,
                encoding: NormalEncoding::UnsignedXyz,
                space: NormalSpace::World,
            }),
            surface: None,
        },
        ..good
    };
    expect_err(
        AoPipeline::new(gpu, &bad_normals),
        "one-channel normals",
        unsupported,
    );
    let bad_settings = PipelineDesc {
        ao: AoSettings {
            radius: -1.0,
            ..settings
        },
        ..good
    };
    expect_err(AoPipeline::new(gpu, &bad_settings), "negative radius", |e| {
        matches!(e, PipelineError::Ao(_))
    });

    // Frames that do not fit the renderer.
    let mut renderer = AoPipeline::new(gpu, &good).expect("pipeline");
    let camera = reversed_infinite_camera("cornell").0;
    let w = rig.wrapped();
    let engine = &rig.engine;
    let small = engine
        .create_image(
            vk::Format::D32_SFLOAT,
            WIDTH / 2,
            HEIGHT,
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | vk::ImageUsageFlags::SAMPLED,
        )
        .expect("image");
    let unsampled = engine
        .create_image(
            vk::Format::D32_SFLOAT,
            WIDTH,
            HEIGHT,
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
        )
        .expect("image");
    let d16 = engine
        .create_image(
            vk::Format::D16_UNORM,
            WIDTH,
            HEIGHT,
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | vk::ImageUsageFlags::SAMPLED,
        )
        .expect("image");
    let wrap = |img: &RawImage| {
        let d = ImageDesc {
            format: img.format,
            width: img.width,
            height: img.height,
            layers: 1,
            usage: img.usage,
        };
        // SAFETY: as in Targets::wrap.
        unsafe { Image::from_external(gpu, img.raw, &d, ExternalState::UNDEFINED, "misuse") }
    };
    let (small_w, unsampled_w, d16_w) = (
        wrap(&small).expect("wrap"),
        wrap(&unsampled).expect("wrap"),
        wrap(&d16).expect("wrap"),
    );
    // A descriptor that lies about the format is refused before Vulkan sees the handle.
    let lying = ImageDesc {
        format: vk::Format::UNDEFINED,
        width: WIDTH,
        height: HEIGHT,
        layers: 1,
        usage: vk::ImageUsageFlags::SAMPLED,
    };
    // SAFETY: refused before any Vulkan call with the handle.
    let refused = unsafe { Image::from_external(gpu, small.raw, &lying, ExternalState::UNDEFINED, "lie") };
    assert!(
        matches!(refused, Err(VkError::UnsupportedFormat { .. })),
        "undefined format accepted"
    );

    let dispatches = gpu
        .submit_once(|rec| {
            let cases: [(&str, FrameInputs<'_>, ErrorCheck); 5] = [
                ("half-width depth", frame_for(&camera, &small_w, &w.output), |e| {
                    matches!(e, PipelineError::SizeMismatch { image: "depth", .. })
                }),
                (
                    "depth without SAMPLED",
                    frame_for(&camera, &unsampled_w, &w.output),
                    |e| matches!(e, PipelineError::Vk(VkError::MissingUsage { .. })),
                ),
                (
                    "D16 depth for a D32 renderer",
                    frame_for(&camera, &d16_w, &w.output),
                    |e| matches!(e, PipelineError::FormatMismatch { .. }),
                ),
                ("depth as output", frame_for(&camera, &w.depth, &w.depth), |e| {
                    matches!(e, PipelineError::FormatMismatch { image: "output", .. })
                }),
                (
                    "normals the renderer was not made for",
                    with_normals(
                        frame_for(&camera, &w.depth, &w.output),
                        EngineImage {
                            image: &w.normals,
                            before: NORMALS_WRITTEN,
                            after: NORMALS_WRITTEN,
                        },
                    ),
                    |e| matches!(e, PipelineError::InvalidInput(_)),
                ),
            ];
            for (what, inputs, check) in cases {
                expect_err(renderer.record_with(rec, &inputs), what, check);
            }
            // The output cannot be left for sampling without SAMPLED usage.
            let unsampled_output = FrameInputs {
                output: Some(EngineImage {
                    image: &unsampled_w,
                    before: ExternalState::UNDEFINED,
                    after: SAMPLED_BY_ENGINE,
                }),
                ..frame_for(&camera, &w.depth, &w.output)
            };
            expect_err(
                renderer.record_with(rec, &unsampled_output),
                "after-layout without usage",
                |e| matches!(e, PipelineError::Vk(VkError::MissingUsage { .. })),
            );
            let undefined_depth = engine_inputs(
                &camera,
                EngineImage {
                    image: &w.depth,
                    before: ExternalState::UNDEFINED,
                    after: depth_next(vk::Format::D32_SFLOAT),
                },
                None,
                frame_for(&camera, &w.depth, &w.output).output.expect("output"),
            );
            expect_err(
                renderer.record_with(rec, &undefined_depth),
                "UNDEFINED depth",
                |e| matches!(e, PipelineError::InvalidInput(_)),
            );
            Ok(rec.dispatches_recorded())
        })
        .expect("submission");
    assert_eq!(dispatches, 0, "a refused frame recorded work");

    // A context without a queue records but never submits.
    let record_only = engine.layered_ao_with(true, false).expect("record-only context");
    let submitted = record_only.submit_once(|_| Ok(()));
    assert!(matches!(submitted, Err(VkError::NoQueue)), "{submitted:?}");
    drop(record_only);

    drop((small_w, unsampled_w, d16_w, renderer));
    for img in [small, unsampled, d16] {
        engine.destroy_image(img).expect("freed");
    }
    rig.finish();
}

#[test]
fn ten_resize_and_reconfigure_cycles_leak_nothing() {
    let (camera, fov_y_rad, near) = reversed_infinite_camera("cornell");
    let b = builtin("cornell").expect("scene");
    let mut rig = Rig::new(true, vk::Format::D32_SFLOAT, WIDTH, HEIGHT);
    let pass = rig
        .engine
        .create_depth_pass(vk::Format::D32_SFLOAT)
        .expect("pass");
    let mesh = rig.engine.upload_mesh(&b.scene.flatten()).expect("mesh");
    let mut settings = AoSettings::new(AoMethod::Gtao, Preset::Low, b.radius);
    let mut renderer = AoPipeline::new(
        &rig.gpu,
        &desc(settings, vk::Format::D32_SFLOAT, false, WIDTH, HEIGHT),
    )
    .expect("renderer");
    let allocations_at_start = rig.gpu.live_allocations();
    let (mut width, mut height) = (WIDTH, HEIGHT);
    for cycle in 0..10u32 {
        if cycle.is_multiple_of(2) {
            // Odd sizes too: the kernels' workgroups do not divide them.
            (width, height) = (WIDTH - 13 * cycle, HEIGHT + 7 * cycle);
            renderer.resize(width, height).expect("resize");
            rig.replace_targets(vk::Format::D32_SFLOAT, width, height);
        } else {
            settings.method = AoMethod::ALL[(cycle as usize / 2) % AoMethod::ALL.len()];
            settings.blur = (cycle % 4 == 3).then(BlurSettings::default);
            renderer.set_ao(&settings).expect("reconfigure");
        }
        let targets = rig.targets.as_ref().expect("images");
        let ao = engine_frame(
            &rig.engine,
            &rig.gpu,
            &pass,
            &mesh,
            targets,
            rig.wrapped(),
            &mut renderer,
            &camera,
            fov_y_rad,
            near,
            false,
        );
        assert_eq!(ao.len() as u32, width * height);
        assert!(
            ao.iter().all(|k| (0.0..=1.0).contains(k)),
            "cycle {cycle}: AO outside [0, 1]"
        );
        // Some occlusion in the room's corners: the frame really ran.
        assert!(ao.iter().any(|&k| k < 0.9), "cycle {cycle}: no occlusion at all");
    }
    // Same count of resources after the cycles as before: the replaced ones were freed (the
    // blur scratch exists only with a blur, which the last reconfiguration switched off).
    assert_eq!(renderer.desc().ao.blur, None);
    assert_eq!(
        rig.gpu.live_allocations(),
        allocations_at_start,
        "allocations grew over the cycles"
    );
    drop(renderer);
    rig.engine.destroy_mesh(mesh).expect("mesh");
    rig.engine.destroy_depth_pass(pass);
    rig.finish();
}

#[test]
fn multiply_mode_darkens_an_engine_colour_target_by_the_ao() {
    let (camera, fov_y_rad, near) = reversed_infinite_camera("cornell");
    let b = builtin("cornell").expect("scene");
    let rig = Rig::new(false, vk::Format::D32_SFLOAT, WIDTH, HEIGHT);
    let engine = &rig.engine;
    let pass = engine.create_depth_pass(vk::Format::D32_SFLOAT).expect("pass");
    let mesh = engine.upload_mesh(&b.scene.flatten()).expect("mesh");
    let settings = AoSettings::new(AoMethod::Gtao, Preset::Low, b.radius);
    let targets = rig.targets.as_ref().expect("images");
    let mut store = AoPipeline::new(
        &rig.gpu,
        &desc(settings, vk::Format::D32_SFLOAT, false, WIDTH, HEIGHT),
    )
    .expect("store");
    let ao = engine_frame(
        engine,
        &rig.gpu,
        &pass,
        &mesh,
        targets,
        rig.wrapped(),
        &mut store,
        &camera,
        fov_y_rad,
        near,
        false,
    );
    let color_format = vk::Format::R8G8B8A8_UNORM;
    let lit = engine
        .create_image(
            color_format,
            WIDTH,
            HEIGHT,
            vk::ImageUsageFlags::COLOR_ATTACHMENT
                | vk::ImageUsageFlags::TRANSFER_DST
                | vk::ImageUsageFlags::TRANSFER_SRC,
        )
        .expect("colour target");
    let lit_desc = ImageDesc {
        format: color_format,
        width: WIDTH,
        height: HEIGHT,
        layers: 1,
        usage: lit.usage,
    };
    // SAFETY: as in Targets::wrap.
    let lit_w =
        unsafe { Image::from_external(&rig.gpu, lit.raw, &lit_desc, ExternalState::UNDEFINED, "lit") }
            .expect("wrap");
    let mut multiply = AoPipeline::new(
        &rig.gpu,
        &PipelineDesc {
            output: output_desc(color_format, OutputMode::Multiply),
            ..desc(settings, vk::Format::D32_SFLOAT, false, WIDTH, HEIGHT)
        },
    )
    .expect("multiply renderer");
    let base = [0.8f32, 0.6, 0.4, 0.5];
    let cleared = ExternalState::new(
        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
        vk::PipelineStageFlags2::CLEAR,
        vk::AccessFlags2::TRANSFER_WRITE,
    );
    let w = rig.wrapped();
    let aspect = WIDTH as f32 / HEIGHT as f32;
    engine
        .run_frame(|cmd| {
            engine.record_depth_pass(
                cmd,
                &pass,
                &mesh,
                &targets.depth,
                &targets.normals,
                engine::reversed_infinite(fov_y_rad, aspect, near) * camera.view_from_world,
                camera.view_from_world,
            );
            engine.record_clear(cmd, &lit, base);
            let frame = engine_inputs(
                &camera,
                EngineImage {
                    image: &w.depth,
                    before: depth_written(vk::Format::D32_SFLOAT),
                    after: depth_next(vk::Format::D32_SFLOAT),
                },
                None,
                EngineImage {
                    image: &lit_w,
                    before: cleared,
                    after: ExternalState::new(
                        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                        vk::PipelineStageFlags2::COPY,
                        vk::AccessFlags2::TRANSFER_READ,
                    ),
                },
            );
            // SAFETY: as in engine_frame.
            unsafe { multiply.record(cmd, &frame) }?;
            Ok(())
        })
        .expect("frame");
    let rgba = rig.gpu.read_image_layer(&lit_w, 0).expect("readback");
    // UNORM8 holds the clear colour to 1/510 and the product is rounded once more: 1 step.
    let mut worst = 0i32;
    for (px, k) in rgba.chunks_exact(4).zip(&ao) {
        for c in 0..3 {
            let base_q = (base[c] * 255.0).round() / 255.0;
            let expected = (base_q * k * 255.0).round() as i32;
            worst = worst.max((px[c] as i32 - expected).abs());
        }
        assert_eq!(px[3], (base[3] * 255.0).round() as u8, "alpha must be kept");
    }
    assert!(worst <= 1, "multiplied colour off by {worst} steps");
    drop((lit_w, multiply, store));
    engine.destroy_image(lit).expect("freed");
    engine.destroy_mesh(mesh).expect("mesh");
    engine.destroy_depth_pass(pass);
    rig.finish();
}

/// One projection's hardware depth z for view depth d, in f64 (camera.rs), and
/// the linear depth of a stored z: the decode the import must reproduce.
fn hardware_depth(projection: &Projection, d: f64) -> f64 {
    match *projection {
        Projection::Perspective { near, far, depth, .. } => {
            let (n, f) = (near as f64, far as f64);
            match depth {
                DepthMode::Standard => f * (d - n) / ((f - n) * d),
                DepthMode::Reversed => n * (f - d) / ((f - n) * d),
                DepthMode::ReversedInfinite => n / d,
            }
        }
        Projection::Orthographic { near, far, .. } => (d - near as f64) / (far as f64 - near as f64),
    }
}

fn linear_from_stored(projection: &Projection, z: f64) -> f64 {
    match *projection {
        Projection::Perspective { near, far, depth, .. } => {
            let (n, f) = (near as f64, far as f64);
            match depth {
                DepthMode::Standard => n * f / (f - z * (f - n)),
                DepthMode::Reversed => n * f / (z * (f - n) + n),
                DepthMode::ReversedInfinite => n / z,
            }
        }
        Projection::Orthographic { near, far, .. } => near as f64 + z * (far as f64 - near as f64),
    }
}

#[test]
fn every_projection_decodes_hardware_depth_to_linear_depth_without_losing_precision() {
    let rig = Rig::new(true, vk::Format::D32_SFLOAT, WIDTH, HEIGHT);
    let gpu = &rig.gpu;
    let (width, height) = (64u32, 8u32);
    let perspective = |near, far, depth| Projection::Perspective {
        fov_y_rad: 1.0,
        near,
        far,
        depth,
    };
    // An extreme near/far, and D16 (reversed-infinite, where a 16-bit z keeps a
    // constant relative precision).
    let cases = [
        (
            vk::Format::D32_SFLOAT,
            perspective(1e-4, 1e6, DepthMode::Standard),
        ),
        (
            vk::Format::D32_SFLOAT,
            perspective(1e-4, 1e6, DepthMode::Reversed),
        ),
        (
            vk::Format::D32_SFLOAT,
            perspective(1e-4, f32::INFINITY, DepthMode::ReversedInfinite),
        ),
        (
            vk::Format::D32_SFLOAT,
            Projection::Orthographic {
                height: 10.0,
                near: 0.5,
                far: 1e3,
            },
        ),
        (
            vk::Format::D16_UNORM,
            perspective(0.1, f32::INFINITY, DepthMode::ReversedInfinite),
        ),
    ];
    for (format, projection) in cases {
        let camera = Camera {
            view_from_world: glam::Mat4::IDENTITY,
            projection,
        };
        let near = camera.near() as f64;
        let far = if camera.far().is_finite() {
            camera.far() as f64
        } else {
            1e6
        };
        // Log-spaced depths over the whole range; the last row is cleared depth (sky).
        let count = (width * (height - 1)) as usize;
        let cleared = if hardware_depth(&projection, near) > 0.5 {
            0.0
        } else {
            1.0
        };
        let mut stored = Vec::new();
        for i in 0..(width * height) as usize {
            let z = if i < count {
                let t = i as f64 / (count - 1) as f64;
                let d = near * 1.001 * ((far * 0.999) / (near * 1.001)).powf(t);
                hardware_depth(&projection, d)
            } else {
                cleared
            };
            stored.push(z);
        }
        let (bytes, stored): (Vec<u8>, Vec<f64>) = match format {
            vk::Format::D16_UNORM => {
                let q: Vec<u16> = stored.iter().map(|z| (z * 65535.0).round() as u16).collect();
                (
                    q.iter().flat_map(|v| v.to_le_bytes()).collect(),
                    q.iter().map(|v| *v as f64 / 65535.0).collect(),
                )
            }
            _ => {
                let q: Vec<f32> = stored.iter().map(|z| *z as f32).collect();
                (
                    q.iter().flat_map(|v| v.to_le_bytes()).collect(),
                    q.iter().map(|v| *v as f64).collect(),
                )
            }
        };
        let depth = Image::new(
            gpu,
            &ImageDesc {
                format,
                width,
                height,
                layers: 1,
                usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
            },
            "uploaded depth",
        )
        .expect("depth image");
        let output = Image::new(
            gpu,
            &ImageDesc {
                format: vk::Format::R32_SFLOAT,
                width,
                height,
                layers: 1,
                usage: vk::ImageUsageFlags::COLOR_ATTACHMENT,
            },
            "output",
        )
        .expect("output");
        let mut staging = layered_ao::vk::Buffer::new(
            gpu,
            bytes.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            layered_ao::vk::MemoryLocation::CpuToGpu,
            "depth upload",
        )
        .expect("staging");
        staging.write_bytes(&bytes).expect("write");
        let settings = AoSettings::new(AoMethod::Ssao, Preset::Low, 1.0);
        let mut renderer =
            AoPipeline::new(gpu, &desc(settings, format, false, width, height)).expect("pipeline");
        let copied = ExternalState::new(
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            vk::PipelineStageFlags2::COPY,
            vk::AccessFlags2::TRANSFER_WRITE,
        );
        let mut recorded = None;
        gpu.submit_once(|rec| {
            rec.copy_buffer_to_image(&staging, &depth);
            let frame = engine_inputs(
                &camera,
                EngineImage {
                    image: &depth,
                    before: copied,
                    after: copied,
                },
                None,
                EngineImage {
                    image: &output,
                    before: ExternalState::UNDEFINED,
                    after: ExternalState::UNDEFINED,
                },
            );
            recorded = Some(renderer.record_with(rec, &frame));
            Ok(())
        })
        .expect("submission");
        recorded.expect("ran").expect("recorded");
        let linear = renderer.gbuffer().read_layer(gpu, 0).expect("imported").depth;
        let mut worst = 0.0f64;
        for (z, got) in stored.iter().zip(&linear) {
            if *z == cleared {
                assert!(
                    got.is_infinite(),
                    "{projection:?}: cleared depth {z} read as {got}"
                );
                continue;
            }
            let expected = linear_from_stored(&projection, *z);
            worst = worst.max((*got as f64 - expected).abs() / expected);
        }
        eprintln!("{format:?} {projection:?}: worst relative error {worst:.2e}");
        // The decode is a handful of f32 operations on the stored z (each within 1 ulp = 6e-8
        // relative, GLSL division within 2.5 ulp), with no subtraction of large nearly equal
        // terms: 1e-6 (16 ulp) bounds it. (The textbook n f / (f - z (f - n)) cancels f
        // against z (f - n) in f32 and cannot meet this at 1e-4 / 1e6.)
        assert!(worst < 1e-6, "{format:?} {projection:?}: relative error {worst}");
        drop((renderer, staging, depth, output));
    }
    rig.finish();
}

#[test]
fn a_record_only_context_records_the_same_frame_and_submits_nothing() {
    let (camera, fov_y_rad, near) = reversed_infinite_camera("halo");
    let b = builtin("halo").expect("scene");
    // `rig.gpu` has the queue (and does the readback); `recorder` only records.
    let mut rig = Rig::new(true, vk::Format::D32_SFLOAT, WIDTH, HEIGHT);
    let recorder = rig
        .engine
        .layered_ao_with(true, false)
        .expect("record-only context");
    let pass = rig
        .engine
        .create_depth_pass(vk::Format::D32_SFLOAT)
        .expect("pass");
    let mesh = rig.engine.upload_mesh(&b.scene.flatten()).expect("mesh");
    let settings = AoSettings::new(AoMethod::Hbao, Preset::Medium, b.radius);
    let renderer_desc = desc(settings, vk::Format::D32_SFLOAT, false, WIDTH, HEIGHT);

    let targets = rig.targets.take().expect("images");
    let by_recorder = targets.wrap(&recorder).expect("wrapped for the recorder");
    let mut renderer = AoPipeline::new(&recorder, &renderer_desc).expect("pipeline");
    record_engine_frame(
        &rig.engine,
        &pass,
        &mesh,
        &targets,
        &by_recorder,
        &mut renderer,
        &camera,
        fov_y_rad,
        near,
        false,
    );
    let refused = recorder.read_image_f32(&by_recorder.output, 0);
    assert!(
        matches!(refused, Err(VkError::NoQueue)),
        "a record-only context submitted"
    );
    // The engine's image, read through the context that has the queue.
    let out = &targets.output;
    let out_desc = ImageDesc {
        format: out.format,
        width: out.width,
        height: out.height,
        layers: 1,
        usage: out.usage,
    };
    // SAFETY: as in Targets::wrap; the state is what the recorded frame left the image in.
    let for_reading =
        unsafe { Image::from_external(&rig.gpu, out.raw, &out_desc, SAMPLED_BY_ENGINE, "read") }
            .expect("wrap for reading");
    let recorded = rig.gpu.read_image_f32(&for_reading, 0).expect("readback");
    drop((for_reading, renderer, by_recorder));
    rig.targets = Some(targets);

    let mut reference = AoPipeline::new(&rig.gpu, &renderer_desc).expect("pipeline");
    let targets = rig.targets.as_ref().expect("images");
    let expected = engine_frame(
        &rig.engine,
        &rig.gpu,
        &pass,
        &mesh,
        targets,
        rig.wrapped(),
        &mut reference,
        &camera,
        fov_y_rad,
        near,
        false,
    );
    // The same SPIR-V on the same inputs on the same device: the same bits.
    assert_eq!(recorded, expected, "the record-only context's frame differs");
    assert!(expected.iter().any(|&k| k < 0.9), "halo shows occlusion");
    drop(reference);
    assert_eq!(recorder.live_allocations(), 0, "record-only context leaked");
    drop(recorder);
    rig.engine.destroy_mesh(mesh).expect("mesh");
    rig.engine.destroy_depth_pass(pass);
    rig.finish();
}
