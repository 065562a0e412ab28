//! Dual resolution against full resolution: GPU time (G-buffer excluded and included) and
//! RMSE against the reference, per scene, measured as ratios in one run.
//!
//! ```sh
//! cargo run --release --example dualcost -- --width 640 --height 480 --method hbao \
//!     --preset high --layers 4 --reference 128 --scenes cornell,halo,spheres,thin
//! ```
//!
//! Each timed frame peels the scene (a pipeline with the peel input) and runs full resolution
//! and dual resolution back to back on its layers (two pipelines with `InputDesc::Layers`), so
//! the machine's load drifts equally over both; times are medians of the timed frames after the
//! warm-up (`layered_ao::timing`), from the pipelines' timing regions. `--stages` adds a dual
//! frame per timed frame with every pass in a region of its own (`Timing::Passes`; slightly
//! above the chain's time: each region ends in a barrier).
//! `--small DxS` and `--large DxS` override the directions x steps of the small-radius
//! (full-resolution) and large-radius (half-resolution) terms, `--combine min|product`
//! the combination rule, `--frames N` the timed frames (`--help` lists every flag).
//! References are cached under `--cache DIR`, shared with render and bench.

#[path = "common/mod.rs"]
mod common;

use clap::Parser;
use common::values;
use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::dual::{Combine, DualSettings};
use layered_ao::peel::{GBufferView, GpuMesh};
use layered_ao::pipeline::{AoPipeline, FrameInputs, InputDesc, PipelineDesc, Resolution, Source, Timing};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{compute_reference, error_metrics, CacheKey, ReferenceCache, ReferenceSettings};
use layered_ao::scene::builtin::builtin;
use layered_ao::timing::{median, WARMUP_FRAMES};
use layered_ao::vk::{DeviceChoice, Gpu, GpuOptions, GpuTimer};
use std::path::PathBuf;
use std::process::ExitCode;

type Error = Box<dyn std::error::Error>;

/// Dual resolution's combination rule (`--combine`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum CombineName {
    /// The darker of the two terms.
    Min,
    /// Their product: independent visibility factors.
    Product,
}

/// Dual resolution against full resolution: GPU time and RMSE ratios per scene, in one run.
#[derive(Debug, Parser)]
#[command(name = "dualcost", version)]
struct Options {
    /// Image width in pixels (640 x 480: at smaller sizes the downsample and upsample weigh as
    /// much as the half-resolution work they save)
    #[arg(long, value_name = "W", default_value_t = 640, value_parser = values::side_px, allow_negative_numbers = true)]
    width: u32,
    /// Image height in pixels
    #[arg(long, value_name = "H", default_value_t = 480, value_parser = values::side_px, allow_negative_numbers = true)]
    height: u32,
    /// AO method
    #[arg(long, default_value = "hbao", value_parser = values::method())]
    method: AoMethod,
    /// Quality preset
    #[arg(long, default_value = "high", value_parser = values::preset())]
    preset: Preset,
    /// Layers requested
    #[arg(long, value_name = "K", default_value_t = 4, value_parser = values::layers, allow_negative_numbers = true)]
    layers: u32,
    /// Rays per pixel of the reference; 0 = no RMSE (the reference costs CPU minutes)
    #[arg(long, value_name = "N", default_value_t = 0, allow_negative_numbers = true)]
    reference: u32,
    /// Built-in scenes, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "cornell,halo", value_parser = values::builtin_scene)]
    scenes: Vec<String>,
    /// Timed frames per scene (the median is reported)
    #[arg(long, value_name = "N", default_value_t = layered_ao::timing::TIMED_FRAMES as u32, value_parser = values::count, allow_negative_numbers = true)]
    frames: u32,
    /// Also time every dual pass on its own (`Timing::Passes`)
    #[arg(long)]
    stages: bool,
    /// Directions x steps of the small-radius (full-resolution) term [default: the crate's]
    #[arg(long, value_name = "DxS", value_parser = values::samples)]
    small: Option<(u32, u32)>,
    /// Directions x steps of the large-radius (half-resolution) term [default: the crate's]
    #[arg(long, value_name = "DxS", value_parser = values::samples)]
    large: Option<(u32, u32)>,
    /// How the two terms combine [default: the crate's, chosen by measured error]
    #[arg(long, value_enum)]
    combine: Option<CombineName>,
    /// Reference cache directory (shared with render and bench)
    #[arg(long, value_name = "DIR", default_value = "out/cache", value_parser = values::path)]
    cache: PathBuf,
    /// A device name substring or index [default: the best device]
    #[arg(long, value_name = "NAME|INDEX")]
    device: Option<String>,
    /// Khronos validation with synchronization validation (also LAYERED_AO_VALIDATION=1); any
    /// message fails the run
    #[arg(long)]
    validation: bool,
}

impl Options {
    /// The dual-resolution settings the flags ask for.
    fn dual(&self) -> DualSettings {
        let mut d = DualSettings::default();
        if let Some((directions, steps)) = self.small {
            (d.small_directions, d.small_steps) = (Some(directions), Some(steps));
        }
        if let Some((directions, steps)) = self.large {
            (d.large_directions, d.large_steps) = (Some(directions), Some(steps));
        }
        match self.combine {
            Some(CombineName::Min) => d.combine = Combine::Min,
            Some(CombineName::Product) => d.combine = Combine::Product,
            None => {}
        }
        d
    }
}

fn main() -> ExitCode {
    let options = match Options::try_parse() {
        Ok(o) => o,
        Err(e) => return common::usage_exit(e),
    };
    match run(&options) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dualcost: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The geometric mean, to three decimals; "-" without values (no RMSE without a reference).
fn geometric_mean(values: &[f64]) -> String {
    match values.len() {
        0 => "-".into(),
        n => format!(
            "{:.3}",
            (values.iter().map(|v| v.ln()).sum::<f64>() / n as f64).exp()
        ),
    }
}

fn run(o: &Options) -> Result<(), Error> {
    let gpu = Gpu::new(&GpuOptions {
        validation: o.validation,
        device: o
            .device
            .as_deref()
            .map_or(DeviceChoice::Auto, DeviceChoice::parse),
    })?;
    let monitor = gpu.validation();
    let dual_settings = o.dual();
    let cache = ReferenceCache::new(&o.cache);
    let (w, h) = (o.width, o.height);
    let base = AoSettings::new(o.method, o.preset, 1.0);
    let (small, large) = (
        dual_settings.small_settings(&base),
        dual_settings.large_settings(&base),
    );
    println!(
        "{} {} K={} {w}x{h} on {}; large term {}x{}, small term {}x{}, combine {:?}; {} timed frames",
        o.method.name(),
        o.preset.name(),
        o.layers,
        gpu.device_name(),
        large.directions,
        large.steps,
        small.directions,
        small.steps,
        dual_settings.combine,
        o.frames
    );
    let mut ratios: Vec<[f64; 3]> = Vec::new();
    for name in &o.scenes {
        let scene = builtin(name).ok_or_else(|| format!("unknown scene {name}"))?;
        let flat = scene.scene.flatten();
        let mesh = GpuMesh::upload(&gpu, &flat)?;
        let draws = [mesh.draw()];
        let settings = AoSettings::new(o.method, o.preset, scene.radius);
        // The peel's own pipeline runs full resolution; its AO is the full-resolution result.
        let mut peel = AoPipeline::new(&gpu, &PipelineDesc::for_mesh(w, h, settings, o.layers))?;
        let peel_frame = |timer| FrameInputs {
            timer: Some((timer, Timing::Stages)),
            ..FrameInputs::new(&scene.camera, Source::Geometry(mesh.geometry(&draws)))
        };
        let timer = GpuTimer::new(&gpu, 8)?;
        // One frame settles the layer count on the scene's (plus the empty probe).
        peel.render(&peel_frame(&timer))?;
        let layers_desc = |resolution, view: &GBufferView<'_>| PipelineDesc {
            input: InputDesc::Layers {
                max_layers: o.layers,
                normals: view.has_normals(),
            },
            resolution,
            ..PipelineDesc::for_mesh(w, h, settings, o.layers)
        };
        let (mut g_ms, mut full_ms, mut dual_ms) = (Vec::new(), Vec::new(), Vec::new());
        let mut stage_ms: Vec<[f64; 4]> = Vec::new();
        let (mut full, mut dual): (Option<AoPipeline>, Option<AoPipeline>) = (None, None);
        for frame in 0..WARMUP_FRAMES + o.frames as usize {
            timer.reset();
            peel.render(&peel_frame(&timer))?;
            let gbuffer_ms = region_ms(&timer, "gbuffer")?;
            // Full and dual resolution back to back on this frame's G-buffer.
            let view = peel.gbuffer();
            let full = match &mut full {
                Some(p) => p,
                None => full.insert(AoPipeline::new(&gpu, &layers_desc(Resolution::Full, &view))?),
            };
            let dual = match &mut dual {
                Some(p) => p,
                None => dual.insert(AoPipeline::new(
                    &gpu,
                    &layers_desc(Resolution::Dual(dual_settings), &view),
                )?),
            };
            let layers = |timing| FrameInputs {
                timer: Some((&timer, timing)),
                ..FrameInputs::new(&scene.camera, Source::Layers(&view))
            };
            timer.reset();
            full.render(&layers(Timing::Stages))?;
            let f = region_ms(&timer, "ao")?;
            timer.reset();
            dual.render(&layers(Timing::Stages))?;
            let d = region_ms(&timer, "ao")?;
            if frame >= WARMUP_FRAMES {
                g_ms.push(gbuffer_ms);
                full_ms.push(f);
                dual_ms.push(d);
                if o.stages {
                    // Every pass in a region of its own (each region ends in a barrier).
                    timer.reset();
                    dual.render(&layers(Timing::Passes))?;
                    let mut s = [0.0; 4];
                    for (slot, pass) in s.iter_mut().zip(DUAL_PASSES) {
                        *slot = region_ms(&timer, pass)?;
                    }
                    stage_ms.push(s);
                }
            }
        }
        let (Some(full), Some(dual)) = (full, dual) else {
            return Err("no frame ran".into());
        };
        let layers_used = peel
            .coverage_px()
            .unwrap_or_default()
            .iter()
            .take_while(|&&c| c > 0)
            .count();
        let (gm, fm, dm) = (median(&g_ms), median(&full_ms), median(&dual_ms));
        let mut line = format!(
            "{name}: layers {layers_used}, gbuffer {gm:.2} ms, AO full {fm:.2} ms, dual {dm:.2} ms; \
             dual/full excl. G-buffer {:.3}, incl. {:.3}",
            dm / fm,
            (gm + dm) / (gm + fm)
        );
        if o.stages {
            let at = |k: usize| median(&stage_ms.iter().map(|s| s[k]).collect::<Vec<_>>());
            line += &format!(
                " | stages: downsample {:.2}, large {:.2}, small {:.2}, upsample {:.2} ms",
                at(0),
                at(1),
                at(2),
                at(3)
            );
        }
        let mut rmse_ratio = f64::NAN;
        if o.reference > 0 {
            let rs = ReferenceSettings::new(scene.radius, o.reference);
            let key = CacheKey::new(&flat, &scene.camera, w, h, &rs);
            let (r, _) = cache.get_or_compute(&key, || {
                compute_reference(&flat, &RayCaster::new(&flat), &scene.camera, w, h, &rs)
            })?;
            let full_err = error_metrics(&gpu.read_image_f32(full.ao_image(), 0)?, &r)?;
            let dual_err = error_metrics(&gpu.read_image_f32(dual.ao_image(), 0)?, &r)?;
            rmse_ratio = dual_err.rmse / full_err.rmse;
            line += &format!(
                " | RMSE full {:.4}, dual {:.4}, dual/full {rmse_ratio:.3}; edge {:.4} / {:.4} \
                 (reference stderr {:.4})",
                full_err.rmse,
                dual_err.rmse,
                full_err.edge_rmse.unwrap_or(f64::NAN),
                dual_err.edge_rmse.unwrap_or(f64::NAN),
                r.mean_stderr
            );
        }
        println!("{line}");
        ratios.push([dm / fm, (gm + dm) / (gm + fm), rmse_ratio]);
    }
    let column = |k: usize| {
        ratios
            .iter()
            .map(|r| r[k])
            .filter(|v| v.is_finite())
            .collect::<Vec<_>>()
    };
    println!(
        "geometric mean over scenes: dual/full AO time {}, total time {}, RMSE {}",
        geometric_mean(&column(0)),
        geometric_mean(&column(1)),
        geometric_mean(&column(2))
    );
    drop(gpu);
    // Counted after the device is gone, so that objects it still held are reported too.
    if let Some(m) = monitor.filter(|m| m.counts().total() > 0) {
        return Err(format!("validation reported:\n{}", m.messages().join("\n")).into());
    }
    Ok(())
}

/// Dual resolution's passes, as the plan (and `Timing::Passes`) names them.
const DUAL_PASSES: [&str; 4] = [
    "downsample",
    "ao (large radius, half resolution)",
    "ao (small radius, full resolution)",
    "upsample",
];

/// The milliseconds of the region `name` of the frame `timer` holds.
fn region_ms(timer: &GpuTimer, name: &str) -> Result<f64, Error> {
    let regions = timer.read()?;
    let region = regions.iter().find(|r| r.name == name);
    Ok(region
        .ok_or_else(|| format!("the frame has no region {name:?}"))?
        .ms)
}
