//! Renders one configuration of DESIGN.md §8: loads a scene, peels it into a multi-layer
//! G-buffer on the GPU, computes ambient occlusion from it at full or dual resolution, and with
//! `--reference N` ray-traces the ground truth on the CPU and reports the error against it.
//! Writes the AO image, the depth layers, the frame plan and the metrics.
//!
//! `cargo run --release --example render -- [flags]` (`--help` lists them).
//!
//! - Timing (DESIGN §10): the peel and the AO work are measured separately, each as the median
//!   GPU time of [`TIMED_FRAMES`] runs after [`WARMUP_FRAMES`] warm-up runs
//!   (`layered_ao::timing::measure`); `timings_ms.total` is their sum.
//! - Radius: `--radius R`, else a built-in scene's own radius, else (a glTF file)
//!   [`setup::FILE_RADIUS_FRACTION_OF_DIAGONAL`] = 5% of the bounding-box diagonal.
//! - Normals are peeled only for methods that use them, so Crytek SSAO (`--method ssao`) runs
//!   without normal buffers; `plan.json` lists that under `left_out`.
//! - The ground truth needs the crate's `reference` feature (on by default) and is cached in
//!   `--cache DIR` (default `out/cache`, shared with the benchmark).
//! - Exit status: 0 success, 1 failure while rendering (validation messages included), 2 bad
//!   command line, 3 not implemented yet (`--frames` other than 1: this example does not run
//!   temporal filtering yet).

mod cli;
mod error;
mod json;
mod output;
mod setup;

use cli::{Command, Options, Resolution};
use error::RenderError;
use layered_ao::ao::{AoError, AoOutput, AoPass, AoSettings};
use layered_ao::dual::{DualPass, DualSettings};
use layered_ao::peel::{DepthPeeler, GpuMesh, LayeredGBuffer, PeelSettings};
use layered_ao::timing::{measure, TIMED_FRAMES, WARMUP_FRAMES};
use layered_ao::vk::{Gpu, GpuOptions};
use output::ReferenceSummary;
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
    pub resolution: Resolution,
    /// Used only with [`Resolution::Dual`]; the library's defaults, whose combination rule was
    /// chosen by measured error (see `layered_ao::dual::Combine`).
    pub dual: DualSettings,
    pub radius_source: RadiusSource,
}

/// Everything measured by one run, for the plan and metrics files.
pub struct Measured {
    pub device: String,
    /// Median GPU time of the whole peel over [`TIMED_FRAMES`] frames, milliseconds.
    pub gbuffer_ms: f64,
    /// Median GPU time of the AO work (kernel, or dual's downsample + both terms + upsample),
    /// milliseconds.
    pub ao_ms: f64,
    pub frames_timed: usize,
    pub warmup_frames: usize,
    pub layers_used: u32,
    /// Covered pixels per peeled layer, the empty probe included.
    pub coverage_px: Vec<u64>,
    /// `None` when the run was not validated.
    pub validation_messages: Option<u64>,
}

/// Refuses what this build cannot run, before any work is done.
fn refuse_not_implemented(options: &Options) -> Result<(), RenderError> {
    if options.ao.frames != 1 {
        return Err(RenderError::NotImplemented {
            flag: "--frames",
            value: options.ao.frames.to_string(),
            missing: "render does not run temporal filtering yet; only --frames 1 (a single \
                      frame, no history) is accepted",
        });
    }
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
        resolution: options.ao.resolution,
        dual: DualSettings::default(),
        radius_source,
    })
}

fn run(options: &Options) -> Result<(), RenderError> {
    refuse_not_implemented(options)?;
    let aspect = options.width_px as f32 / options.height_px as f32;
    let setup = setup::load(&options.scene, &options.camera, aspect)?;
    let config = ao_config(options, &setup)?;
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
    let frame = render_timed(&gpu, &setup, options, &config)?;
    let (w, h) = (frame.gbuffer.width, frame.gbuffer.height);
    let mut files_written = output::write_layers(&gpu, &frame.gbuffer, dir)?.files_written;
    files_written += output::write_ao(dir, w, h, &frame.ao)?.files_written;
    if options.print_plan {
        say(&output::plan_text(&setup, options, &config, &frame.gbuffer));
    }
    let plan = output::plan_json(&setup, options, &config, &frame.gbuffer);
    output::write_text(&dir.join("plan.json"), &plan.to_pretty())?;
    let layers_used = frame.gbuffer.layers_used();
    let coverage_px = frame.gbuffer.coverage_px.clone();
    drop(frame.gbuffer);
    drop(gpu);
    let validation_messages = monitor.as_ref().map(|m| m.counts().total());

    // The CPU ground truth runs after the GPU context is gone: it needs none, and the device
    // is not held through a computation that can take minutes.
    let reference = ground_truth(&setup, options, &config, &frame.ao)?;
    match &reference {
        Some(_) => files_written += output::REFERENCE_FILES.len(),
        None => output::remove_stale_files(dir, &output::REFERENCE_FILES)?,
    }
    let measured = Measured {
        device,
        gbuffer_ms: frame.gbuffer_ms,
        ao_ms: frame.ao_ms,
        frames_timed: TIMED_FRAMES,
        warmup_frames: WARMUP_FRAMES,
        layers_used,
        coverage_px,
        validation_messages,
    };
    let metrics = output::metrics_json(&setup, options, &config, &measured, reference.as_ref());
    output::write_text(&dir.join("metrics.json"), &metrics.to_pretty())?;
    files_written += 2;
    say(&summary(&setup, options, &config, &measured, reference.as_ref()));
    say(&format!("wrote {files_written} files to {}\n", dir.display()));
    match (validation_messages, &monitor) {
        (Some(count), Some(m)) if count > 0 => Err(RenderError::Validation {
            count,
            messages: m.messages(),
        }),
        _ => Ok(()),
    }
}

/// The last timed frame: its G-buffer and AO (read back, row 0 at the top), with the median
/// times of both parts.
struct Frame {
    gbuffer: LayeredGBuffer,
    gbuffer_ms: f64,
    ao: Vec<f32>,
    ao_ms: f64,
}

/// Peels and runs the AO, each warmed up and timed on its own, so that the AO median is not
/// mixed with peel time. The AO of every timed run reads the same (last) G-buffer.
fn render_timed(
    gpu: &Gpu,
    setup: &Setup,
    options: &Options,
    config: &AoConfig,
) -> Result<Frame, RenderError> {
    let peel_settings = PeelSettings {
        max_layers: options.layers,
        min_separation: options.min_separation,
        // A method without normals gets a G-buffer without them: the peel is cheaper, and that
        // saving belongs to the method.
        normals: config.settings.method.uses_normals(),
    };
    let peeler = DepthPeeler::new(gpu)?;
    let mesh = GpuMesh::upload(gpu, &setup.flat)?;
    let (gbuffer, gbuffer_ms) = measure(WARMUP_FRAMES, TIMED_FRAMES, || {
        let g = peeler.peel(
            gpu,
            &mesh,
            &setup.camera,
            options.width_px,
            options.height_px,
            &peel_settings,
        )?;
        let ms = g.gbuffer_ms;
        Ok::<_, RenderError>((g, ms))
    })?;
    let pass = AoPass::new(gpu)?;
    let camera = &setup.camera;
    let (ao, ao_ms) = match config.resolution {
        Resolution::Full => measure(WARMUP_FRAMES, TIMED_FRAMES, || {
            with_time(pass.run(gpu, &gbuffer, camera, &config.settings))
        })?,
        Resolution::Dual => {
            let dual = DualPass::new(gpu)?;
            measure(WARMUP_FRAMES, TIMED_FRAMES, || {
                with_time(dual.run(gpu, &pass, &gbuffer, camera, &config.settings, &config.dual))
            })?
        }
    };
    let values = gpu.read_image_f32(&ao.image, 0)?;
    Ok(Frame {
        gbuffer,
        gbuffer_ms,
        ao: values,
        ao_ms,
    })
}

/// An AO result with its GPU time beside it, the shape `measure` takes.
fn with_time(out: Result<AoOutput, AoError>) -> Result<(AoOutput, f64), AoError> {
    out.map(|o| {
        let ms = o.ao_ms;
        (o, ms)
    })
}

/// The ground truth for `--reference N` (cached), the error of `ao` against it, and
/// `reference.exr` / `error.png`; `None` for `--reference 0`.
#[cfg(feature = "reference")]
fn ground_truth(
    setup: &Setup,
    options: &Options,
    config: &AoConfig,
    ao: &[f32],
) -> Result<Option<ReferenceSummary>, RenderError> {
    use layered_ao::raycast::RayCaster;
    use layered_ao::reference::{
        compute_reference, error_heatmap_rgba8, error_metrics, noise_floor_warning, CacheKey, CacheOutcome,
        ReferenceCache, ReferenceSettings, DEFAULT_HEATMAP_SCALE,
    };
    let rays_per_pixel = options.ao.reference_rays;
    if rays_per_pixel == 0 {
        return Ok(None);
    }
    let (w, h) = (options.width_px, options.height_px);
    // The reference integrates over the same radius the kernel used.
    let settings = ReferenceSettings::new(config.settings.radius, rays_per_pixel);
    let cache = ReferenceCache::new(&options.ao.cache_dir);
    let key = CacheKey::new(&setup.flat, &setup.camera, w, h, &settings);
    let (reference, outcome) = cache.get_or_compute(&key, || {
        warn(&format!(
            "ray-tracing the reference: {w} x {h} px, {rays_per_pixel} rays per pixel, radius {}",
            settings.radius
        ));
        let caster = RayCaster::new(&setup.flat);
        compute_reference(&setup.flat, &caster, &setup.camera, w, h, &settings)
    })?;
    let store_error = match &outcome {
        CacheOutcome::Hit => None,
        CacheOutcome::Miss { store_error } => store_error.as_ref(),
        CacheOutcome::Recomputed { reason, store_error } => {
            warn(&format!(
                "reference cache entry {} was not used ({reason}); recomputed it",
                cache.path_for(&key).display()
            ));
            store_error.as_ref()
        }
    };
    if let Some(e) = store_error {
        // The image is still good; only the next run pays for it again.
        warn(&e.to_string());
    }
    let cache_note = match &outcome {
        CacheOutcome::Hit => "hit".to_string(),
        CacheOutcome::Miss { .. } => "computed".to_string(),
        CacheOutcome::Recomputed { reason, .. } => format!("recomputed ({reason})"),
    };
    let m = error_metrics(ao, &reference)?;
    let noise_warning = noise_floor_warning(m.rmse, f64::from(reference.mean_stderr));
    if let Some(text) = &noise_warning {
        warn(&format!("warning: {text}"));
    }
    let heatmap = error_heatmap_rgba8(ao, &reference, DEFAULT_HEATMAP_SCALE)?;
    output::write_reference(&options.out_dir, w, h, &reference.ao, &heatmap)?;
    Ok(Some(ReferenceSummary {
        rays_per_pixel,
        mean_stderr: reference.mean_stderr,
        rays_per_second: reference.rays_per_second,
        seconds: reference.seconds,
        cache: cache_note,
        rmse: m.rmse,
        mae: m.mae,
        bias: m.bias,
        psnr: m.psnr,
        p95: m.p95,
        edge_rmse: m.edge_rmse,
        pixels: m.pixels,
        edge_pixels: m.edge_pixels,
        heatmap_scale: DEFAULT_HEATMAP_SCALE,
        noise_floor_warning: noise_warning,
    }))
}

/// Without the `reference` feature there is no ground truth; `--reference N > 0` was refused
/// by [`refuse_not_implemented`] before any work.
#[cfg(not(feature = "reference"))]
fn ground_truth(
    _setup: &Setup,
    _options: &Options,
    _config: &AoConfig,
    _ao: &[f32],
) -> Result<Option<ReferenceSummary>, RenderError> {
    Ok(None)
}

/// The lines printed after a run.
fn summary(
    setup: &Setup,
    options: &Options,
    config: &AoConfig,
    m: &Measured,
    reference: Option<&ReferenceSummary>,
) -> String {
    let s = &config.settings;
    let mut text = format!(
        "{}: {} x {}, {} {} {}, radius {} ({}), {} of {} layers\n\
         G-buffer {:.3} ms + AO {:.3} ms = {:.3} ms (medians of {} after {} warm-up on {})\n",
        setup.scene_name,
        options.width_px,
        options.height_px,
        s.method.name(),
        s.preset.name(),
        config.resolution.name(),
        s.radius,
        config.radius_source.name(),
        m.layers_used,
        options.layers,
        m.gbuffer_ms,
        m.ao_ms,
        m.gbuffer_ms + m.ao_ms,
        m.frames_timed,
        m.warmup_frames,
        m.device
    );
    if let Some(r) = reference {
        let edge = r.edge_rmse.map_or("n/a".to_string(), |e| format!("{e:.4}"));
        text.push_str(&format!(
            "reference {} rays/px ({}), mean standard error {:.4}; RMSE {:.4}, MAE {:.4}, \
             bias {:+.4}, PSNR {:.1} dB, p95 {:.4}, edge RMSE {edge}\n",
            r.rays_per_pixel, r.cache, r.mean_stderr, r.rmse, r.mae, r.bias, r.psnr, r.p95
        ));
    }
    text
}
