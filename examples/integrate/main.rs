//! A minimal engine that integrates layered-ao (issue #10): it brings its own Vulkan instance,
//! device, queue, gpu-allocator, command buffers and depth pre-pass (`engine.rs`, plain `ash`),
//! renders a built-in scene with a reversed-infinite projection for a few frames while the
//! camera orbits, and each frame records the crate's AO into its own command buffer against
//! its own depth and output images. The last frame's AO is written as PNG.
//!
//! ```sh
//! cargo run --release --example integrate -- --scene cornell --frames 4 --out out/integrate
//! LAYERED_AO_VALIDATION=1 cargo run --release --example integrate   # validated, fails on any message
//! ```
//!
//! Flags: `--scene NAME`, `--width W`, `--height H`, `--frames N`, `--method ssao|ssao-normal|
//! hbao|gtao`, `--engine-normals` (hand the crate the engine's normals instead of having it
//! reconstruct them), `--own-allocator` (the crate makes its own allocator instead of sharing
//! the engine's), `--peel` (the second input path: instead of the engine's depth pre-pass, the
//! crate depth-peels the engine's vertex and index buffers and computes multi-layer AO),
//! `--validation`, `--out DIR`.

mod engine;

use engine::{Engine, EngineResult, NORMAL_FORMAT};
use glam::Mat4;
use layered_ao::ao::{AoMethod, AoSettings, BlurSettings, Preset};
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::engine::{
    AoRenderer, EngineImage, FrameInputs, NormalEncoding, NormalSpace, NormalsDesc, OutputMode, PeelFrame,
    PeelRenderer, PeelRendererDesc, RendererDesc,
};
use layered_ao::peel::{MeshDraw, PeelGeometry, PeelSettings, Placement, VertexLayout};
use layered_ao::scene::builtin::builtin;
use layered_ao::vk::ash::vk;
use layered_ao::vk::{Buffer, ExternalState, Image, ImageDesc};
use std::path::PathBuf;

struct Options {
    scene: String,
    width: u32,
    height: u32,
    frames: u32,
    method: AoMethod,
    engine_normals: bool,
    share_allocator: bool,
    peel: bool,
    validation: bool,
    out: PathBuf,
}

fn parse() -> Result<Options, String> {
    let mut o = Options {
        scene: "cornell".into(),
        // Small enough for a lavapipe frame in well under a second, big enough to see creases.
        width: 320,
        height: 240,
        // A few frames: enough to show the per-frame path reuses its resources.
        frames: 4,
        method: AoMethod::Gtao,
        engine_normals: false,
        share_allocator: true,
        peel: false,
        validation: layered_ao::vk::validation_requested_by_env(),
        out: PathBuf::from("out/integrate"),
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().ok_or(format!("{flag} needs a value"));
        let number = |v: String| v.parse::<u32>().map_err(|e| format!("{flag}: {e}"));
        match flag.as_str() {
            "--scene" => o.scene = value()?,
            "--width" => o.width = number(value()?)?,
            "--height" => o.height = number(value()?)?,
            "--frames" => o.frames = number(value()?)?,
            "--method" => o.method = AoMethod::parse(&value()?).map_err(|e| e.to_string())?,
            "--engine-normals" => o.engine_normals = true,
            "--own-allocator" => o.share_allocator = false,
            "--peel" => o.peel = true,
            "--validation" => o.validation = true,
            "--out" => o.out = PathBuf::from(value()?),
            other => {
                return Err(format!(
                    "unknown flag {other} (see the header of examples/integrate/main.rs)"
                ))
            }
        }
    }
    if o.width == 0 || o.height == 0 || o.frames == 0 {
        return Err("--width, --height and --frames must be >= 1".into());
    }
    Ok(o)
}

fn main() {
    let result = parse().map_err(Into::into).and_then(|o| run(&o));
    if let Err(e) = result {
        eprintln!("integrate: {e}");
        std::process::exit(1);
    }
}

fn run(o: &Options) -> EngineResult<()> {
    let b = builtin(&o.scene).ok_or_else(|| format!("unknown scene {}", o.scene))?;
    let (fov_y_rad, near) = match b.camera.projection {
        Projection::Perspective { fov_y_rad, near, .. } => (fov_y_rad, near),
        Projection::Orthographic { height, .. } => (2.0 * (0.25 * height).atan(), 0.1),
    };
    let engine = Engine::new(o.validation)?;
    let monitor = engine.monitor();
    {
        // Everything made from the crate is dropped at the end of this block, before the
        // engine destroys its device.
        let gpu = engine.layered_ao(o.share_allocator)?;
        println!(
            "engine device: {}, {} allocator",
            gpu.device_name(),
            if o.share_allocator {
                "shared"
            } else {
                "the crate's own"
            }
        );
        let flat = b.scene.flatten();
        let mesh = engine.upload_mesh(&flat)?;
        let pass = engine.create_depth_pass(vk::Format::D32_SFLOAT)?;
        let usage_depth = vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | vk::ImageUsageFlags::SAMPLED;
        let usage_normals = vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::SAMPLED;
        // The engine samples the AO in its lighting and copies it out for the PNG.
        let usage_ao = vk::ImageUsageFlags::COLOR_ATTACHMENT
            | vk::ImageUsageFlags::SAMPLED
            | vk::ImageUsageFlags::TRANSFER_SRC;
        let depth = engine.create_image(vk::Format::D32_SFLOAT, o.width, o.height, usage_depth)?;
        let normals = engine.create_image(NORMAL_FORMAT, o.width, o.height, usage_normals)?;
        let ao = engine.create_image(vk::Format::R8_UNORM, o.width, o.height, usage_ao)?;
        let wrap = |img: &engine::EngineImage, name| {
            let desc = ImageDesc {
                format: img.format,
                width: img.width,
                height: img.height,
                layers: 1,
                usage: img.usage,
            };
            // SAFETY: the engine created the image with exactly `desc` on this device and
            // destroys it only after the wrapper is gone and the GPU is idle.
            unsafe { Image::from_external(&gpu, img.raw, &desc, ExternalState::UNDEFINED, name) }
        };
        let (depth_w, normals_w, ao_w) = (
            wrap(&depth, "depth")?,
            wrap(&normals, "normals")?,
            wrap(&ao, "ao")?,
        );
        // The edge-aware blur: what an engine would show on screen.
        let settings = AoSettings {
            blur: Some(BlurSettings::default()),
            ..AoSettings::new(o.method, Preset::Medium, b.radius)
        };
        // The second input path: the engine's buffers, wrapped once (the crate creates nothing
        // for them), drawn by the crate's depth peel with the mesh's own vertex layout
        // (position and normal as consecutive f32 vec3s) and one draw of all its indices.
        let wrap_buffer = |b: &engine::EngineBuffer| {
            // SAFETY: the engine created `b.raw` on this device with this size and usage, and
            // destroys it only after the wrapper is gone and the GPU is idle.
            unsafe { Buffer::from_external(&gpu, b.raw, b.size_bytes, b.usage) }
        };
        let (vertices_w, indices_w) = (wrap_buffer(&mesh.vertices)?, wrap_buffer(&mesh.indices)?);
        let layout = VertexLayout::CRATE;
        let draws = [MeshDraw {
            first_index: 0,
            index_count: mesh.index_count,
            vertex_offset: 0,
            placement: Placement::WorldFromModel(glam::DMat4::IDENTITY),
        }];
        let mut peel_renderer = if o.peel {
            Some(PeelRenderer::new(
                &gpu,
                &PeelRendererDesc {
                    width: o.width,
                    height: o.height,
                    settings,
                    peel: PeelSettings::default(),
                    layout,
                    // run_frame waits for each frame before the next is recorded.
                    frames_in_flight: 1,
                    output_format: vk::Format::R8_UNORM,
                    output_mode: OutputMode::Store,
                },
            )?)
        } else {
            None
        };
        let mut renderer = AoRenderer::new(
            &gpu,
            &RendererDesc {
                width: o.width,
                height: o.height,
                settings,
                depth_format: vk::Format::D32_SFLOAT,
                normals: o.engine_normals.then_some(NormalsDesc {
                    format: NORMAL_FORMAT,
                    encoding: NormalEncoding::SignedXyz,
                    space: NormalSpace::View,
                }),
                output_format: vk::Format::R8_UNORM,
                output_mode: OutputMode::Store,
            },
        )?;
        let depth_written = ExternalState::new(
            vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
            vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
            vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
        );
        let depth_next = ExternalState::new(
            vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
            vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
            vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ
                | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
        );
        let normals_written = ExternalState::new(
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
            vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
        );
        let sampled_by_lighting = ExternalState::new(
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            vk::PipelineStageFlags2::FRAGMENT_SHADER,
            vk::AccessFlags2::SHADER_SAMPLED_READ,
        );
        let centre = {
            let bounds = flat.bounds();
            0.5 * (bounds.min + bounds.max)
        };
        let aspect = o.width as f32 / o.height as f32;
        let projection = engine::reversed_infinite(fov_y_rad, aspect, near);
        for frame_index in 0..o.frames {
            // Orbit: 3 degrees per frame about the vertical axis through the scene's centre.
            let angle = (3.0 * frame_index as f32).to_radians();
            let orbit = Mat4::from_translation(centre)
                * Mat4::from_rotation_y(angle)
                * Mat4::from_translation(-centre);
            let view_from_world = b.camera.view_from_world * orbit;
            let camera = Camera {
                view_from_world,
                projection: Projection::Perspective {
                    fov_y_rad,
                    near,
                    far: f32::INFINITY,
                    depth: DepthMode::ReversedInfinite,
                },
            };
            let started = std::time::Instant::now();
            if let Some(peel_renderer) = peel_renderer.as_mut() {
                let mut layers_recorded = 0;
                engine.run_frame(|cmd| {
                    let inputs = PeelFrame {
                        camera: &camera,
                        geometry: PeelGeometry {
                            vertices: &vertices_w,
                            layout,
                            indices: &indices_w,
                            index_type: vk::IndexType::UINT32,
                            draws: &draws,
                        },
                        output: EngineImage {
                            image: &ao_w,
                            before: ExternalState::UNDEFINED,
                            after: sampled_by_lighting,
                        },
                    };
                    // SAFETY: as for the depth path below.
                    layers_recorded = unsafe { peel_renderer.record(cmd, &inputs) }?.layers_recorded;
                    Ok(())
                })?;
                println!(
                    "frame {frame_index}: {layers_recorded} layers peeled + multi-layer AO recorded, \
                     submitted and done in {:.1} ms (host wall clock)",
                    started.elapsed().as_secs_f64() * 1e3
                );
                continue;
            }
            engine.run_frame(|cmd| {
                engine.record_depth_pass(
                    cmd,
                    &pass,
                    &mesh,
                    &depth,
                    &normals,
                    projection * view_from_world,
                    view_from_world,
                );
                let inputs = FrameInputs {
                    camera: &camera,
                    depth: EngineImage {
                        image: &depth_w,
                        before: depth_written,
                        after: depth_next,
                    },
                    normals: o.engine_normals.then_some(EngineImage {
                        image: &normals_w,
                        before: normals_written,
                        after: normals_written,
                    }),
                    output: EngineImage {
                        image: &ao_w,
                        before: ExternalState::UNDEFINED,
                        after: sampled_by_lighting,
                    },
                };
                // SAFETY: `cmd` is recording outside rendering, and run_frame waits for the
                // GPU before anything used here is dropped.
                unsafe { renderer.record(cmd, &inputs) }?;
                Ok(())
            })?;
            println!(
                "frame {frame_index}: depth pre-pass + AO recorded, submitted and done in {:.1} ms (host wall clock)",
                started.elapsed().as_secs_f64() * 1e3
            );
        }
        let bytes = gpu.read_image_layer(&ao_w, 0)?;
        let values: Vec<f32> = bytes.iter().map(|&v| v as f32 / 255.0).collect();
        std::fs::create_dir_all(&o.out)?;
        let path = o.out.join("ao.png");
        layered_ao::image_io::write_png_gray8(&path, o.width, o.height, &values)?;
        let mean = values.iter().sum::<f32>() / values.len() as f32;
        println!("wrote {} (mean k_A {mean:.3})", path.display());
        drop((
            renderer,
            peel_renderer,
            vertices_w,
            indices_w,
            depth_w,
            normals_w,
            ao_w,
        ));
        for img in [depth, normals, ao] {
            engine.destroy_image(img)?;
        }
        engine.destroy_mesh(mesh)?;
        engine.destroy_depth_pass(pass);
    }
    drop(engine);
    if let Some(m) = monitor {
        let c = m.counts();
        println!("validation: {} error(s), {} warning(s)", c.errors, c.warnings);
        if c.total() > 0 {
            return Err(m.messages().join("\n").into());
        }
    }
    Ok(())
}
