//! The sweep: for each scene, the reference (cached), then for each layer count the peel (one
//! pipeline with the peel input per normals variant), then for each method, preset and
//! resolution the AO (a pipeline on the peel's layers), its fetch floor and its error.
//!
//! Why the AO runs on the peel's layers (`InputDesc::Layers`) rather than in one peel pipeline
//! per configuration: every method, preset and resolution is then timed on the same G-buffer
//! (the one the fetch floor reads too), and a frame of such a pipeline is its AO work alone,
//! the same passes on the same layers as a frame with the peel input records. Its frames can
//! be recorded into one submission; a peel pipeline's cannot, because each frame's layer count
//! comes from the coverage of a frame that must have finished.

use crate::cli::BenchArgs;
use crate::common::Provenance;
use crate::directional::{self, DirectionalRow, SsdoImages};
use crate::gbuffer::{layers_desc, Frames, Peeled, Request};
use crate::progress::{self, CostModel, Progress};
use crate::scenes::{self, View};
use glam::Vec3;
use layered_ao::ao::floor::{FetchFloor, FloorTargets};
use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::peel::GpuMesh;
use layered_ao::pipeline::{AoPipeline, FrameInputs, Resolution, Source};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{
    compute_directional_reference, compute_reference, error_metrics, CacheKey, CacheOutcome,
    DirectionalImage, DirectionalKey, DirectionalSettings, ErrorMetrics, ReferenceCache, ReferenceImage,
    ReferenceSettings,
};
use layered_ao::scene::FlatMesh;
use layered_ao::timing::record_frames;
use layered_ao::vk::{Gpu, GpuOptions};
use std::error::Error;

pub type BoxError = Box<dyn Error>;

/// One measured configuration.
#[derive(Clone, Debug)]
pub struct Row {
    /// The view: a built-in scene, or a corpus scene and its camera.
    pub scene: String,
    /// `builtin`, `tuning` or `held-out`.
    pub set: &'static str,
    pub family: &'static str,
    pub method: AoMethod,
    pub preset: Preset,
    pub layers_requested: u32,
    pub layers_used: u32,
    pub resolution: &'static str,
    pub width: u32,
    pub height: u32,
    /// The G-buffer's border beyond the frame on each side.
    pub guard_band_px: u32,
    /// The camera's clip planes, world units (far: infinite for a reversed-infinite projection).
    pub near: f32,
    pub far: f32,
    pub directions: u32,
    pub steps: u32,
    pub gbuffer_ms: f64,
    pub ao_ms: f64,
    pub floor_ms: f64,
    pub memory_bytes: u64,
    pub metrics: ErrorMetrics,
    /// Bent-normal and SSDO errors where `--outputs` asked for them and the method has them.
    pub directional: Option<DirectionalRow>,
}

impl Row {
    pub fn total_ms(&self) -> f64 {
        self.gbuffer_ms + self.ao_ms
    }
}

/// What a view contributes to the report besides its rows.
pub struct SceneResult {
    pub name: String,
    pub set: &'static str,
    pub family: &'static str,
    pub reference: ReferenceImage,
    /// AO images kept for the contact sheet: (label, values).
    pub images: Vec<(String, Vec<f32>)>,
    /// With `--outputs ssdo`: the reference's radiance and one configuration's SSDO and
    /// baseline, for the SSDO sheet.
    pub ssdo: Option<(Vec<Vec3>, SsdoImages)>,
}

pub struct Results {
    /// Crate version, commit, device, driver and date.
    pub provenance: Provenance,
    pub rows: Vec<Row>,
    pub scenes: Vec<SceneResult>,
    pub reference_rays: u32,
    /// Validation messages when run validated (LAYERED_AO_VALIDATION=1), else None.
    pub validation_messages: Option<u64>,
    /// The sweep's estimated and measured wall-clock seconds.
    pub estimate_s: f64,
    pub wall_s: f64,
    /// This run's costs, which the next run in the same output directory estimates from.
    pub cost_model: CostModel,
}

/// A view made ready: its mesh on the host, its reference's key and whether it is cached.
struct Prepared {
    view: View,
    flat: FlatMesh,
    settings: ReferenceSettings,
    key: CacheKey,
    cached: bool,
}

pub fn run(args: &BenchArgs) -> Result<Results, BoxError> {
    let gpu = Gpu::new(&GpuOptions {
        validation: false,
        device: args.device.clone(),
    })?;
    let (w, h) = (args.width, args.height);
    let sweep = Sweep {
        args,
        floor: FetchFloor::new(&gpu)?,
        floor_targets: FloorTargets::new(&gpu, w, h)?,
        gpu: gpu.clone(),
    };
    let cache = ReferenceCache::new(&args.cache);
    let views = scenes::views(args.corpus, args.scenes.as_deref())?;
    if views.is_empty() {
        return Err("no scene to run".into());
    }
    let prepared: Vec<Prepared> = views
        .into_iter()
        .map(|view| {
            let flat = view.scene.flatten();
            let settings = ReferenceSettings::new(view.radius, args.reference_rays);
            let key = CacheKey::new(&flat, &view.camera, w, h, &settings);
            let cached = cache.path_for(&key).exists();
            Prepared {
                view,
                flat,
                settings,
                key,
                cached,
            }
        })
        .collect();
    let per_view =
        (args.layers.len() * args.methods.len() * args.presets.len() * args.resolutions.len()) as u64;
    let total = prepared.len() as u64 * per_view;
    let pixels = u64::from(w) * u64::from(h);
    let frames = args.warmup + args.frames;
    let model = CostModel::previous_or_built_in(&args.out);
    let config_s = model.config_s(pixels, frames);
    let reference_s = model.reference_s(pixels, args.reference_rays);
    let to_compute = prepared.iter().filter(|p| !p.cached).count();
    let estimate_s = total as f64 * config_s + to_compute as f64 * reference_s;
    eprintln!(
        "bench: {} views of the {} set, {total} configurations at {w}x{h} on {}; {} of {} references \
         to compute ({} rays per pixel). Estimated time: {} (costs: {}){}",
        prepared.len(),
        args.corpus.name(),
        gpu.device_name(),
        to_compute,
        prepared.len(),
        args.reference_rays,
        progress::duration(estimate_s),
        match model.source {
            "previous run" => "measured by the previous run in the output directory",
            _ => "measured on the 2-core dev machine under lavapipe; a GPU is far faster",
        },
        match args.outputs.any() {
            true => "; not counted: the directional references and the bent-normal/SSDO frames",
            false => "",
        },
    );
    let mut progress = Progress::new(estimate_s, total);

    let mut rows = Vec::new();
    let mut scenes = Vec::new();
    // Wall-clock seconds and rays of the references computed here, for the next estimate.
    let (mut reference_wall_s, mut rays_cast) = (0.0, 0.0);
    for p in &prepared {
        let view = &p.view;
        progress.working_on(&format!("reference {}", view.name));
        // First, so that the k_A reference of the same rays, which it stores too, is a hit.
        let directional_reference = match args.outputs.any() {
            false => None,
            true => {
                let settings = DirectionalSettings::new(view.radius, args.reference_rays);
                let key = DirectionalKey::new(&p.flat, &view.camera, w, h, &settings);
                let (reference, _) = cache.get_or_compute_directional(&key, || {
                    let caster = RayCaster::new(&p.flat);
                    compute_directional_reference(&p.flat, &caster, &view.camera, w, h, &settings)
                })?;
                Some(reference)
            }
        };
        let (reference, outcome) = cache.get_or_compute(&p.key, || {
            let caster = RayCaster::new(&p.flat);
            compute_reference(&p.flat, &caster, &view.camera, w, h, &p.settings)
        })?;
        if !matches!(outcome, CacheOutcome::Hit) {
            reference_wall_s += reference.seconds;
            // In the model's unit (every pixel's rays, sky or not), so that estimates match.
            rays_cast += pixels as f64 * f64::from(1 + args.reference_rays);
            progress.advance(reference_s, false);
            if !progress.is_live() {
                eprintln!(
                    "bench: {}: reference {:.1} s, {:.1} Mrays/s, mean standard error {:.4}",
                    view.name,
                    reference.seconds,
                    reference.rays_per_second * 1e-6,
                    reference.mean_stderr
                );
            }
        }
        progress.working_on(&view.name);
        let mesh = GpuMesh::upload(&gpu, &p.flat)?;
        let mut result = SceneResult {
            name: view.name.clone(),
            set: view.set,
            family: view.family,
            reference,
            images: Vec::new(),
            ssdo: None,
        };
        for &k in &args.layers {
            // One peel per normals variant, shared by the methods that read it.
            let mut peels: Vec<(bool, Peeled)> = Vec::new();
            for normals in [true, false] {
                let Some(&first) = args.methods.iter().find(|m| m.uses_normals() == normals) else {
                    continue;
                };
                let request = Request {
                    size: (w, h),
                    k,
                    method: first,
                    generator: args.gbuffer_method,
                    frames: Frames {
                        warmup: args.warmup,
                        timed: args.frames,
                    },
                    guard_band: args.guard_band,
                };
                peels.push((
                    normals,
                    Peeled::new(&gpu, &view.camera, view.radius, &mesh, request)?,
                ));
            }
            for &method in &args.methods {
                if let Some((_, peeled)) = peels.iter().find(|(n, _)| *n == method.uses_normals()) {
                    let on = On {
                        scene: view,
                        mesh: &mesh,
                        peeled,
                        directional: directional_reference.as_ref(),
                    };
                    let measured = sweep.method(&on, method, k, &mut result, &mut || {
                        progress.advance(config_s, true)
                    })?;
                    rows.extend(measured);
                }
            }
        }
        scenes.push(result);
    }
    let wall_s = progress.finish();
    let pixel_frames = (total * pixels) as f64 * frames as f64;
    // A run with bent normals or SSDO also ray-traces their reference and runs more frames per
    // configuration: its costs are not the model's, so the previous ones are kept.
    let cost_model = match args.outputs.any() {
        true => model,
        false => CostModel::measured(
            (rays_cast > 0.0).then_some((reference_wall_s, rays_cast)),
            (wall_s - reference_wall_s, pixel_frames),
            &model,
        ),
    };
    let provenance = Provenance::new(&gpu);
    let monitor = gpu.validation();
    drop(sweep);
    drop(gpu);
    // Counted after the device is gone, so that objects it still held are reported too.
    let validation_messages = monitor.as_ref().map(|m| m.counts().total());
    if let Some(m) = &monitor {
        if m.counts().total() > 0 {
            return Err(format!("validation reported:\n{}", m.messages().join("\n")).into());
        }
    }
    Ok(Results {
        provenance,
        rows,
        scenes,
        reference_rays: args.reference_rays,
        validation_messages,
        estimate_s,
        wall_s,
        cost_model,
    })
}

/// What every configuration of the sweep is measured with.
struct Sweep<'a> {
    args: &'a BenchArgs,
    gpu: Gpu,
    floor: FetchFloor,
    floor_targets: FloorTargets,
}

/// What a method is measured on: the view, its mesh, the peel's layers, and the directional
/// reference where `--outputs` asks for bent normals or SSDO.
struct On<'a> {
    scene: &'a View,
    mesh: &'a GpuMesh,
    peeled: &'a Peeled,
    directional: Option<&'a DirectionalImage>,
}

impl Sweep<'_> {
    /// Every preset and resolution of `method` on the layers of `peeled` (K = `k`): one AO
    /// pipeline on those layers, reconfigured for each. Keeps the contact sheet's images in
    /// `scene_result`.
    fn method(
        &self,
        on: &On<'_>,
        method: AoMethod,
        k: u32,
        scene_result: &mut SceneResult,
        done: &mut dyn FnMut(),
    ) -> Result<Vec<Row>, BoxError> {
        let args = self.args;
        let (scene, peeled) = (on.scene, on.peeled);
        let view = peeled.view();
        let mut rows = Vec::new();
        let mut pipeline: Option<AoPipeline> = None;
        let sheet_k = args.layers.iter().copied().max().unwrap_or(1);
        let sheet_preset = args.presets.last().copied().unwrap_or(Preset::High);
        for &preset in &args.presets {
            let ao_settings = AoSettings::new(method, preset, scene.radius);
            // The floor of the full-resolution kernel, measured once and shared by both
            // resolutions: for dual it is the same reference point, so its ratio shows what
            // dual saves.
            let floor_ms = record_frames(&self.gpu, args.warmup, args.frames, |rec, _| {
                self.floor
                    .record(rec, &view, &scene.camera, &ao_settings, &self.floor_targets)
            })?;
            for &resolution in &args.resolutions {
                let desc = layers_desc(&view, ao_settings, resolution_of(resolution));
                let pipeline = match pipeline.as_mut() {
                    Some(p) => {
                        p.reconfigure(&desc)?;
                        p
                    }
                    None => pipeline.insert(AoPipeline::new(&self.gpu, &desc)?),
                };
                // Every frame in one submission, each in its own timestamp region: a frame of a
                // pipeline on given layers is its AO work alone.
                let ao_ms = record_frames(&self.gpu, args.warmup, args.frames, |rec, _| {
                    let frame = FrameInputs::new(&scene.camera, Source::Layers(&view));
                    pipeline
                        .record_with(rec, &frame)
                        .map(drop)
                        .map_err(BoxError::from)
                })?;
                let ao = self.gpu.read_image_f32(pipeline.ao_image(), 0)?;
                let metrics = error_metrics(&ao, &scene_result.reference)?;
                let directional = match on.directional {
                    Some(reference) if method.has_directional() => {
                        let config = directional::Config {
                            view: scene,
                            mesh: on.mesh,
                            ao: ao_settings,
                            resolution: resolution_of(resolution),
                            layers: k,
                        };
                        let (row, images) = directional::measure(&self.gpu, args, &config, reference)?;
                        // The sheet's: the first such method's largest K at the last preset and
                        // the first resolution.
                        let sheet = k == sheet_k
                            && preset == sheet_preset
                            && args.resolutions.first() == Some(&resolution);
                        if let (true, None, Some((ssdo, baseline))) = (sheet, &scene_result.ssdo, images) {
                            let label = format!("{} {} K={k} {resolution}", method.name(), preset.name());
                            let images = SsdoImages {
                                label,
                                ssdo,
                                baseline,
                            };
                            scene_result.ssdo = Some((reference.ssdo.clone(), images));
                        }
                        Some(row)
                    }
                    _ => None,
                };
                let row = Row {
                    scene: scene_result.name.clone(),
                    set: scene.set,
                    family: scene.family,
                    method,
                    preset,
                    layers_requested: k,
                    layers_used: peeled.layers_used,
                    resolution,
                    width: args.width,
                    height: args.height,
                    guard_band_px: view.guard_px,
                    near: scene.camera.near(),
                    far: scene.camera.far(),
                    directions: ao_settings.directions,
                    steps: ao_settings.steps,
                    gbuffer_ms: peeled.gbuffer_ms,
                    ao_ms,
                    floor_ms,
                    // What one pipeline with the peel input holds for this configuration: the
                    // peel's resources and the AO's.
                    memory_bytes: peeled.plan_bytes() + pipeline.plan().total_bytes(),
                    metrics,
                    directional,
                };
                done();
                rows.push(row);
                if k == sheet_k && preset == sheet_preset {
                    let label = format!("{} {} K={k} {resolution}", method.name(), preset.name());
                    scene_result.images.push((label, ao));
                }
            }
        }
        Ok(rows)
    }
}

/// The pipeline's resolution for a sweep's name of it (dual with the crate's defaults).
fn resolution_of(name: &str) -> Resolution {
    match name {
        "dual" => Resolution::dual(),
        "auto" => Resolution::auto(),
        _ => Resolution::Full,
    }
}
