//! The two layer generators side by side: G-buffer and whole-frame GPU time of the peel and of
//! the fragment generator, per scene and K, in one run, through `AoPipeline` frames.
//!
//! ```sh
//! cargo run --release --example generators -- --width 640 --height 480 --layers 1,4
//! cargo run --release --example generators -- --scenes nested --layers 8
//! ```
//!
//! For every scene and K, one pipeline per generator (peel, fragments) renders the scene's own
//! camera; the frames alternate between them, so the machine's load drifts equally over both.
//! The first frames settle the layer count and the fragment store (a fragment pipeline's first
//! frame peels and counts), then `--warmup` untimed and `--frames` timed frames; times are
//! medians of the timed frames, from the timestamp regions of each frame's stages
//! (`Timing::Stages`: "gbuffer", "ao"). Prints a table and writes `--csv`.

#[path = "common/mod.rs"]
mod common;

use clap::Parser;
use common::values;
use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::peel::{GpuMesh, LayerGenerator};
use layered_ao::pipeline::{AoPipeline, FrameInputs, InputDesc, PipelineDesc, Source, Timing};
use layered_ao::scene::builtin::builtin;
use layered_ao::timing::{median, TIMED_FRAMES, WARMUP_FRAMES};
use layered_ao::vk::{DeviceChoice, Gpu, GpuOptions, GpuTimer};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;

type Error = Box<dyn std::error::Error>;

/// Frames before the warm-up: the first peels every layer (and counts the fragments), the
/// second records the scene's layers (and, with fragments, stores them).
const SETTLE_FRAMES: usize = 2;

#[derive(Debug, Parser)]
#[command(
    name = "generators",
    version,
    about = "G-buffer and frame GPU time: peel against fragments"
)]
struct Options {
    /// Built-in scenes, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "cornell,halo,nested,thin,stairs,spheres,plane,grazing", value_parser = values::builtin_scene)]
    scenes: Vec<String>,
    /// Instead of --scenes, every tuning scene of the corpus, seen by its first (overview)
    /// camera: where a rule (the auto generator's) may be chosen
    #[arg(long)]
    tuning: bool,
    /// Layer counts K, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "1,4", value_parser = values::layers)]
    layers: Vec<u32>,
    /// Generators to time, comma-separated (peel is the reference of the ratios)
    #[arg(long, value_delimiter = ',', default_value = "peel,fragments", value_parser = values::generator())]
    generators: Vec<LayerGenerator>,
    /// Methods, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "gtao", value_parser = values::method())]
    methods: Vec<AoMethod>,
    #[arg(long, default_value = "high", value_parser = values::preset())]
    preset: Preset,
    /// Resolutions, comma-separated
    #[arg(long, value_enum, value_delimiter = ',', default_value = "full")]
    resolutions: Vec<values::ResolutionName>,
    #[arg(long, value_name = "W", default_value_t = 640, value_parser = values::side_px)]
    width: u32,
    #[arg(long, value_name = "H", default_value_t = 480, value_parser = values::side_px)]
    height: u32,
    /// Timed frames per configuration (the median is reported)
    #[arg(long, value_name = "N", default_value_t = TIMED_FRAMES as u32, value_parser = values::count)]
    frames: u32,
    /// Untimed frames after the settling ones
    #[arg(long, value_name = "N", default_value_t = WARMUP_FRAMES as u32)]
    warmup: u32,
    /// CSV of every row
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// A device name substring or index [default: the best device]
    #[arg(long, value_name = "NAME|INDEX")]
    device: Option<String>,
    /// Also print each G-buffer pass's median time (a second frame per timed frame, every pass
    /// in a timestamp region of its own: slightly above the stage's time, each region ends in a
    /// barrier)
    #[arg(long)]
    passes: bool,
    /// Vulkan validation (fails the run on any message)
    #[arg(long)]
    validation: bool,
}

/// One (scene, K, generator) measurement.
#[derive(Clone, Debug, Serialize)]
struct Row {
    device: String,
    scene: String,
    width: u32,
    height: u32,
    k: u32,
    method: &'static str,
    preset: &'static str,
    resolution: &'static str,
    generator: &'static str,
    /// What the last timed frame ran (fragments falls back to peel over its budget).
    generator_used: &'static str,
    layers_used: u32,
    /// Fragments per G-buffer pixel, as the fragment generator counted them (0 for the peel).
    fragments_per_px: f64,
    gbuffer_ms: f64,
    ao_ms: f64,
    frame_ms: f64,
    /// Bytes of the fragment generator's buffers in the last frame's plan.
    fragment_bytes: u64,
    frames_timed: usize,
}

fn main() -> ExitCode {
    let options = match Options::try_parse() {
        Ok(o) => o,
        Err(e) => return common::usage_exit(e),
    };
    match run(&options) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("generators: {e}");
            ExitCode::FAILURE
        }
    }
}

/// One pipeline of the comparison and its times.
struct Timed {
    pipeline: AoPipeline,
    gbuffer_ms: Vec<f64>,
    ao_ms: Vec<f64>,
    /// Per G-buffer pass (by plan name): its times.
    passes_ms: Vec<(String, Vec<f64>)>,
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
    let device = gpu.device_name().to_string();
    let timer = GpuTimer::new(&gpu, 4)?;
    // Room for every pass of a frame: the G-buffer's, the kernel's and its sub-passes.
    let pass_timer = GpuTimer::new(&gpu, 32)?;
    let mut rows = Vec::new();
    println!(
        "| scene | method | resolution | K | generator | used | layers | fragments/px | gbuffer ms | ao ms | frame ms | gbuffer / peel | fragment bytes |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for scene in scenes(o)? {
        let name = &scene.name;
        let mesh = GpuMesh::upload(&gpu, &scene.flat)?;
        let draws = [mesh.draw()];
        for (&method, &resolution, &k) in o
            .methods
            .iter()
            .flat_map(|m| o.resolutions.iter().map(move |r| (m, r)))
            .flat_map(|(m, r)| o.layers.iter().map(move |k| (m, r, k)))
        {
            let ao = AoSettings::new(method, o.preset, scene.radius);
            let mut timed = Vec::new();
            for &generator in &o.generators {
                let mut desc = PipelineDesc {
                    resolution: resolution.resolution(),
                    ..PipelineDesc::for_mesh(o.width, o.height, ao, k)
                };
                if let InputDesc::Peel { peel, .. } = &mut desc.input {
                    peel.generator = generator;
                }
                timed.push(Timed {
                    pipeline: AoPipeline::new(&gpu, &desc)?,
                    gbuffer_ms: Vec::new(),
                    ao_ms: Vec::new(),
                    passes_ms: Vec::new(),
                });
            }
            let total = SETTLE_FRAMES + o.warmup as usize + o.frames.max(1) as usize;
            for frame in 0..total {
                for t in &mut timed {
                    timer.reset();
                    let inputs = FrameInputs {
                        timer: Some((&timer, Timing::Stages)),
                        ..FrameInputs::new(&scene.camera, Source::Geometry(mesh.geometry(&draws)))
                    };
                    t.pipeline.render(&inputs)?;
                    if frame >= SETTLE_FRAMES + o.warmup as usize {
                        let regions = timer.read()?;
                        let stage =
                            |n: &str| regions.iter().filter(|r| r.name == n).map(|r| r.ms).sum::<f64>();
                        t.gbuffer_ms.push(stage("gbuffer"));
                        t.ao_ms.push(stage("ao"));
                        if o.passes {
                            pass_timer.reset();
                            let inputs = FrameInputs {
                                timer: Some((&pass_timer, Timing::Passes)),
                                ..FrameInputs::new(&scene.camera, Source::Geometry(mesh.geometry(&draws)))
                            };
                            t.pipeline.render(&inputs)?;
                            for r in pass_timer.read()? {
                                match t.passes_ms.iter_mut().find(|(n, _)| *n == r.name) {
                                    Some((_, v)) => v.push(r.ms),
                                    None => t.passes_ms.push((r.name.to_string(), vec![r.ms])),
                                }
                            }
                        }
                    }
                }
            }
            let peel_ms = timed
                .iter()
                .zip(&o.generators)
                .find(|(_, g)| **g == LayerGenerator::Peel)
                .map(|(t, _)| median(&t.gbuffer_ms));
            for (t, &generator) in timed.iter().zip(&o.generators) {
                let plan = t.pipeline.plan();
                let used = t.pipeline.generator().map_or(LayerGenerator::Peel, |g| g.used);
                let layers_used = t
                    .pipeline
                    .coverage_px()
                    .map_or(0, |c| c.iter().take_while(|&&n| n > 0).count() as u32);
                let (g_ms, a_ms) = (median(&t.gbuffer_ms), median(&t.ao_ms));
                let row = Row {
                    device: device.clone(),
                    scene: name.clone(),
                    width: o.width,
                    height: o.height,
                    k,
                    method: method.name(),
                    preset: o.preset.name(),
                    resolution: resolution.name(),
                    generator: generator.name(),
                    generator_used: used.name(),
                    layers_used,
                    fragments_per_px: t.pipeline.fragments_counted().map_or(0.0, |n| {
                        let (gw, gh) = t.pipeline.desc().gbuffer_size();
                        n as f64 / (gw as f64 * gh as f64)
                    }),
                    gbuffer_ms: g_ms,
                    ao_ms: a_ms,
                    frame_ms: median(
                        &t.gbuffer_ms
                            .iter()
                            .zip(&t.ao_ms)
                            .map(|(g, a)| g + a)
                            .collect::<Vec<_>>(),
                    ),
                    fragment_bytes: plan.fragment_bytes(),
                    frames_timed: t.gbuffer_ms.len(),
                };
                println!(
                    "| {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.3} | {:.3} | {:.3} | {} | {} |",
                    row.scene,
                    row.method,
                    row.resolution,
                    k,
                    row.generator,
                    row.generator_used,
                    layers_used,
                    row.fragments_per_px,
                    g_ms,
                    a_ms,
                    row.frame_ms,
                    peel_ms.map_or("-".into(), |p| format!("{:.3}", g_ms / p)),
                    row.fragment_bytes
                );
                for (pass, ms) in &t.passes_ms {
                    println!("  {} {}: {pass} {:.3} ms", row.scene, row.generator, median(ms));
                }
                rows.push(row);
            }
        }
    }
    summary(&rows);
    if let Some(path) = &o.csv {
        common::files::write_csv(path, &rows)?;
    }
    if let Some(m) = monitor.filter(|m| m.counts().total() > 0) {
        return Err(format!("validation messages: {:?}", m.messages()).into());
    }
    Ok(())
}

/// A scene to time: its mesh, camera and AO radius.
struct Timable {
    name: String,
    flat: layered_ao::scene::FlatMesh,
    camera: layered_ao::camera::Camera,
    radius: f32,
}

fn scenes(o: &Options) -> Result<Vec<Timable>, Error> {
    if o.tuning {
        use layered_ao::scene::corpus::{self, Split};
        return Ok(corpus::specs()
            .iter()
            .filter(|s| s.split() == Split::Tuning)
            .map(|s| {
                let c = s.build();
                Timable {
                    name: c.name.to_string(),
                    flat: c.scene.flatten(),
                    camera: c.cameras[0].camera,
                    radius: c.radius_world,
                }
            })
            .collect());
    }
    o.scenes
        .iter()
        .map(|name| {
            let b = builtin(name).ok_or_else(|| format!("no built-in scene {name}"))?;
            Ok(Timable {
                name: name.clone(),
                flat: b.scene.flatten(),
                camera: b.camera,
                radius: b.radius,
            })
        })
        .collect()
}

fn geomean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = values.collect();
    (!v.is_empty()).then(|| (v.iter().map(|x| x.ln()).sum::<f64>() / v.len() as f64).exp())
}

/// Per method, resolution and K: the geometric mean over scenes of fragments' G-buffer time over
/// the peel's, and of each generator's whole frame at K over the peel's frame at K = 1.
fn summary(rows: &[Row]) {
    let same = |a: &Row, b: &Row| a.scene == b.scene && a.method == b.method && a.resolution == b.resolution;
    let mut groups: Vec<(&str, &str, u32)> = Vec::new();
    for r in rows {
        if !groups.contains(&(r.method, r.resolution, r.k)) {
            groups.push((r.method, r.resolution, r.k));
        }
    }
    for (method, resolution, k) in groups {
        let of = |g: &'static str| {
            rows.iter().filter(move |r| {
                r.method == method && r.resolution == resolution && r.k == k && r.generator == g
            })
        };
        let peel = |r: &Row, k: u32| {
            rows.iter()
                .find(|p| same(p, r) && p.k == k && p.generator == "peel")
        };
        let label = format!("{method} {resolution} K={k}");
        if let Some(x) =
            geomean(of("fragments").filter_map(|r| peel(r, k).map(|p| r.gbuffer_ms / p.gbuffer_ms)))
        {
            println!("{label}: fragments G-buffer / peel G-buffer, geometric mean over scenes: {x:.3}");
        }
        if k == 1 {
            continue;
        }
        for g in ["peel", "fragments"] {
            if let Some(x) = geomean(of(g).filter_map(|r| peel(r, 1).map(|one| r.frame_ms / one.frame_ms))) {
                println!("{label}: frame ({g}) / K=1 frame (peel), geometric mean over scenes: {x:.3}");
            }
        }
    }
}
