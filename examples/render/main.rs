//! Renders one configuration: loads a scene, plans the frame (`layered_ao::plan`), peels the
//! scene into a multi-layer G-buffer on the GPU and computes ambient occlusion from it at full
//! or dual resolution (one `AoPipeline`), and with `--reference N` ray-traces the ground truth
//! on the CPU and reports the error against it. Writes the AO image, the depth layers, the
//! frame plan and the metrics. With `--frames N > 1` it renders N frames along a camera path
//! with temporal filtering instead (`sequence.rs`).
//!
//! `cargo run --release --example render -- [flags]` (`--help` lists them).
//!
//! - Timing of a single frame: the peel and the AO work are measured separately,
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
//! - `metrics.json` records the flags under `config`; `--config metrics.json` runs that
//!   configuration again, with any flag given beside it overriding the saved one.
//! - Exit status: 0 success, 1 failure while rendering (validation messages included), 2 bad
//!   command line.

mod cli;
#[path = "../common/mod.rs"]
mod common;
mod directional;
mod error;
mod output;
mod path;
mod records;
mod sequence;
mod setup;
mod truth;

use cli::Options;
use common::files::{write_csv, write_json};
use common::Provenance;
use error::RenderError;
use layered_ao::ao::AoSettings;
use layered_ao::camera::Camera;
use layered_ao::peel::{GBufferView, GpuMesh, LayerData, PeelSettings, VertexLayout};
use layered_ao::pipeline::{AoPipeline, FrameInputs, InputDesc, OutputDesc, PipelineDesc, Source};
use layered_ao::plan::FramePlan;
use layered_ao::timing::{median, TIMED_FRAMES, WARMUP_FRAMES};
use layered_ao::vk::{Gpu, GpuOptions, GpuTimer};
use output::Timing;
use sequence::FrameRun;
use setup::{RadiusSource, Setup};
use std::process::ExitCode;

fn main() -> ExitCode {
    let options = match cli::parse(std::env::args_os()) {
        Ok(o) => o,
        Err(e) => return common::usage_exit(e),
    };
    match run(&options) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            warn(&e.to_string());
            e.exit_code()
        }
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
    /// Crate version, commit, device, driver and date.
    pub provenance: Provenance,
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
    /// The G-buffer's border beyond the frame on each side.
    pub guard_band_px: u32,
    /// Covered pixels per peeled layer, the empty probe included.
    pub coverage_px: Vec<u64>,
    /// `None` when the run was not validated.
    pub validation_messages: Option<u64>,
}

/// Refuses what this build cannot run, before any work is done.
fn refuse_unavailable(options: &Options) -> Result<(), RenderError> {
    if options.ao.reference_rays > 0 && !cfg!(feature = "reference") {
        return Err(RenderError::usage(
            "--reference",
            "needs the crate's `reference` feature, which this build leaves out".into(),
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

/// What the flags ask the frames to do: the library's pipeline description (the plan and
/// every frame follow from it). A single frame has no temporal filter.
fn pipeline_desc(options: &Options, config: &AoConfig) -> PipelineDesc {
    PipelineDesc {
        width: options.width_px,
        height: options.height_px,
        input: InputDesc::Peel {
            peel: PeelSettings {
                max_layers: options.layers,
                min_separation: options.min_separation,
                // A method without normals gets a G-buffer without them: the peel is cheaper,
                // and that saving belongs to the method.
                normals: config.settings.method.uses_normals(),
                generator: options.gbuffer_method,
                ..PeelSettings::default()
            },
            layout: VertexLayout::CRATE,
        },
        ao: config.settings,
        resolution: options.ao.resolution.resolution(),
        temporal: options.ao.temporal.filter(|_| options.ao.frames > 1),
        output: OutputDesc::Own,
        frames_in_flight: 1,
        guard_band: options.guard_band,
        outputs: options.ao.outputs,
    }
}

/// The plan's bytes against what the pipeline allocated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BytesCheck {
    pub planned: u64,
    pub allocated: u64,
}

/// How far the allocation may exceed the plan, which counts texels x extent: every allocation
/// is rounded up to its alignment (on lavapipe a 1x1 placeholder image takes 256 bytes, less
/// than a page in all), and drivers pad optimally tiled images to whole tiles (lavapipe: 16 x 16
/// texels, +2.8% at 641 x 479).
const ALLOCATION_SLACK_BYTES: u64 = 4096;
const ALLOCATION_SLACK_FRACTION: f64 = 0.05;

impl BytesCheck {
    pub fn matches(&self) -> bool {
        let slack = ALLOCATION_SLACK_BYTES.max((self.planned as f64 * ALLOCATION_SLACK_FRACTION) as u64);
        self.allocated >= self.planned && self.allocated - self.planned <= slack
    }

    /// The warning to print when they differ.
    pub fn warning(&self) -> Option<String> {
        (!self.matches()).then(|| {
            format!(
                "warning: the frame plan counts {} bytes but the pipeline allocated {}",
                self.planned, self.allocated
            )
        })
    }
}

/// The last frame's G-buffer read back to the host: the layers that had coverage, and the
/// coverage of every recorded layer (the empty probe included).
pub struct Peeled {
    /// The visible size: the layers are cropped to it (the guard band is not written out).
    pub width: u32,
    pub height: u32,
    /// The border the G-buffer had beyond the frame on each side.
    pub guard_px: u32,
    pub has_normals: bool,
    /// Covered texels per layer over the whole G-buffer, guard band included.
    pub coverage_px: Vec<u64>,
    pub layers: Vec<LayerData>,
}

impl Peeled {
    /// Reads the layers of `view` that `coverage_px` counts as covered, cropped to the
    /// visible frame.
    pub fn read(gpu: &Gpu, view: &GBufferView<'_>, coverage_px: &[u64]) -> Result<Self, RenderError> {
        let used = coverage_px.iter().take_while(|&&c| c > 0).count() as u32;
        let (width, height) = view.image_size();
        let layers = (0..used.min(view.layers.len() as u32))
            .map(|k| view.read_layer(gpu, k).map(|l| crop(&l, view, (width, height))))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            width,
            height,
            guard_px: view.guard_px,
            has_normals: view.has_normals(),
            coverage_px: coverage_px.to_vec(),
            layers,
        })
    }

    /// Texels of the G-buffer the coverage counts are out of (guard band included).
    pub fn gbuffer_px(&self) -> u64 {
        let g = u64::from(2 * self.guard_px);
        (u64::from(self.width) + g) * (u64::from(self.height) + g)
    }

    /// Layers with coverage.
    pub fn layers_used(&self) -> u32 {
        self.layers.len() as u32
    }
}

/// The visible `size` of a layer read from `view` (which has a guard band around it).
fn crop(layer: &LayerData, view: &GBufferView<'_>, size: (u32, u32)) -> LayerData {
    let (g, stride) = (view.guard_px as usize, view.width as usize);
    let (w, h) = (size.0 as usize, size.1 as usize);
    fn rows<T: Copy>(v: &[T], g: usize, stride: usize, (w, h): (usize, usize)) -> Vec<T> {
        (0..h)
            .flat_map(|y| v[(y + g) * stride + g..][..w].iter().copied())
            .collect()
    }
    LayerData {
        depth: rows(&layer.depth, g, stride, (w, h)),
        normal: rows(&layer.normal, g, stride, (w, h)),
        front_facing: rows(&layer.front_facing, g, stride, (w, h)),
    }
}

/// A frame of the crate's mesh seen by `camera`, with stage timings into `timer`.
pub fn mesh_frame<'a>(
    camera: &'a Camera,
    mesh: &'a GpuMesh,
    draws: &'a [layered_ao::peel::MeshDraw],
    timer: &'a GpuTimer,
) -> FrameInputs<'a> {
    FrameInputs {
        timer: Some((timer, layered_ao::pipeline::Timing::Stages)),
        ..FrameInputs::new(camera, Source::Geometry(mesh.geometry(draws)))
    }
}

/// The stage times of the frame the timer holds, milliseconds: (gbuffer, ao, temporal).
pub fn stage_times(timer: &GpuTimer) -> Result<(f64, f64, Option<f64>), RenderError> {
    let times = timer.read()?;
    let get = |name: &str| times.iter().find(|t| t.name == name).map(|t| t.ms);
    Ok((
        get("gbuffer").unwrap_or(0.0),
        get("ao").unwrap_or(0.0),
        get("temporal"),
    ))
}

/// What the GPU part of a run produced, single frame or sequence.
struct Rendered {
    /// The last frame's G-buffer and camera.
    gbuffer: Peeled,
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
    /// Bent normals and SSDO where `--outputs` asked for them (single frames only).
    directional: Option<directional::GpuDirectional>,
}

fn run(options: &Options) -> Result<(), RenderError> {
    refuse_unavailable(options)?;
    let aspect = options.width_px as f32 / options.height_px as f32;
    let setup = setup::load(&options.scene, &options.camera, aspect)?;
    let config = ao_config(options, &setup)?;
    let desc = pipeline_desc(options, &config);
    // Before anything is allocated, with nothing known about the scene yet.
    let first_plan = AoPipeline::plan_for(&desc)?;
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
    let provenance = Provenance::new(&gpu);
    let mut rendered = if options.ao.frames > 1 {
        let s = sequence::render(&gpu, &setup, options, &desc)?;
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
            directional: None,
        }
    } else {
        render_timed(&gpu, &setup, &desc)?
    };
    let check = rendered.check;
    if let Some(text) = check.warning() {
        warn(&text);
    }
    let g = &rendered.gbuffer;
    let mut files_written = output::write_layers(g, dir)?.files_written;
    files_written += output::write_ao(dir, g.width, g.height, &rendered.ao)?.files_written;
    output::remove_stale_files(dir, &directional::FILES)?;
    if let Some(d) = &rendered.directional {
        files_written += directional::write(d, dir)?;
    }
    if options.print_plan {
        say(&output::plan_text(
            options,
            &first_plan,
            &rendered.next_plan,
            g,
            check,
        ));
    }
    let plan = records::PlanFile::new(
        &setup,
        options,
        &config,
        (&first_plan, &rendered.next_plan),
        g,
        check,
    );
    write_json(&dir.join("plan.json"), &plan)?;
    let layers_used = g.layers_used();
    let coverage_px = g.coverage_px.clone();
    let guard_band_px = g.guard_px;
    drop(rendered.gbuffer);
    drop(gpu);
    let validation_messages = monitor.as_ref().map(|m| m.counts().total());

    // The CPU ground truth runs after the GPU context is gone: it needs none, and the device
    // is not held through a computation that can take minutes.
    let radius = config.settings.radius;
    // First, so that the k_A reference of the same rays, which it stores, is a cache hit.
    output::remove_stale_files(dir, &directional::REFERENCE_FILES)?;
    let directional_truth = match &rendered.directional {
        Some(d) => directional::reference(&setup, options, radius, &rendered.camera, &rendered.ao, d)?,
        None => None,
    };
    if directional_truth.is_some() {
        files_written += directional::REFERENCE_FILES.len();
    }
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
        output::remove_stale_files(dir, &[records::FRAMES_CSV])?;
    } else {
        let rows = rendered.frames.iter().map(records::FrameRecord::of);
        write_csv(&dir.join(records::FRAMES_CSV), rows)?;
        files_written += 1;
    }
    let measured = Measured {
        provenance,
        gbuffer_ms: rendered.gbuffer_ms,
        ao_ms: rendered.ao_ms,
        temporal_ms: rendered.temporal_ms,
        timing: rendered.timing,
        layers_used,
        guard_band_px,
        coverage_px,
        validation_messages,
    };
    let metrics = records::MetricsFile::new(&records::Run {
        setup: &setup,
        options,
        config: &config,
        measured: &measured,
        reference: reference.as_ref(),
        frames: &rendered.frames,
        directional: directional_truth.as_ref(),
    });
    write_json(&dir.join("metrics.json"), &metrics)?;
    files_written += 2;
    say(&output::summary(
        &setup,
        options,
        &config,
        &measured,
        reference.as_ref(),
        &rendered.frames,
    ));
    if let Some(d) = &directional_truth {
        say(&directional_text(d));
    }
    say(&format!("wrote {files_written} files to {}\n", dir.display()));
    match (validation_messages, &monitor) {
        (Some(count), Some(m)) if count > 0 => Err(RenderError::Validation {
            count,
            messages: m.messages(),
        }),
        _ => Ok(()),
    }
}

/// One frame, no temporal filter: [`WARMUP_FRAMES`] frames, then [`TIMED_FRAMES`] timed ones
/// (the layer count settles after the first, from its coverage), each a submission of its own
/// with the peel and the AO in timing regions of their own; the times are the medians.
fn render_timed(gpu: &Gpu, setup: &Setup, desc: &PipelineDesc) -> Result<Rendered, RenderError> {
    let mut pipeline = AoPipeline::new(gpu, desc)?;
    let mesh = GpuMesh::upload(gpu, &setup.flat)?;
    let draws = [mesh.draw()];
    let camera = &setup.camera;
    let timer = GpuTimer::new(gpu, 4)?;
    let (mut gbuffer_ms, mut ao_ms) = (Vec::new(), Vec::new());
    for frame in 0..WARMUP_FRAMES + TIMED_FRAMES {
        timer.reset();
        pipeline.render(&mesh_frame(camera, &mesh, &draws, &timer))?;
        let (g, a, _) = stage_times(&timer)?;
        if frame >= WARMUP_FRAMES {
            gbuffer_ms.push(g);
            ao_ms.push(a);
        }
    }
    let values = gpu.read_image_f32(pipeline.ao_image(), 0)?;
    let directional = directional::GpuDirectional::read(gpu, &pipeline, camera)?;
    let coverage = pipeline.coverage_px().unwrap_or_default().to_vec();
    let gbuffer = Peeled::read(gpu, &pipeline.gbuffer(), &coverage)?;
    let next_plan = pipeline.plan();
    let check = BytesCheck {
        planned: next_plan.total_bytes(),
        allocated: pipeline.bytes(),
    };
    Ok(Rendered {
        gbuffer,
        camera: *camera,
        ao: values,
        gbuffer_ms: median(&gbuffer_ms),
        ao_ms: median(&ao_ms),
        temporal_ms: None,
        timing: Timing::Median {
            frames_timed: TIMED_FRAMES,
            warmup_frames: WARMUP_FRAMES,
        },
        next_plan,
        check,
        frames: Vec::new(),
        directional,
    })
}

/// The summary lines of the directional errors.
fn directional_text(d: &directional::DirectionalSummary) -> String {
    let mut text = format!(
        "directional reference: {} rays per pixel, cache {}\n",
        d.rays_per_pixel, d.cache
    );
    if let Some((mean, p95, pixels)) = d.bent_normal {
        text += &format!(
            "bent normal: mean {mean:.2} deg, p95 {p95:.2} deg over {pixels} px (reference stderr {:.2} deg)\n",
            d.mean_bent_normal_stderr_deg
        );
    }
    if let Some((rmse, psnr, rmse_baseline, psnr_baseline)) = d.ssdo {
        text += &format!(
            "ssdo: rmse {rmse:.4} (psnr {psnr:.1} dB), AO-only baseline rmse {rmse_baseline:.4} ({psnr_baseline:.1} dB), ratio {:.3} (reference stderr {:.4})\n",
            rmse / rmse_baseline,
            d.mean_ssdo_stderr
        );
    }
    text
}
