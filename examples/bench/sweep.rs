//! The sweep: for each scene, the reference (cached), then for each layer count the peel, then
//! for each method and preset the AO, its fetch floor and its error.

use crate::args::BenchArgs;
use layered_ao::ao::floor::FetchFloor;
use layered_ao::ao::{AoMethod, AoPass, AoSettings, AoTargets, Preset};
use layered_ao::dual::{DualPass, DualSettings, DualTargets};
use layered_ao::peel::{DepthPeeler, GpuMesh, LayeredGBuffer, PeelSettings, MAX_LAYERS};
use layered_ao::plan::{FramePlan, FrameRequest, Resolution, SceneFacts};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{
    compute_reference, error_metrics, CacheKey, CacheOutcome, ErrorMetrics, ReferenceCache, ReferenceImage,
    ReferenceSettings,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::timing::{measure, record_frames};
use layered_ao::vk::{Gpu, GpuOptions};
use std::error::Error;
use std::io::IsTerminal;

pub type BoxError = Box<dyn Error>;

/// One measured configuration.
#[derive(Clone, Debug)]
pub struct Row {
    pub scene: String,
    pub method: AoMethod,
    pub preset: Preset,
    pub layers_requested: u32,
    pub layers_used: u32,
    pub resolution: &'static str,
    pub width: u32,
    pub height: u32,
    pub directions: u32,
    pub steps: u32,
    pub gbuffer_ms: f64,
    pub ao_ms: f64,
    pub floor_ms: f64,
    pub memory_bytes: u64,
    pub metrics: ErrorMetrics,
}

impl Row {
    pub fn total_ms(&self) -> f64 {
        self.gbuffer_ms + self.ao_ms
    }
}

/// What a scene contributes to the report besides its rows.
pub struct SceneResult {
    pub name: String,
    pub reference: ReferenceImage,
    /// AO images kept for the contact sheet: (label, values).
    pub images: Vec<(String, Vec<f32>)>,
}

pub struct Results {
    pub device: String,
    pub rows: Vec<Row>,
    pub scenes: Vec<SceneResult>,
    pub reference_rays: u32,
    /// Validation messages when run validated (LAYERED_AO_VALIDATION=1), else None.
    pub validation_messages: Option<u64>,
}

pub fn run(args: &BenchArgs) -> Result<Results, BoxError> {
    let gpu = Gpu::new(&GpuOptions {
        validation: false,
        device: args.device.clone(),
    })?;
    let peeler = DepthPeeler::new(&gpu)?;
    let pass = AoPass::new(&gpu)?;
    let floor = FetchFloor::new(&gpu)?;
    let dual = DualPass::new(&gpu)?;
    let cache = ReferenceCache::new(&args.cache);
    let (w, h) = (args.width, args.height);
    let total = (args.scenes.len()
        * args.layers.len()
        * args.methods.len()
        * args.presets.len()
        * args.resolutions.len()) as u64;
    let progress = progress_bar(total);
    eprintln!(
        "bench: {} on {} configurations at {w}x{h}",
        gpu.device_name(),
        total
    );

    let mut rows = Vec::new();
    let mut scenes = Vec::new();
    for name in &args.scenes {
        let scene = builtin(name).ok_or_else(|| format!("unknown scene {name}"))?;
        let flat = scene.scene.flatten();
        let mesh = GpuMesh::upload(&gpu, &flat)?;
        let settings = ReferenceSettings::new(scene.radius, args.reference_rays);
        let key = CacheKey::new(&flat, &scene.camera, w, h, &settings);
        let (reference, outcome) = cache.get_or_compute(&key, || {
            let caster = RayCaster::new(&flat);
            compute_reference(&flat, &caster, &scene.camera, w, h, &settings)
        })?;
        if !matches!(outcome, CacheOutcome::Hit) {
            eprintln!(
                "bench: {name}: reference {:.1} Mrays/s, mean standard error {:.4}",
                reference.rays_per_second * 1e-6,
                reference.mean_stderr
            );
        }
        let mut images = Vec::new();
        let max_layers = args.layers.iter().copied().max().unwrap_or(1);
        for &k in &args.layers {
            // Methods without normals get a G-buffer without normals: its peel is cheaper, and
            // that saving is theirs.
            let mut peeled: Vec<(bool, LayeredGBuffer, f64)> = Vec::new();
            for normals in [true, false] {
                if !args.methods.iter().any(|m| m.uses_normals() == normals) {
                    continue;
                }
                let peel = PeelSettings {
                    max_layers: k,
                    min_separation: 0.0,
                    normals,
                };
                let (g, ms) = measure(args.warmup, args.frames, || {
                    let g = peeler.peel(&gpu, &mesh, &scene.camera, w, h, &peel)?;
                    let ms = g.gbuffer_ms;
                    Ok::<_, BoxError>((g, ms))
                })?;
                peeled.push((normals, g, ms));
            }
            for &method in &args.methods {
                let Some((_, gbuffer, gbuffer_ms)) =
                    peeled.iter().find(|(n, _, _)| *n == method.uses_normals())
                else {
                    continue;
                };
                // One output image and parameter block for every preset of this method: the
                // record API rewrites the parameters inside the command buffer, so nothing is
                // allocated per configuration or per frame.
                // Tile lists follow the settings (on by default) and the layers peeled.
                let target_settings = AoSettings::new(method, Preset::Low, scene.radius);
                let targets = AoTargets::for_settings(&gpu, w, h, &target_settings, gbuffer.layers_used())?;
                // Dual resolution's own targets, made only when the sweep runs it.
                let dual_targets = match args.resolutions.contains(&"dual") {
                    true => Some(DualTargets::new(
                        &gpu,
                        w,
                        h,
                        gbuffer.layers_used().max(1),
                        method.uses_normals(),
                        target_settings.blur.is_some(),
                    )?),
                    false => None,
                };
                for &preset in &args.presets {
                    let ao_settings = AoSettings::new(method, preset, scene.radius);
                    // The floor of the full-resolution kernel, measured once and shared by both
                    // resolutions: for dual it is the same reference point, so its ratio shows
                    // what dual saves.
                    let floor_ms = record_frames(&gpu, args.warmup, args.frames, |rec, _| {
                        floor.record(rec, gbuffer, &scene.camera, &ao_settings, &targets)
                    })?;
                    for &resolution in &args.resolutions {
                        let (ao, ao_ms) = match resolution {
                            // Recorded like full resolution (every frame in one submission, each
                            // in its own timestamp region), so the two compare like for like.
                            "dual" => {
                                let dual_targets =
                                    dual_targets.as_ref().ok_or("dual targets were not made")?;
                                let ms = record_frames(&gpu, args.warmup, args.frames, |rec, _| {
                                    dual.record(
                                        rec,
                                        &pass,
                                        gbuffer,
                                        &scene.camera,
                                        &ao_settings,
                                        &DualSettings::default(),
                                        dual_targets,
                                    )
                                })?;
                                (gpu.read_image_f32(&dual_targets.image, 0)?, ms)
                            }
                            _ => {
                                let ms = record_frames(&gpu, args.warmup, args.frames, |rec, _| {
                                    pass.record(
                                        rec,
                                        gbuffer,
                                        &scene.camera,
                                        &ao_settings,
                                        MAX_LAYERS,
                                        &targets,
                                    )
                                })?;
                                (gpu.read_image_f32(&targets.image, 0)?, ms)
                            }
                        };
                        let metrics = error_metrics(&ao, &reference)?;
                        if k == max_layers && preset == *args.presets.last().unwrap_or(&Preset::High) {
                            images.push((
                                format!("{} {} K={k} {resolution}", method.name(), preset.name()),
                                ao.clone(),
                            ));
                        }
                        rows.push(Row {
                            scene: name.clone(),
                            method,
                            preset,
                            layers_requested: k,
                            layers_used: gbuffer.layers_used(),
                            resolution,
                            width: w,
                            height: h,
                            directions: ao_settings.directions,
                            steps: ao_settings.steps,
                            gbuffer_ms: *gbuffer_ms,
                            ao_ms,
                            floor_ms,
                            memory_bytes: planned_bytes(
                                w,
                                h,
                                &peeled_settings(k, method),
                                &ao_settings,
                                resolution,
                                gbuffer,
                            )?,
                            metrics,
                        });
                        if let Some(p) = &progress {
                            p.inc(1);
                        }
                    }
                }
            }
        }
        scenes.push(SceneResult {
            name: name.clone(),
            reference,
            images,
        });
    }
    if let Some(p) = progress {
        p.finish_and_clear();
    }
    let device = gpu.device_name().to_string();
    let monitor = gpu.validation();
    drop((peeler, pass, floor, dual));
    drop(gpu);
    // Counted after the device is gone, so that objects it still held are reported too.
    let validation_messages = monitor.as_ref().map(|m| m.counts().total());
    if let Some(m) = &monitor {
        if m.counts().total() > 0 {
            return Err(format!("validation reported:\n{}", m.messages().join("\n")).into());
        }
    }
    Ok(Results {
        device,
        rows,
        scenes,
        reference_rays: args.reference_rays,
        validation_messages,
    })
}

fn peeled_settings(k: u32, method: AoMethod) -> PeelSettings {
    PeelSettings {
        max_layers: k,
        min_separation: 0.0,
        normals: method.uses_normals(),
    }
}

/// Peak device memory of one frame of this configuration, from the frame plan (with this
/// frame's layer count as the scene facts). The G-buffer part is checked against what the peel
/// really allocated, so the reported memory cannot drift from the truth.
fn planned_bytes(
    w: u32,
    h: u32,
    peel: &PeelSettings,
    ao: &AoSettings,
    resolution: &str,
    gbuffer: &LayeredGBuffer,
) -> Result<u64, BoxError> {
    let request = FrameRequest {
        width: w,
        height: h,
        peel: *peel,
        ao: *ao,
        resolution: if resolution == "dual" {
            Resolution::Dual(DualSettings::default())
        } else {
            Resolution::Full
        },
        temporal: None,
    };
    let plan = FramePlan::new(
        &request,
        &SceneFacts {
            layers_present: Some(gbuffer.layers_used()),
        },
    )?;
    if plan.gbuffer_bytes() != gbuffer.bytes() {
        return Err(format!(
            "frame plan says {} G-buffer bytes, the peel allocated {}",
            plan.gbuffer_bytes(),
            gbuffer.bytes()
        )
        .into());
    }
    Ok(plan.total_bytes())
}

fn progress_bar(total: u64) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(total);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} configurations, {eta} left")
    {
        bar.set_style(style);
    }
    Some(bar)
}
