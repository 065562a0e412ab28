//! A minimal engine that integrates layered-ao: it brings its own Vulkan instance, device,
//! queue, gpu-allocator, command buffers with frames in flight and depth pre-pass (`engine.rs`,
//! plain `ash`), renders a built-in scene with a reversed-infinite projection for a few frames
//! while the camera orbits, and each frame records one `AoPipeline` frame into its own command
//! buffer against its own depth and output images. The last frame's AO is written as PNG.
//!
//! ```sh
//! cargo run --release --example integrate -- --scene cornell --frames 4 --out out/integrate
//! cargo run --release --example integrate -- --peel --layers 4 --resolution dual --temporal
//! cargo run --release --example integrate -- --outputs ao,bent-normals,ssdo
//! LAYERED_AO_VALIDATION=1 cargo run --release --example integrate   # validated, fails on any message
//! ```
//!
//! Two inputs: the engine's depth pre-pass (`InputDesc::Depth`, with `--engine-normals` its
//! normals too, else the crate reconstructs them), or `--peel`: the crate depth-peels the
//! engine's own vertex and index buffers into `--layers K` layers (`InputDesc::Peel`) and
//! computes multi-layer AO. `--resolution dual` and `--temporal` (filtering across the orbit's
//! frames) work with both. `--help` lists every flag.
//!
//! `--outputs bent-normals,ssdo`: the crate also writes the view-space bent normals into an
//! engine RGBA16F image (stored) and adds its SSDO radiance into the engine's RGBA16F lit image,
//! which the engine cleared to black first (it has no lights of its own). Over the depth input
//! the engine's pre-pass writes the albedo SSDO reflects (`SurfaceDesc`); a peel reads it from
//! the engine's vertices (`VertexLayout::albedo`). The last frame's images are written as
//! `bent_normal.png` (xyz * 0.5 + 0.5) and `ssdo.png` (x / (1 + x), sRGB).

mod cli;
#[path = "../common/mod.rs"]
mod common;
mod engine;

use cli::Options;
use engine::{Engine, EngineResult, FrameRing, GBufferTargets, ALBEDO_FORMAT, NORMAL_FORMAT, VERTEX_LAYOUT};
use glam::{Mat4, Vec3};
use layered_ao::ao::{AoSettings, BlurSettings, Preset};
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::engine::{
    DirectionalOutputDesc, NormalEncoding, NormalSpace, NormalsDesc, OutputMode, SurfaceDesc,
};
use layered_ao::peel::{MeshDraw, PeelGeometry, PeelSettings, Placement};
use layered_ao::pipeline::{
    AoPipeline, EngineImage, EngineOutputImages, EngineOutputs, FrameInputs, GuardBand, InputDesc,
    OutputDesc, Outputs, PipelineDesc, Source, SurfaceImages, Timing,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::temporal::TemporalSettings;
use layered_ao::vk::ash::vk;
use layered_ao::vk::{Buffer, ExternalState, GpuTimer};
use std::process::ExitCode;

/// The engine's depth format (reversed-infinite depth needs the float precision).
const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;
/// The engine's AO target: what a lighting pass samples.
const AO_FORMAT: vk::Format = vk::Format::R8_UNORM;
/// The engine's bent-normal and lit images: signed and above-1 values kept.
const DIRECTIONAL_FORMAT: vk::Format = vk::Format::R16G16B16A16_SFLOAT;

fn main() -> ExitCode {
    let options = match cli::parse() {
        Ok(o) => o,
        Err(e) => return common::usage_exit(e),
    };
    match run(&options) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("integrate: {e}");
            ExitCode::FAILURE
        }
    }
}

/// What the flags ask of the pipeline.
fn pipeline_desc(o: &Options, radius: f32) -> PipelineDesc {
    // The edge-aware blur: what an engine would show on screen.
    let ao = AoSettings {
        blur: Some(BlurSettings::default()),
        ..AoSettings::new(o.method, Preset::Medium, radius)
    };
    let input = if o.peel {
        InputDesc::Peel {
            peel: PeelSettings {
                max_layers: o.layers(),
                normals: o.method.uses_normals(),
                ..PeelSettings::default()
            },
            layout: VERTEX_LAYOUT,
        }
    } else {
        InputDesc::Depth {
            format: DEPTH_FORMAT,
            normals: o.engine_normals.then_some(NormalsDesc {
                format: NORMAL_FORMAT,
                encoding: NormalEncoding::SignedXyz,
                space: NormalSpace::View,
            }),
            surface: o.outputs.ssdo.then_some(SurfaceDesc::albedo(ALBEDO_FORMAT)),
        }
    };
    let outputs = Outputs {
        engine: EngineOutputs {
            bent_normals: o
                .outputs
                .bent_normals
                .then_some(DirectionalOutputDesc::store(DIRECTIONAL_FORMAT)),
            ssdo: o
                .outputs
                .ssdo
                .then_some(DirectionalOutputDesc::add(DIRECTIONAL_FORMAT)),
        },
        ..o.outputs
    };
    PipelineDesc {
        width: o.width,
        height: o.height,
        input,
        ao,
        resolution: o.resolution.resolution(),
        temporal: o.temporal.then(TemporalSettings::default),
        output: OutputDesc::Engine {
            format: AO_FORMAT,
            mode: OutputMode::Store,
        },
        frames_in_flight: o.frames_in_flight,
        guard_band: GuardBand::Off,
        outputs,
    }
}

/// The states the engine's images are in around the crate's commands.
struct States {
    depth_written: ExternalState,
    depth_next: ExternalState,
    normals_written: ExternalState,
    sampled_by_lighting: ExternalState,
    lit_cleared: ExternalState,
}

const STATES: States = States {
    depth_written: ExternalState::new(
        vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
        vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
        vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
    ),
    depth_next: ExternalState::new(
        vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
        vk::PipelineStageFlags2::from_raw(
            vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS.as_raw()
                | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS.as_raw(),
        ),
        vk::AccessFlags2::from_raw(
            vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ.as_raw()
                | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE.as_raw(),
        ),
    ),
    normals_written: ExternalState::new(
        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
        vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
    ),
    sampled_by_lighting: ExternalState::new(
        vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        vk::PipelineStageFlags2::FRAGMENT_SHADER,
        vk::AccessFlags2::SHADER_SAMPLED_READ,
    ),
    // Where `Engine::record_clear` leaves the lit image.
    lit_cleared: ExternalState::new(
        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
        vk::PipelineStageFlags2::CLEAR,
        vk::AccessFlags2::TRANSFER_WRITE,
    ),
};

/// The frame's stage times (the crate's timing regions), for the log line.
fn stage_line(timer: &GpuTimer) -> EngineResult<String> {
    let parts: Vec<String> = timer
        .read()?
        .iter()
        .map(|r| format!("{} {:.2} ms", r.name, r.ms))
        .collect();
    Ok(parts.join(", "))
}

fn run(o: &Options) -> EngineResult<()> {
    let b = builtin(&o.scene).ok_or_else(|| format!("--scene {}: not a built-in scene", o.scene))?;
    let (fov_y_rad, near) = match b.camera.projection {
        Projection::Perspective { fov_y_rad, near, .. } => (fov_y_rad, near),
        Projection::Orthographic { height, .. } => (2.0 * (0.25 * height).atan(), 0.1),
    };
    let engine = Engine::new(o.validation || layered_ao::vk::validation_requested_by_env())?;
    let monitor = engine.monitor();
    {
        // Everything made from the crate is dropped at the end of this block, before the
        // engine destroys its device.
        let gpu = engine.layered_ao(!o.own_allocator)?;
        println!(
            "engine device: {}, {} allocator, {} frame(s) in flight",
            gpu.device_name(),
            if o.own_allocator {
                "the crate's own"
            } else {
                "shared"
            },
            o.frames_in_flight
        );
        let flat = b.scene.flatten();
        let mesh = engine.upload_mesh(&flat)?;
        // Over its depth the engine hands SSDO its G-buffer's albedo; a peel reads the vertices'.
        let gbuffer_albedo = o.outputs.ssdo && !o.peel;
        let pass = engine.create_gbuffer_pass(DEPTH_FORMAT, gbuffer_albedo)?;
        let usage_depth = vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | vk::ImageUsageFlags::SAMPLED;
        let usage_normals = vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::SAMPLED;
        // The engine samples the AO in its lighting and copies it out for the PNG.
        let usage_ao = vk::ImageUsageFlags::COLOR_ATTACHMENT
            | vk::ImageUsageFlags::SAMPLED
            | vk::ImageUsageFlags::TRANSFER_SRC;
        // The lit image is cleared by the engine (a transfer) before the crate adds into it.
        let usage_lit = usage_ao | vk::ImageUsageFlags::TRANSFER_DST;
        let image = |format, usage| engine.create_image(format, o.width, o.height, usage);
        let depth = image(DEPTH_FORMAT, usage_depth)?;
        let normals = image(NORMAL_FORMAT, usage_normals)?;
        let ao = image(AO_FORMAT, usage_ao)?;
        let albedo = gbuffer_albedo
            .then(|| image(ALBEDO_FORMAT, usage_normals))
            .transpose()?;
        let bent = o
            .outputs
            .bent_normals
            .then(|| image(DIRECTIONAL_FORMAT, usage_ao))
            .transpose()?;
        let lit = o
            .outputs
            .ssdo
            .then(|| image(DIRECTIONAL_FORMAT, usage_lit))
            .transpose()?;
        let wrap = |img: &engine::EngineImage, name| img.wrap(&gpu, name);
        let (depth_w, normals_w, ao_w) = (
            wrap(&depth, "depth")?,
            wrap(&normals, "normals")?,
            wrap(&ao, "ao")?,
        );
        let wrap_some = |img: Option<&engine::EngineImage>, name| img.map(|i| wrap(i, name)).transpose();
        let albedo_w = wrap_some(albedo.as_ref(), "albedo")?;
        let bent_w = wrap_some(bent.as_ref(), "bent normals")?;
        let lit_w = wrap_some(lit.as_ref(), "lit")?;
        // The engine's buffers, wrapped once (the crate creates nothing for them), for the
        // peel input: one draw of all the mesh's indices.
        let wrap_buffer = |b: &engine::EngineBuffer| {
            // SAFETY: the engine created `b.raw` on this device with this size and usage, and
            // destroys it only after the wrapper is gone and the GPU is idle.
            unsafe { Buffer::from_external(&gpu, b.raw, b.size_bytes, b.usage) }
        };
        let (vertices_w, indices_w) = (wrap_buffer(&mesh.vertices)?, wrap_buffer(&mesh.indices)?);
        let draws = [MeshDraw {
            first_index: 0,
            index_count: mesh.index_count,
            vertex_offset: 0,
            placement: Placement::WorldFromModel(glam::DMat4::IDENTITY),
        }];
        let geometry = PeelGeometry {
            vertices: &vertices_w,
            layout: VERTEX_LAYOUT,
            indices: &indices_w,
            index_type: vk::IndexType::UINT32,
            draws: &draws,
        };
        let desc = pipeline_desc(o, b.radius);
        let mut pipeline = AoPipeline::new(&gpu, &desc)?;
        if o.print_plan {
            print!("{}", pipeline.plan());
        }
        let fif = o.frames_in_flight as usize;
        let ring = engine.create_frames(fif)?;
        // One timer per slot: it is read and reset only once its slot's frame has finished.
        let timers = (0..fif)
            .map(|_| GpuTimer::new(&gpu, 8))
            .collect::<Result<Vec<_>, _>>()?;
        let centre = {
            let bounds = flat.bounds();
            0.5 * (bounds.min + bounds.max)
        };
        let aspect = o.width as f32 / o.height as f32;
        let projection = engine::reversed_infinite(fov_y_rad, aspect, near);
        let mut pending: Vec<Option<(u32, u32)>> = vec![None; fif];
        let frames = FrameLoop {
            engine: &engine,
            ring: &ring,
            timers: &timers,
        };
        let recorded = (0..o.frames).try_for_each(|frame_index| {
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
            let slot = frame_index as usize % fif;
            let (cmd, timer) = frames.begin(slot, &mut pending)?;
            // The lighting pass of the frame before sampled the AO: this frame's output waits
            // for that read. The first frame has no earlier contents to keep.
            let ao_before = match frame_index {
                0 => ExternalState::UNDEFINED,
                _ => STATES.sampled_by_lighting,
            };
            let output = Some(EngineImage {
                image: &ao_w,
                before: ao_before,
                after: STATES.sampled_by_lighting,
            });
            // The bent normals are overwritten as the AO is; SSDO is added into the lit image,
            // which the engine, with no lights of its own, clears to black each frame.
            let directional_outputs = EngineOutputImages {
                bent_normals: bent_w.as_ref().map(|image| EngineImage {
                    image,
                    before: ao_before,
                    after: STATES.sampled_by_lighting,
                }),
                ssdo: lit_w.as_ref().map(|image| EngineImage {
                    image,
                    before: STATES.lit_cleared,
                    after: STATES.sampled_by_lighting,
                }),
            };
            if let Some(lit) = &lit {
                engine.record_clear(cmd, lit, [0.0; 4]);
            }
            let source = if o.peel {
                Source::Geometry(geometry)
            } else {
                let targets = GBufferTargets {
                    depth: &depth,
                    normals: &normals,
                    albedo: albedo.as_ref(),
                };
                let clip_from_world = projection * view_from_world;
                engine.record_gbuffer_pass(cmd, &pass, &mesh, &targets, clip_from_world, view_from_world)?;
                Source::Depth {
                    depth: EngineImage {
                        image: &depth_w,
                        before: STATES.depth_written,
                        after: STATES.depth_next,
                    },
                    normals: o.engine_normals.then_some(EngineImage {
                        image: &normals_w,
                        before: STATES.normals_written,
                        after: STATES.normals_written,
                    }),
                    // Left as the pre-pass wrote it, for its next clear.
                    surface: albedo_w.as_ref().map(|image| SurfaceImages {
                        albedo: EngineImage {
                            image,
                            before: STATES.normals_written,
                            after: STATES.normals_written,
                        },
                        direct_light: None,
                    }),
                }
            };
            let inputs = FrameInputs {
                output,
                directional_outputs,
                timer: Some((timer, Timing::Stages)),
                ..FrameInputs::new(&camera, source)
            };
            // SAFETY: `cmd` is the engine's, recording outside rendering, on this thread; every
            // image and buffer in `inputs` and the pipeline outlive its execution (the ring is
            // destroyed, after an idle wait, before any of them).
            let recorded = unsafe { pipeline.record(cmd, &inputs) };
            // Submitted even when the crate refused: it records nothing then, and the slot's
            // fence must be signalled again for the next wait on it.
            engine.submit_frame(&ring, slot)?;
            let recorded = recorded?;
            pending[slot] = Some((frame_index, recorded.layers));
            Ok::<(), Box<dyn std::error::Error>>(())
        });
        // Every frame still in flight is waited for before anything it uses is dropped.
        engine.destroy_frames(ring)?;
        recorded?;
        let mut last: Vec<(u32, u32, usize)> = pending
            .iter()
            .enumerate()
            .filter_map(|(slot, p)| p.map(|(frame, layers)| (frame, layers, slot)))
            .collect();
        last.sort_unstable();
        for (frame, layers, slot) in last {
            println!("frame {frame}: {layers} layer(s); {}", stage_line(&timers[slot])?);
        }
        let summary = check_ao(&gpu.read_image_f32(pipeline.ao_image(), 0)?)?;
        let bytes = gpu.read_image_layer(&ao_w, 0)?;
        let values: Vec<f32> = bytes.iter().map(|&v| v as f32 / 255.0).collect();
        std::fs::create_dir_all(&o.out).map_err(|e| format!("--out {}: {e}", o.out.display()))?;
        let path = o.out.join("ao.png");
        layered_ao::image_io::write_png_gray8(&path, o.width, o.height, &values)?;
        println!("wrote {} ({summary})", path.display());
        if let Some(b) = &bent_w {
            let path = o.out.join("bent_normal.png");
            write_bent_normals(&path, o.width, o.height, &gpu.read_image_rgba16f(b, 0)?)?;
            println!("wrote {}", path.display());
        }
        if let Some(l) = &lit_w {
            let path = o.out.join("ssdo.png");
            let summary = write_lit(&path, o.width, o.height, &gpu.read_image_rgba16f(l, 0)?)?;
            println!("wrote {} ({summary})", path.display());
        }
        drop((pipeline, timers, vertices_w, indices_w, depth_w, normals_w, ao_w));
        drop((albedo_w, bent_w, lit_w));
        for img in [Some(depth), Some(normals), Some(ao), albedo, bent, lit]
            .into_iter()
            .flatten()
        {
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

/// The engine's frames in flight and their timers.
struct FrameLoop<'a> {
    engine: &'a Engine,
    ring: &'a FrameRing,
    timers: &'a [GpuTimer],
}

impl FrameLoop<'_> {
    /// Begins slot `slot`: waits for its last frame, prints that frame's times, and resets the
    /// slot's timer for the new one.
    fn begin(
        &self,
        slot: usize,
        pending: &mut [Option<(u32, u32)>],
    ) -> EngineResult<(vk::CommandBuffer, &GpuTimer)> {
        let cmd = self.engine.begin_frame(self.ring, slot)?;
        let timer = &self.timers[slot];
        if let Some((frame, layers)) = pending[slot].take() {
            println!("frame {frame}: {layers} layer(s); {}", stage_line(timer)?);
        }
        timer.reset();
        Ok((cmd, timer))
    }
}

/// The crate's k_A of the last frame: finite and in [0, 1] everywhere, or an error; the
/// summary line says how much of the frame is occluded.
fn check_ao(values: &[f32]) -> EngineResult<String> {
    if let Some(bad) = values.iter().find(|k| !(0.0..=1.0).contains(*k)) {
        return Err(format!("the AO has a value {bad} outside [0, 1]").into());
    }
    let n = values.len().max(1) as f32;
    let mean = values.iter().sum::<f32>() / n;
    let min = values.iter().copied().fold(1.0f32, f32::min);
    // Below 0.9: visibly darkened in the preview.
    let occluded = values.iter().filter(|&&k| k < 0.9).count() as f32 / n;
    Ok(format!(
        "k_A mean {mean:.3}, min {min:.3}, {:.1}% of pixels below 0.9",
        100.0 * occluded
    ))
}

/// `bent_normal.png`: the view-space bent normal as colour, xyz * 0.5 + 0.5 (sky: grey).
/// Refuses an image whose xyz is neither 0 (sky) nor a unit vector: f16 rounding keeps a unit
/// vector's length within 1e-3, a wrong image misses by far more.
fn write_bent_normals(
    path: &std::path::Path,
    width: u32,
    height: u32,
    texels: &[[f32; 4]],
) -> EngineResult<()> {
    let xyz = |t: &[f32; 4]| Vec3::new(t[0], t[1], t[2]);
    if let Some(bad) = texels
        .iter()
        .map(xyz)
        .find(|v| *v != Vec3::ZERO && !(0.99..=1.01).contains(&v.length()))
    {
        return Err(format!("a bent normal {bad} is neither 0 (sky) nor of unit length").into());
    }
    let rgba: Vec<u8> = texels
        .iter()
        .flat_map(|t| {
            let c = (xyz(t) * 0.5 + 0.5).clamp(Vec3::ZERO, Vec3::ONE) * 255.0;
            [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8, u8::MAX]
        })
        .collect();
    Ok(layered_ao::image_io::write_png_rgba8(path, width, height, &rgba)?)
}

/// `ssdo.png`: the lit image (black plus the crate's SSDO) tone-mapped as the bench's sheets
/// are; the summary gives its mean radiance per channel over the pixels it lights.
fn write_lit(path: &std::path::Path, width: u32, height: u32, texels: &[[f32; 4]]) -> EngineResult<String> {
    let radiance: Vec<Vec3> = texels.iter().map(|t| Vec3::new(t[0], t[1], t[2])).collect();
    if let Some(bad) = radiance.iter().find(|v| !v.is_finite() || v.min_element() < 0.0) {
        return Err(format!("the SSDO radiance has a value {bad} that is negative or not finite").into());
    }
    let rgb = common::directional::tone_map(&radiance);
    let rgba: Vec<u8> = rgb
        .chunks_exact(3)
        .flat_map(|c| [c[0], c[1], c[2], u8::MAX])
        .collect();
    layered_ao::image_io::write_png_rgba8(path, width, height, &rgba)?;
    let lit: Vec<Vec3> = radiance.into_iter().filter(|v| *v != Vec3::ZERO).collect();
    let mean = lit.iter().sum::<Vec3>() / lit.len().max(1) as f32;
    Ok(format!(
        "mean radiance rgb ({:.3}, {:.3}, {:.3}) over its {} non-black pixels",
        mean.x,
        mean.y,
        mean.z,
        lit.len()
    ))
}
