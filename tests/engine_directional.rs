//! Bent normals and SSDO through the engine front end: the test is an engine (its own
//! instance with validation and synchronization validation, device, allocator and depth
//! pre-pass, examples/integrate/engine.rs) that hands an [`AoPipeline`] made for its depth its
//! albedo (and, in one test, its direct light) and gets bent normals and SSDO radiance in its
//! own images, stored or added to a lit image. The crate's own path (the same pipeline over
//! its peel of the scene, K = 1) is the reference: the engine's albedo is that path's albedo
//! layer, copied, so both see the same surfaces. Every test ends with zero validation
//! messages and no live allocation.

#[path = "../examples/integrate/engine.rs"]
mod engine;
#[path = "common/engine_io.rs"]
mod engine_io;

use engine::{Engine, EngineImage as RawImage, NORMAL_FORMAT};
use engine_io::{
    depth_next, depth_written, expect_err, finish, reversed_infinite_camera, NORMALS_WRITTEN,
    SAMPLED_BY_ENGINE,
};
use glam::Vec3;
use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::camera::Camera;
use layered_ao::engine::{DirectionalOutputDesc, NormalEncoding, NormalSpace, NormalsDesc, SurfaceDesc};
use layered_ao::peel::{GpuMesh, MeshDraw};
use layered_ao::pipeline::{
    AoPipeline, EngineImage, EngineOutputImages, EngineOutputs, FrameInputs, GuardBand, InputDesc,
    OutputDesc, Outputs, PipelineDesc, PipelineError, Resolution, Source, SurfaceImages,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::vk::ash::vk;
use layered_ao::vk::{ExternalState, Gpu, Image, VkError};

const WIDTH: u32 = 160;
const HEIGHT: u32 = 120;
const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;
const ALBEDO_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;
const RGBA16F: vk::Format = vk::Format::R16G16B16A16_SFLOAT;

/// An RGBA16F image read back.
type Texels = Vec<[f32; 4]>;

/// Where the test's copies into the engine's albedo and direct light leave them.
const COPIED: ExternalState = ExternalState::new(
    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
    vk::PipelineStageFlags2::COPY,
    vk::AccessFlags2::TRANSFER_WRITE,
);

/// Where the engine's clear of its lit image leaves it.
const CLEARED: ExternalState = ExternalState::new(
    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
    vk::PipelineStageFlags2::CLEAR,
    vk::AccessFlags2::TRANSFER_WRITE,
);

/// The crate's own path on `scene`: bent normals and SSDO, with the pipeline
/// (whose albedo layer the engine copies).
struct Own {
    pipeline: AoPipeline,
    bent: Vec<[f32; 4]>,
    ssdo: Vec<[f32; 4]>,
}

fn settings(scene: &str) -> AoSettings {
    AoSettings::new(
        AoMethod::Gtao,
        Preset::High,
        builtin(scene).expect("scene").radius,
    )
}

fn own_path(gpu: &Gpu, scene: &str, camera: &Camera, resolution: Resolution) -> Own {
    let flat = builtin(scene).expect("scene").scene.flatten();
    let mesh = GpuMesh::upload(gpu, &flat).expect("mesh");
    let draws: [MeshDraw; 1] = [mesh.draw()];
    let desc = PipelineDesc {
        resolution,
        outputs: Outputs::all(),
        ..PipelineDesc::for_mesh(WIDTH, HEIGHT, settings(scene), 1)
    };
    let mut pipeline = AoPipeline::new(gpu, &desc).expect("pipeline");
    pipeline
        .render(&FrameInputs::new(camera, Source::Geometry(mesh.geometry(&draws))))
        .expect("frame");
    let read = |i: Option<&Image>| {
        gpu.read_image_rgba16f(i.expect("asked for"), 0)
            .expect("readback")
    };
    Own {
        bent: read(pipeline.bent_normal_image()),
        ssdo: read(pipeline.ssdo_image()),
        pipeline,
    }
}

/// The engine's description: its depth, normals and albedo (and direct light of `direct`),
/// bent normals stored and SSDO stored or added into its images.
fn engine_desc(
    scene: &str,
    resolution: Resolution,
    direct: Option<vk::Format>,
    ssdo: DirectionalOutputDesc,
) -> PipelineDesc {
    PipelineDesc {
        width: WIDTH,
        height: HEIGHT,
        input: InputDesc::Depth {
            format: DEPTH_FORMAT,
            normals: Some(NormalsDesc {
                format: NORMAL_FORMAT,
                encoding: NormalEncoding::SignedXyz,
                space: NormalSpace::View,
            }),
            surface: Some(SurfaceDesc {
                albedo: ALBEDO_FORMAT,
                direct_light: direct,
            }),
        },
        ao: settings(scene),
        resolution,
        temporal: None,
        output: OutputDesc::Own,
        frames_in_flight: 1,
        guard_band: GuardBand::Off,
        outputs: Outputs {
            engine: EngineOutputs {
                bent_normals: Some(DirectionalOutputDesc::store(RGBA16F)),
                ssdo: Some(ssdo),
            },
            ..Outputs::all()
        },
    }
}

/// An engine with its images for one frame size and the crate's wrappers of them.
struct Rig {
    gpu: Gpu,
    pass: Option<engine::DepthPass>,
    mesh: Option<engine::Mesh>,
    raw: Vec<RawImage>,
    /// depth, normals, albedo, direct light, bent-normal output, SSDO output.
    images: Vec<Image>,
    engine: Engine,
}

impl Rig {
    fn new(scene: &str) -> Rig {
        let engine = Engine::new(true).expect("engine");
        let gpu = engine.layered_ao(true).expect("context");
        let flat = builtin(scene).expect("scene").scene.flatten();
        let pass = engine.create_depth_pass(DEPTH_FORMAT).expect("depth pass");
        let mesh = engine.upload_mesh(&flat).expect("mesh");
        use vk::ImageUsageFlags as U;
        let specs = [
            (
                DEPTH_FORMAT,
                U::DEPTH_STENCIL_ATTACHMENT | U::SAMPLED,
                "engine depth",
            ),
            (NORMAL_FORMAT, U::COLOR_ATTACHMENT | U::SAMPLED, "engine normals"),
            (ALBEDO_FORMAT, U::SAMPLED | U::TRANSFER_DST, "engine albedo"),
            (RGBA16F, U::SAMPLED | U::TRANSFER_DST, "engine direct light"),
            (
                RGBA16F,
                U::COLOR_ATTACHMENT | U::SAMPLED | U::TRANSFER_SRC,
                "engine bent normals",
            ),
            (
                RGBA16F,
                U::COLOR_ATTACHMENT | U::SAMPLED | U::TRANSFER_SRC | U::TRANSFER_DST,
                "engine lit image",
            ),
        ];
        let raw: Vec<RawImage> = specs
            .iter()
            .map(|(f, u, _)| engine.create_image(*f, WIDTH, HEIGHT, *u).expect("engine image"))
            .collect();
        let images = raw
            .iter()
            .zip(&specs)
            .map(|(r, (_, _, name))| r.wrap(&gpu, name).expect("wrapped"))
            .collect();
        Rig {
            gpu,
            pass: Some(pass),
            mesh: Some(mesh),
            raw,
            images,
            engine,
        }
    }

    fn albedo(&self) -> &Image {
        &self.images[2]
    }

    fn direct(&self) -> &Image {
        &self.images[3]
    }

    /// Copies the own path's albedo layer 0 (and its direct light, if `direct`) into the
    /// engine's images.
    fn copy_surfaces(&self, own: &Own, direct: bool) {
        let albedo = own.pipeline.gbuffer().layers[0].albedo.expect("albedo layer");
        self.gpu
            .submit_once(|rec| {
                rec.copy_image(albedo, self.albedo())?;
                if direct {
                    rec.copy_image(own.pipeline.direct_light_image().expect("direct"), self.direct())?;
                }
                Ok(())
            })
            .expect("copies");
    }

    /// One engine frame: depth pre-pass, an optional clear of the lit image, the crate's
    /// commands. Returns the bent-normal and SSDO images read back.
    fn frame(
        &self,
        pipeline: &mut AoPipeline,
        camera: &Camera,
        fov_y_rad: f32,
        near: f32,
        with_direct: bool,
        clear_lit: Option<[f32; 4]>,
    ) -> Result<(Texels, Texels), PipelineError> {
        let aspect = WIDTH as f32 / HEIGHT as f32;
        let clip_from_world = engine::reversed_infinite(fov_y_rad, aspect, near) * camera.view_from_world;
        let mut refused = None;
        self.engine
            .run_frame(|cmd| {
                let (pass, mesh) = (
                    self.pass.as_ref().expect("pass"),
                    self.mesh.as_ref().expect("mesh"),
                );
                self.engine.record_depth_pass(
                    cmd,
                    pass,
                    mesh,
                    &self.raw[0],
                    &self.raw[1],
                    clip_from_world,
                    camera.view_from_world,
                );
                if let Some(c) = clear_lit {
                    self.engine.record_clear(cmd, &self.raw[5], c);
                }
                let source = Source::Depth {
                    depth: EngineImage {
                        image: &self.images[0],
                        before: depth_written(DEPTH_FORMAT),
                        after: depth_next(DEPTH_FORMAT),
                    },
                    normals: Some(EngineImage {
                        image: &self.images[1],
                        before: NORMALS_WRITTEN,
                        after: NORMALS_WRITTEN,
                    }),
                    surface: Some(SurfaceImages {
                        albedo: sampled_input(self.albedo()),
                        direct_light: with_direct.then(|| sampled_input(self.direct())),
                    }),
                };
                let frame = FrameInputs {
                    directional_outputs: EngineOutputImages {
                        bent_normals: Some(EngineImage {
                            image: &self.images[4],
                            before: ExternalState::UNDEFINED,
                            after: SAMPLED_BY_ENGINE,
                        }),
                        ssdo: Some(EngineImage {
                            image: &self.images[5],
                            before: if clear_lit.is_some() {
                                CLEARED
                            } else {
                                ExternalState::UNDEFINED
                            },
                            after: SAMPLED_BY_ENGINE,
                        }),
                    },
                    ..FrameInputs::new(camera, source)
                };
                // SAFETY: `cmd` is the engine's, recording, outside rendering; everything lives
                // until run_frame's fence wait returns.
                if let Err(e) = unsafe { pipeline.record(cmd, &frame) } {
                    refused = Some(e);
                }
                Ok(())
            })
            .expect("engine frame");
        if let Some(e) = refused {
            return Err(e);
        }
        let read = |i: &Image| self.gpu.read_image_rgba16f(i, 0).expect("readback");
        Ok((read(&self.images[4]), read(&self.images[5])))
    }

    fn finish(mut self) {
        self.images.clear();
        for img in self.raw.drain(..) {
            self.engine.destroy_image(img).expect("engine image freed");
        }
        if let Some(m) = self.mesh.take() {
            self.engine.destroy_mesh(m).expect("mesh freed");
        }
        if let Some(p) = self.pass.take() {
            self.engine.destroy_depth_pass(p);
        }
        assert_eq!(self.gpu.live_allocations(), 0, "crate allocations left");
        let Rig { gpu, engine, .. } = self;
        drop(gpu);
        finish(engine);
    }
}

/// An engine image the engine's copy filled, left for its next copy.
fn sampled_input(image: &Image) -> EngineImage<'_> {
    EngineImage {
        image,
        before: COPIED,
        after: COPIED,
    }
}

fn rgb(t: &[f32; 4]) -> Vec3 {
    Vec3::new(t[0], t[1], t[2])
}

/// Mean and 95th percentile of `values`.
fn mean_p95(mut values: Vec<f64>) -> (f64, f64) {
    values.sort_by(|a, b| a.total_cmp(b));
    let n = values.len().max(1);
    let mean = values.iter().sum::<f64>() / n as f64;
    (mean, values.get(n * 95 / 100).copied().unwrap_or(0.0))
}

/// The engine path's outputs against the own path's over the pixels both see as surface:
/// (bent-normal angle mean and p95 in degrees, SSDO |difference| mean and p95 relative to the
/// frame's mean SSDO).
fn compare(own: &Own, bent: &[[f32; 4]], ssdo: &[[f32; 4]]) -> ((f64, f64), (f64, f64)) {
    let both: Vec<usize> = (0..own.ssdo.len())
        .filter(|&i| own.ssdo[i][3] > 0.5 && ssdo[i][3] > 0.5)
        .collect();
    assert!(both.len() > own.ssdo.len() / 2, "too few surface pixels");
    let angles = both
        .iter()
        .map(|&i| (rgb(&own.bent[i]).angle_between(rgb(&bent[i])) as f64).to_degrees())
        .collect();
    let scale = both
        .iter()
        .map(|&i| rgb(&own.ssdo[i]).length() as f64)
        .sum::<f64>()
        / both.len() as f64;
    let diffs = both
        .iter()
        .map(|&i| (rgb(&own.ssdo[i]) - rgb(&ssdo[i])).length() as f64 / scale)
        .collect();
    (mean_p95(angles), mean_p95(diffs))
}

/// The engine's albedo gives the crate's own bent normals and SSDO, into the engine's images.
fn engine_albedo_matches_the_crates_own_path(resolution: Resolution) {
    let scene = "cornell";
    let rig = Rig::new(scene);
    let (camera, fov_y_rad, near) = reversed_infinite_camera(scene);
    let own = own_path(&rig.gpu, scene, &camera, resolution);
    rig.copy_surfaces(&own, false);
    let desc = engine_desc(scene, resolution, None, DirectionalOutputDesc::store(RGBA16F));
    let mut pipeline = AoPipeline::new(&rig.gpu, &desc).expect("engine pipeline");
    let plan = pipeline.plan();
    for name in ["bent normal output", "ssdo output"] {
        assert!(
            plan.passes.iter().any(|p| p.name == name),
            "the plan lacks {name}"
        );
    }
    let (bent, ssdo) = rig
        .frame(&mut pipeline, &camera, fov_y_rad, near, false, None)
        .expect("frame");
    // The engine images are the pipeline's own, copied through a float draw (exact for f16).
    let read = |i: Option<&Image>| {
        rig.gpu
            .read_image_rgba16f(i.expect("asked for"), 0)
            .expect("readback")
    };
    assert_eq!(
        bent,
        read(pipeline.bent_normal_image()),
        "bent normals in the engine image"
    );
    assert_eq!(ssdo, read(pipeline.ssdo_image()), "SSDO in the engine image");
    let ((angle_mean, angle_p95), (ssdo_mean, ssdo_p95)) = compare(&own, &bent, &ssdo);
    eprintln!(
        "{scene} {}: bent normals vs own path mean {angle_mean:.3} p95 {angle_p95:.3} deg; SSDO |diff| / mean \
         radiance mean {ssdo_mean:.4} p95 {ssdo_p95:.4}",
        resolution.name()
    );
    // The two paths differ only in how the surface reached layer 0: the engine's depth through
    // a reversed-infinite projection (relative 1e-6) and its normals as f16 xyz against the
    // peel's octahedral RG16F (both about 1e-3 rad), so the kernels take the same slices; the
    // AO of the same pair agrees to 1e-4 mean (tests/engine.rs). A wrong albedo or a lost bounce moves SSDO by
    // tens of percent, a wrong space of the bent normal by tens of degrees.
    // Measured on lavapipe, full and dual: angle mean 0.002 deg, p95 0.02 deg; SSDO below
    // 1e-4. The bounds are 10-50x that.
    assert!(
        angle_mean < 0.1 && angle_p95 < 0.5,
        "bent normals mean {angle_mean} p95 {angle_p95} deg"
    );
    assert!(
        ssdo_mean < 0.002 && ssdo_p95 < 0.005,
        "SSDO mean {ssdo_mean} p95 {ssdo_p95}"
    );
    drop(pipeline);
    drop(own);
    rig.finish();
}

#[test]
fn engine_albedo_gives_the_crates_bent_normals_and_ssdo_at_full_resolution() {
    engine_albedo_matches_the_crates_own_path(Resolution::Full);
}

#[test]
fn engine_albedo_gives_the_crates_bent_normals_and_ssdo_at_dual_resolution() {
    engine_albedo_matches_the_crates_own_path(Resolution::dual());
}

/// At `resolution`: the engine's own copy of the crate's sun gives the crate's SSDO, and a
/// dark image takes the bounce away. Returns the own path and the SSDO of computed direct light.
fn engine_direct_light_is_the_bounce(rig: &Rig, scene: &str, full: Resolution) -> (Own, Vec<[f32; 4]>) {
    let (camera, fov_y_rad, near) = reversed_infinite_camera(scene);
    let own = own_path(&rig.gpu, scene, &camera, full);
    let store = DirectionalOutputDesc::store(RGBA16F);

    let mut computed = AoPipeline::new(&rig.gpu, &engine_desc(scene, full, None, store)).expect("pipeline");
    rig.copy_surfaces(&own, false);
    let (_, ssdo_computed) = rig
        .frame(&mut computed, &camera, fov_y_rad, near, false, None)
        .expect("frame");

    // The engine's direct light: the own path's, read back from f16 (relative 2^-11).
    rig.copy_surfaces(&own, true);
    let mut engine_lit =
        AoPipeline::new(&rig.gpu, &engine_desc(scene, full, Some(RGBA16F), store)).expect("pipeline");
    let (_, ssdo_engine) = rig
        .frame(&mut engine_lit, &camera, fov_y_rad, near, true, None)
        .expect("frame");
    let surface: Vec<usize> = (0..ssdo_computed.len())
        .filter(|&i| ssdo_computed[i][3] > 0.5)
        .collect();
    let rel: Vec<f64> = surface
        .iter()
        .map(|&i| {
            let (e, c) = (rgb(&ssdo_engine[i]), rgb(&ssdo_computed[i]));
            ((e - c).abs() / (c + 1e-3)).max_element() as f64
        })
        .collect();
    let differing = rel.iter().filter(|r| **r > 0.01).count() as f64 / rel.len() as f64;
    let (_, p95) = mean_p95(rel);
    eprintln!(
        "{}: engine direct light vs computed: p95 relative {p95:.2e}, {:.1}% of pixels beyond 1%",
        full.name(),
        100.0 * differing
    );
    // Each bounce sample reads the f16 copy of the value the kernel computes (2^-11 relative)
    // and the result is stored as f16 again: a few f16 steps. Where a blocker sample lies in
    // the receiver's own plane at a concave crease (cornell's wall-ceiling edges, the boxes'
    // feet), the crate's own sun turns the blocker's normal to whichever side the rounding puts
    // the receiver on, while the engine's image holds its camera-facing side's light. Measured
    // at full resolution 1.6% of the pixels beyond 1%, p95 7e-4; at dual resolution, whose
    // half-resolution crease pixels the upsample spreads over 2x2 and more, 7.8% and 2.4e-2.
    // A misplaced or ignored image moves most pixels by tens of percent.
    let (p95_max, differing_max) = match full.is_dual() {
        false => (5e-3, 0.05),
        true => (0.05, 0.15),
    };
    assert!(
        p95 < p95_max,
        "engine direct light = computed: p95 relative difference {p95}"
    );
    assert!(
        differing < differing_max,
        "{:.1}% of pixels differ by more than 1%",
        100.0 * differing
    );

    // A dark direct-light image: no bounce, only the sky, as a sun of zero irradiance gives.
    rig.gpu
        .submit_once(|rec| {
            rec.clear_color(rig.direct(), [0.0; 4]);
            Ok(())
        })
        .expect("clear");
    let (_, ssdo_dark) = rig
        .frame(&mut engine_lit, &camera, fov_y_rad, near, true, None)
        .expect("frame");
    let mut sunless = engine_desc(scene, full, None, store);
    sunless.outputs.lighting.sun_irradiance = Vec3::ZERO;
    let mut no_sun = AoPipeline::new(&rig.gpu, &sunless).expect("pipeline");
    let (_, ssdo_no_sun) = rig
        .frame(&mut no_sun, &camera, fov_y_rad, near, false, None)
        .expect("frame");
    assert_eq!(
        ssdo_dark, ssdo_no_sun,
        "a dark direct-light image is a sun of zero irradiance"
    );
    let bounce: f32 = surface
        .iter()
        .map(|&i| (rgb(&ssdo_computed[i]) - rgb(&ssdo_dark[i])).max_element())
        .sum();
    assert!(
        bounce / surface.len() as f32 > 1e-3,
        "cornell's walls bounce light: {bounce}"
    );
    drop((computed, engine_lit, no_sun));
    (own, ssdo_computed)
}

/// The engine's direct light is what the blockers bounce (full and dual resolution); SSDO
/// added to a lit image adds to its rgb and keeps its alpha.
#[test]
fn engine_direct_light_is_the_bounce_and_ssdo_adds_into_a_lit_image() {
    let scene = "cornell";
    let rig = Rig::new(scene);
    let (camera, fov_y_rad, near) = reversed_infinite_camera(scene);
    let full = Resolution::Full;
    drop(engine_direct_light_is_the_bounce(&rig, scene, Resolution::dual()));
    let (own, ssdo_computed) = engine_direct_light_is_the_bounce(&rig, scene, full);

    // Added into a lit image: rgb + SSDO (one f16 rounding of the sum), alpha kept.
    let lit = [0.25, 0.5, 1.0, 0.75];
    let mut adding = AoPipeline::new(
        &rig.gpu,
        &engine_desc(scene, full, None, DirectionalOutputDesc::add(RGBA16F)),
    )
    .expect("pipeline");
    rig.copy_surfaces(&own, false);
    let (_, added) = rig
        .frame(&mut adding, &camera, fov_y_rad, near, false, Some(lit))
        .expect("frame");
    for (i, (a, s)) in added.iter().zip(&ssdo_computed).enumerate() {
        for c in 0..3 {
            let want = lit[c] + s[c];
            assert!(
                (a[c] - want).abs() <= want * 1e-3,
                "pixel {i} channel {c}: {} != {want}",
                a[c]
            );
        }
        assert_eq!(a[3], lit[3], "pixel {i}: alpha kept");
    }
    drop((adding, own));
    rig.finish();
}

/// Descriptions and frames that do not fit are typed errors, and leave nothing behind.
#[test]
fn directional_engine_inputs_and_outputs_that_do_not_fit_are_typed_errors() {
    let scene = "cornell";
    let rig = Rig::new(scene);
    let (camera, fov_y_rad, near) = reversed_infinite_camera(scene);
    let own = own_path(&rig.gpu, scene, &camera, Resolution::Full);
    rig.copy_surfaces(&own, true);
    let gpu = &rig.gpu;
    let store = DirectionalOutputDesc::store(RGBA16F);
    let good = engine_desc(scene, Resolution::Full, None, store);
    let invalid = |e: &PipelineError| matches!(e, PipelineError::InvalidDesc(_));
    let unsupported = |e: &PipelineError| matches!(e, PipelineError::Vk(VkError::UnsupportedFormat { .. }));
    let InputDesc::Depth { format, normals, .. } = good.input else {
        unreachable!("an engine description")
    };
    let no_surface = PipelineDesc {
        input: InputDesc::Depth {
            format,
            normals,
            surface: None,
        },
        ..good
    };
    expect_err(
        AoPipeline::new(gpu, &no_surface),
        "SSDO without the engine's albedo",
        invalid,
    );
    let bent_not_asked = PipelineDesc {
        outputs: Outputs {
            bent_normals: false,
            ..good.outputs
        },
        ..good
    };
    expect_err(
        AoPipeline::new(gpu, &bent_not_asked),
        "bent normals into an image, not computed",
        invalid,
    );
    let ssao = PipelineDesc {
        ao: AoSettings::new(AoMethod::Ssao, Preset::High, 1.0),
        ..good
    };
    expect_err(
        AoPipeline::new(gpu, &ssao),
        "directional outputs of ssao",
        invalid,
    );
    let with_outputs = |engine: EngineOutputs| PipelineDesc {
        outputs: Outputs {
            engine,
            ..good.outputs
        },
        ..good
    };
    let formats = [
        (
            EngineOutputs {
                bent_normals: Some(DirectionalOutputDesc::add(RGBA16F)),
                ssdo: None,
            },
            "bent normals added",
        ),
        (
            EngineOutputs {
                bent_normals: Some(DirectionalOutputDesc::store(vk::Format::R8G8B8A8_UNORM)),
                ssdo: None,
            },
            "bent normals into an unsigned format",
        ),
        (
            EngineOutputs {
                bent_normals: None,
                ssdo: Some(DirectionalOutputDesc::store(vk::Format::R8G8B8A8_UNORM)),
            },
            "SSDO stored into an 8-bit format",
        ),
        (
            EngineOutputs {
                bent_normals: None,
                ssdo: Some(DirectionalOutputDesc::add(vk::Format::R32_UINT)),
            },
            "SSDO added into an integer format",
        ),
    ];
    for (engine, what) in formats {
        expect_err(AoPipeline::new(gpu, &with_outputs(engine)), what, unsupported);
    }
    let bad_albedo = PipelineDesc {
        input: InputDesc::Depth {
            format,
            normals,
            surface: Some(SurfaceDesc::albedo(vk::Format::R32_UINT)),
        },
        ..good
    };
    expect_err(AoPipeline::new(gpu, &bad_albedo), "integer albedo", unsupported);

    // Frames: the pipeline wants direct light it is not given, or gets an albedo of another
    // format; nothing is recorded and the next good frame runs.
    let input = |e: &PipelineError| matches!(e, PipelineError::InvalidInput(_));
    let mut wants_direct =
        AoPipeline::new(gpu, &engine_desc(scene, Resolution::Full, Some(RGBA16F), store)).expect("pipeline");
    expect_err(
        rig.frame(&mut wants_direct, &camera, fov_y_rad, near, false, None),
        "direct light missing",
        input,
    );
    let other_albedo = PipelineDesc {
        input: InputDesc::Depth {
            format,
            normals,
            surface: Some(SurfaceDesc::albedo(vk::Format::R8G8B8A8_SRGB)),
        },
        ..good
    };
    let mut srgb = AoPipeline::new(gpu, &other_albedo).expect("pipeline");
    expect_err(
        rig.frame(&mut srgb, &camera, fov_y_rad, near, false, None),
        "albedo of another format",
        |e| matches!(e, PipelineError::FormatMismatch { .. }),
    );
    let adding = engine_desc(scene, Resolution::Full, None, DirectionalOutputDesc::add(RGBA16F));
    let mut add = AoPipeline::new(gpu, &adding).expect("pipeline");
    expect_err(
        rig.frame(&mut add, &camera, fov_y_rad, near, false, None),
        "adding into an UNDEFINED image",
        input,
    );
    let mut fine = AoPipeline::new(gpu, &good).expect("pipeline");
    rig.frame(&mut fine, &camera, fov_y_rad, near, false, None)
        .expect("a good frame after the refusals");
    drop((wants_direct, srgb, add, fine, own));
    rig.finish();
}
