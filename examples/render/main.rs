//! Renders one configuration of DESIGN.md §8: loads a scene, plans the frame
//! (`layered_ao::plan`), peels the scene into a multi-layer G-buffer on the GPU, computes
//! ambient occlusion from it at full or dual resolution, and with `--reference N` ray-traces the
//! ground truth on the CPU and reports the error against it. Writes the AO image, the depth
//! layers, the frame plan and the metrics. With `--frames N > 1` it renders N frames along a
//! camera path with temporal filtering instead (`sequence.rs`).
//!
//! `cargo run --release --example render -- [flags]` (`--help` lists them).
//!
//! - Timing (DESIGN §10) of a single frame: the peel and the AO work are measured separately,
//!   each as the median GPU time of [`TIMED_FRAMES`] runs after [`WARMUP_FRAMES`] warm-up runs
//!   (`layered_ao::timing::measure`); `timings_ms.total` is their sum.
//! - Radius: `--radius R`, else a built-in scene's own radius, else (a glTF file)
//!   [`setup::FILE_RADIUS_FRACTION_OF_DIAGONAL`] = 5% of the bounding-box diagonal.
//! - Normals are peeled only for methods that use them, so Crytek SSAO (`--method ssao`) runs
//!   without normal buffers; `plan.json` lists that under `left_out`.
//! - The ground truth needs the crate's `reference` feature (on by default) and is cached in
//!   `--cache DIR` (default `out/cache`, shared with the benchmark).
//! - The plan is built from the flags before any GPU work (nothing known about the scene yet);
//!   after the peel, render builds the plan the next frame would use from the layers found,
//!   and warns when its G-buffer bytes differ from what the peel allocated. `plan.json` holds
//!   both, and `--print-plan` prints both.
//! - `--frames N > 1`: every frame is planned from the previous one, its noise is rotated
//!   (`AoSettings::frame_index`), and it is timed once; `frames.csv` lists the frames.
//! - Exit status: 0 success, 1 failure while rendering (validation messages included), 2 bad
//!   command line.

mod cli;
mod error;
mod output;
mod path;
mod sequence;
mod setup;
mod truth;

use cli::{Command, Options};
use error::RenderError;
use layered_ao::ao::{AoOutput, AoPass, AoSettings};
use layered_ao::camera::Camera;
use layered_ao::dual::{DualPass, DualSettings};
use layered_ao::peel::{DepthPeeler, GpuMesh, LayeredGBuffer, PeelSettings};
use layered_ao::plan::{FramePlan, FrameRequest, Resolution, SceneFacts};
use layered_ao::temporal::accumulating_settings;
use layered_ao::timing::{measure, median, TIMED_FRAMES, WARMUP_FRAMES};
use layered_ao::vk::{Gpu, GpuOptions};
use output::Timing;
use sequence::FrameRun;
use setup::{RadiusSource, Setup};
use std::process::ExitCode;

fn main() -> ExitCode {
    let command = match cli::parse(std::env::args_os().skip(1)) {
        Ok(c) => c,
        Err(e) => {
            let e = RenderError::from(e);
            warn(&e.to_string());
            return e.exit_code();
        }
    };
    match command {
        Command::Help => {
            say(cli::USAGE);
            ExitCode::SUCCESS
        }
        Command::Run(options) => match run(&options) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                warn(&e.to_string());
                e.exit_code()
            }
        },
    }
}

/// Writes to stdout. Errors (a closed pipe, as in `render | head -1`) are ignored: the files
/// are the results, and `print!` would panic instead.
fn say(text: &str) {
    use std::io::Write as _;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}

/// Writes one `render: ...` line to stderr, ignoring errors for the same reason as [`say`].
pub fn warn(message: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr().lock(), "render: {message}");
}

/// The AO configuration of one run, resolved from the command line and the scene.
pub struct AoConfig {
    /// Method, preset and radius (world units) with the method's preset defaults.
    pub settings: AoSettings,
    pub radius_source: RadiusSource,
}

/// Everything measured by one run, for the plan and metrics files.
pub struct Measured {
    pub device: String,
    /// GPU time of the whole peel, milliseconds: the median over the timed frames.
    pub gbuffer_ms: f64,
    /// GPU time of the AO work (kernel, or dual's downsample + both terms + upsample),
    /// milliseconds: the median over the timed frames.
    pub ao_ms: f64,
    /// GPU time of the temporal filter, milliseconds (median over the frames); `None` without
    /// the filter.
    pub temporal_ms: Option<f64>,
    pub timing: Timing,
    /// The last frame's layers and coverage.
    pub layers_used: u32,
    /// Covered pixels per peeled layer, the empty probe included.
    pub coverage_px: Vec<u64>,
    /// `None` when the run was not validated.
    pub validation_messages: Option<u64>,
}

/// Refuses what this build cannot run, before any work is done.
fn refuse_unavailable(options: &Options) -> Result<(), RenderError> {
    if options.ao.reference_rays > 0 && !cfg!(feature = "reference") {
        return Err(RenderError::usage(
            "--reference needs the crate's `reference` feature, which this build leaves out".into(),
        ));
    }
    Ok(())
}

/// The AO settings for this scene, checked before the GPU is touched.
fn ao_config(options: &Options, setup: &Setup) -> Result<AoConfig, RenderError> {
    let (radius, radius_source) = setup::ao_radius(setup, options.ao.radius)?;
    let settings = AoSettings::new(options.ao.method, options.ao.preset, radius);
    settings.validate()?;
    Ok(AoConfig {
        settings,
        radius_source,
    })
}

/// What the flags ask every frame to do; the library's plan is derived from it.
fn frame_request(options: &Options, config: &AoConfig) -> FrameRequest {
    FrameRequest {
        width: options.width_px,
        height: options.height_px,
        peel: PeelSettings {
            max_layers: options.layers,
            min_separation: options.min_separation,
            // A method without normals gets a G-buffer without them: the peel is cheaper, and
            // that saving belongs to the method.
            normals: config.settings.method.uses_normals(),
        },
        ao: config.settings,
        resolution: match options.ao.resolution {
            cli::Resolution::Full => Resolution::Full,
            // The library's defaults, whose combination rule was chosen by measured error (see
            // `layered_ao::dual::Combine`).
            cli::Resolution::Dual => Resolution::Dual(DualSettings::default()),
        },
        temporal: options.ao.temporal,
    }
}

/// `request` for frame `frame`: the kernels rotate their noise by the frame index, and with
/// temporal filtering the frames past the young history spend their samples as
/// `layered_ao::temporal::accumulating_settings` says.
pub fn request_for_frame(request: &FrameRequest, frame: u32) -> FrameRequest {
    let ao = AoSettings {
        frame_index: frame,
        ..request.ao
    };
    let ao = match request.temporal {
        Some(_) => accumulating_settings(&ao),
        None => ao,
    };
    FrameRequest { ao, ..*request }
}

/// The plan's G-buffer bytes against what a peel allocated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BytesCheck {
    pub planned: u64,
    pub allocated: u64,
}

impl BytesCheck {
    pub fn matches(&self) -> bool {
        self.planned == self.allocated
    }

    /// The warning to print when they differ (a driver that pads images, or a plan that no
    /// longer describes the peel).
    pub fn warning(&self) -> Option<String> {
        (!self.matches()).then(|| {
            format!(
                "warning: the frame plan counts {} G-buffer bytes but the peel allocated {}",
                self.planned, self.allocated
            )
        })
    }
}

/// The plan the next frame would use, from the layers this frame's peel found, and its
/// G-buffer bytes against what the peel allocated: that plan keeps exactly the layers found
/// (its probe layer is scratch), so the two must agree.
pub fn next_frame_plan(
    request: &FrameRequest,
    gbuffer: &LayeredGBuffer,
) -> Result<(FramePlan, BytesCheck), RenderError> {
    let facts = SceneFacts {
        layers_present: Some(gbuffer.layers_used()),
    };
    let plan = FramePlan::new(request, &facts)?;
    let check = BytesCheck {
        planned: plan.gbuffer_bytes(),
        allocated: gbuffer.bytes(),
    };
    Ok((plan, check))
}

/// The AO pipelines a request needs: the kernels, and the dual-resolution passes with their
/// settings when the request is dual.
pub struct AoPipelines {
    pass: AoPass,
    dual: Option<(DualPass, DualSettings)>,
}

impl AoPipelines {
    pub fn new(gpu: &Gpu, resolution: &Resolution) -> Result<Self, RenderError> {
        Ok(Self {
            pass: AoPass::new(gpu)?,
            dual: match resolution {
                Resolution::Full => None,
                Resolution::Dual(d) => Some((DualPass::new(gpu)?, *d)),
            },
        })
    }

    /// The AO of layer 0 of `gbuffer`, at the resolution these pipelines were built for.
    pub fn run(
        &self,
        gpu: &Gpu,
        gbuffer: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
    ) -> Result<AoOutput, RenderError> {
        let out = match &self.dual {
            Some((dual, d)) => dual.run(gpu, &self.pass, gbuffer, camera, settings, d)?,
            None => self.pass.run(gpu, gbuffer, camera, settings)?,
        };
        Ok(out)
    }
}

/// What the GPU part of a run produced, single frame or sequence.
struct Rendered {
    /// The last frame's G-buffer and camera.
    gbuffer: LayeredGBuffer,
    camera: Camera,
    /// The last frame's result, row 0 at the top.
    ao: Vec<f32>,
    gbuffer_ms: f64,
    ao_ms: f64,
    temporal_ms: Option<f64>,
    timing: Timing,
    /// The plan a frame after the last would use, and its G-buffer bytes against the last
    /// peel's allocation.
    next_plan: FramePlan,
    check: BytesCheck,
    /// Every frame of a sequence; empty for a single frame.
    frames: Vec<FrameRun>,
}

fn run(options: &Options) -> Result<(), RenderError> {
    refuse_unavailable(options)?;
    let aspect = options.width_px as f32 / options.height_px as f32;
    let setup = setup::load(&options.scene, &options.camera, aspect)?;
    let config = ao_config(options, &setup)?;
    let request = frame_request(options, &config);
    // Before anything is allocated, with nothing known about the scene yet (DESIGN §6).
    let first_plan = FramePlan::new(&request, &SceneFacts::default())?;
    if let Some(path) = &options.export_gltf {
        output::export_geometry(&setup.flat, path)?;
    }
    let dir = &options.out_dir;
    std::fs::create_dir_all(dir).map_err(|source| RenderError::Io {
        path: dir.clone(),
        source,
    })?;

    let gpu = Gpu::new(&GpuOptions {
        validation: options.validation,
        device: options.device.clone(),
    })?;
    // Kept past the context's drop: objects leaked at device destruction are reported then.
    let monitor = gpu.validation();
    let device = gpu.device_name().to_string();
    let mut rendered = if options.ao.frames > 1 {
        let s = sequence::render(&gpu, &setup, options, &first_plan)?;
        let camera = s.frames.last().map_or(setup.camera, |f| f.camera);
        let each =
            |f: fn(&FrameRun) -> Option<f64>| median(&s.frames.iter().filter_map(f).collect::<Vec<_>>());
        Rendered {
            gbuffer_ms: each(|f| Some(f.gbuffer_ms)),
            ao_ms: each(|f| Some(f.ao_ms)),
            temporal_ms: options.ao.temporal.map(|_| each(|f| f.temporal_ms)),
            timing: Timing::PerFrame {
                frames: options.ao.frames,
            },
            gbuffer: s.gbuffer,
            camera,
            ao: s.ao,
            next_plan: s.next_plan,
            check: s.check,
            frames: s.frames,
        }
    } else {
        render_timed(&gpu, &setup, &first_plan)?
    };
    let check = rendered.check;
    if let Some(text) = check.warning() {
        warn(&text);
    }
    let g = &rendered.gbuffer;
    let mut files_written = output::write_layers(&gpu, g, dir)?.files_written;
    files_written += output::write_ao(dir, g.width, g.height, &rendered.ao)?.files_written;
    if options.print_plan {
        say(&output::plan_text(
            options,
            &first_plan,
            &rendered.next_plan,
            g,
            check,
        ));
    }
    let plan = output::plan_json(
        &setup,
        options,
        &config,
        &first_plan,
        &rendered.next_plan,
        g,
        check,
    );
    output::write_text(&dir.join("plan.json"), &plan.to_pretty())?;
    let layers_used = g.layers_used();
    let coverage_px = g.coverage_px.clone();
    drop(rendered.gbuffer);
    drop(gpu);
    let validation_messages = monitor.as_ref().map(|m| m.counts().total());

    // The CPU ground truth runs after the GPU context is gone: it needs none, and the device
    // is not held through a computation that can take minutes.
    let radius = config.settings.radius;
    let reference = if rendered.frames.is_empty() {
        truth::single(&setup, options, radius, &rendered.camera, &rendered.ao)?
    } else {
        truth::per_frame(&setup, options, radius, &mut rendered.frames, &rendered.ao)?
    };
    match &reference {
        Some(_) => files_written += output::REFERENCE_FILES.len(),
        None => output::remove_stale_files(dir, &output::REFERENCE_FILES)?,
    }
    if rendered.frames.is_empty() {
        output::remove_stale_files(dir, &[output::FRAMES_CSV])?;
    } else {
        output::write_text(
            &dir.join(output::FRAMES_CSV),
            &output::frames_csv(&rendered.frames),
        )?;
        files_written += 1;
    }
    let measured = Measured {
        device,
        gbuffer_ms: rendered.gbuffer_ms,
        ao_ms: rendered.ao_ms,
        temporal_ms: rendered.temporal_ms,
        timing: rendered.timing,
        layers_used,
        coverage_px,
        validation_messages,
    };
    let metrics = output::metrics_json(
        &setup,
        options,
        &config,
        &measured,
        reference.as_ref(),
        &rendered.frames,
    );
    output::write_text(&dir.join("metrics.json"), &metrics.to_pretty())?;
    files_written += 2;
    say(&output::summary(
        &setup,
        options,
        &config,
        &measured,
        reference.as_ref(),
        &rendered.frames,
    ));
    say(&format!("wrote {files_written} files to {}\n", dir.display()));
    match (validation_messages, &monitor) {
        (Some(count), Some(m)) if count > 0 => Err(RenderError::Validation {
            count,
            messages: m.messages(),
        }),
        _ => Ok(()),
    }
}

/// One frame, no temporal filter: peels and runs the AO, each warmed up and timed on its own,
/// so that the AO median is not mixed with peel time. The AO of every timed run reads the same
/// (last) G-buffer.
fn render_timed(gpu: &Gpu, setup: &Setup, plan: &FramePlan) -> Result<Rendered, RenderError> {
    let request = &plan.request;
    let peel = PeelSettings {
        max_layers: plan.layers_planned,
        ..request.peel
    };
    let peeler = DepthPeeler::new(gpu)?;
    let mesh = GpuMesh::upload(gpu, &setup.flat)?;
    let camera = &setup.camera;
    let (gbuffer, gbuffer_ms) = measure(WARMUP_FRAMES, TIMED_FRAMES, || {
        let g = peeler.peel(gpu, &mesh, camera, request.width, request.height, &peel)?;
        let ms = g.gbuffer_ms;
        Ok::<_, RenderError>((g, ms))
    })?;
    let pipelines = AoPipelines::new(gpu, &request.resolution)?;
    let (ao, ao_ms) = measure(WARMUP_FRAMES, TIMED_FRAMES, || {
        let out = pipelines.run(gpu, &gbuffer, camera, &request.ao)?;
        let ms = out.ao_ms;
        Ok::<_, RenderError>((out, ms))
    })?;
    let values = gpu.read_image_f32(&ao.image, 0)?;
    let (next_plan, check) = next_frame_plan(&request_for_frame(request, 1), &gbuffer)?;
    Ok(Rendered {
        gbuffer,
        camera: *camera,
        ao: values,
        gbuffer_ms,
        ao_ms,
        temporal_ms: None,
        timing: Timing::Median {
            frames_timed: TIMED_FRAMES,
            warmup_frames: WARMUP_FRAMES,
        },
        next_plan,
        check,
        frames: Vec::new(),
    })
}
