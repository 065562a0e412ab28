//! What the example writes: the AO image (EXR + PNG preview), the reference and error heat map,
//! the depth layers (EXR + PNG preview), the layer-0 normal preview, `plan.json` (the library's
//! frame plans with the measured coverage), `metrics.json`, `frames.csv` of a multi-frame run,
//! the printed plan and summary, and the optional glTF export.

use crate::cli::{CameraPath, Options};
use crate::error::RenderError;
use crate::sequence::FrameRun;
use crate::setup::{projection_info, Setup};
use crate::{AoConfig, BytesCheck, Measured};
use layered_ao::image_io::{
    is_empty_depth, write_exr_gray_f32, write_png_depth_preview, write_png_gray8, write_png_rgba8,
};
use layered_ao::json::Json;
use layered_ao::peel::{self, LayeredGBuffer};
use layered_ao::plan::FramePlan;
use layered_ao::scene::{gltf_io, FlatMesh};
use layered_ao::temporal::TemporalSettings;
use layered_ao::vk::Gpu;
use std::fmt::Write as _;
use std::path::Path;

/// The normal preview's file name; only written when the G-buffer has normals.
const NORMAL_PREVIEW: &str = "normal_layer0.png";
/// The files only a `--reference` run writes.
pub const REFERENCE_FILES: [&str; 2] = ["reference.exr", "error.png"];
/// The per-frame table of a `--frames N > 1` run.
pub const FRAMES_CSV: &str = "frames.csv";

/// What [`write_layers`] did.
pub struct Written {
    pub files_written: usize,
}

pub fn write_text(path: &Path, text: &str) -> Result<(), RenderError> {
    std::fs::write(path, text).map_err(|source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `depth_layer{k}.exr` and `.png` for every layer used and, when the G-buffer has
/// normals, `normal_layer0.png`; removes `depth_layer{k}` files left by an earlier, deeper run
/// into the same directory, and a normal preview left by a run with normals (a stale file would
/// misstate what this run peeled).
pub fn write_layers(gpu: &Gpu, gbuffer: &LayeredGBuffer, dir: &Path) -> Result<Written, RenderError> {
    let (w, h) = (gbuffer.width, gbuffer.height);
    let has_normals = gbuffer.layers.first().is_some_and(|l| l.normal.is_some());
    let mut files_written = 0;
    for k in 0..gbuffer.layers_used() {
        let layer = gbuffer.read_layer(gpu, k)?;
        // The EXR keeps the sentinel: +inf for an empty texel, exactly as the G-buffer holds it.
        write_exr_gray_f32(&dir.join(format!("depth_layer{k}.exr")), w, h, &layer.depth)?;
        write_png_depth_preview(&dir.join(format!("depth_layer{k}.png")), w, h, &layer.depth)?;
        files_written += 2;
        if k == 0 && has_normals {
            let rgba: Vec<u8> = layer
                .depth
                .iter()
                .zip(&layer.normal)
                .flat_map(|(&d, n)| {
                    if is_empty_depth(d) {
                        [0, 0, 0, 255]
                    } else {
                        // The usual normal-map colouring: each component from -1..1 to 0..255.
                        let c = (*n * 0.5 + 0.5).clamp(glam::Vec3::ZERO, glam::Vec3::ONE) * 255.0;
                        [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8, 255]
                    }
                })
                .collect();
            write_png_rgba8(&dir.join(NORMAL_PREVIEW), w, h, &rgba)?;
            files_written += 1;
        }
    }
    remove_stale_layers(dir, gbuffer.layers_used())?;
    if !has_normals {
        remove_stale_files(dir, &[NORMAL_PREVIEW])?;
    }
    Ok(Written { files_written })
}

/// Writes `ao.exr` (k_A as 32-bit float, bit-exact) and its 8-bit preview `ao.png`.
pub fn write_ao(dir: &Path, width: u32, height: u32, ao: &[f32]) -> Result<Written, RenderError> {
    write_exr_gray_f32(&dir.join("ao.exr"), width, height, ao)?;
    write_png_gray8(&dir.join("ao.png"), width, height, ao)?;
    Ok(Written { files_written: 2 })
}

/// Writes `reference.exr` (the ground truth's k_A, sky 1) and the heat map `error.png`.
#[cfg(feature = "reference")]
pub fn write_reference(
    dir: &Path,
    width: u32,
    height: u32,
    reference_ao: &[f32],
    heatmap_rgba: &[u8],
) -> Result<Written, RenderError> {
    write_exr_gray_f32(&dir.join(REFERENCE_FILES[0]), width, height, reference_ao)?;
    write_png_rgba8(&dir.join(REFERENCE_FILES[1]), width, height, heatmap_rgba)?;
    Ok(Written { files_written: 2 })
}

/// Removes the named files from `dir` where they exist (an earlier run's outputs that this run
/// does not produce); a missing file is not an error.
pub fn remove_stale_files(dir: &Path, names: &[&str]) -> Result<(), RenderError> {
    for name in names {
        let path = dir.join(name);
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => return Err(RenderError::Io { path, source }),
        }
    }
    Ok(())
}

/// Removes `depth_layer{k}.exr` / `.png` with `k >= layers_used`; touches no other file.
fn remove_stale_layers(dir: &Path, layers_used: u32) -> Result<(), RenderError> {
    let io = |source| RenderError::Io {
        path: dir.to_path_buf(),
        source,
    };
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let stem = name
            .strip_suffix(".exr")
            .or_else(|| name.strip_suffix(".png"))
            .and_then(|s| s.strip_prefix("depth_layer"));
        let stale = stem
            .filter(|digits| !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|digits| digits.parse::<u32>().ok())
            .is_some_and(|k| k >= layers_used);
        if stale {
            let path = entry.path();
            std::fs::remove_file(&path).map_err(|source| RenderError::Io { path, source })?;
        }
    }
    Ok(())
}

/// Writes the scene's world-space triangles as binary glTF. The exporter writes GLB only, so a
/// `.gltf` name (which promises JSON with external buffers) is refused rather than mislabelled.
pub fn export_geometry(flat: &FlatMesh, path: &Path) -> Result<(), RenderError> {
    if path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf"))
    {
        return Err(RenderError::usage(format!(
            "--export-gltf {}: the export is binary glTF; use a .glb name",
            path.display()
        )));
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|source| RenderError::Io {
            path: parent.to_path_buf(),
            source,
        })?;
    }
    gltf_io::export_glb(flat, path)?;
    Ok(())
}

fn projection_json(setup: &Setup) -> Json {
    let p = projection_info(&setup.camera);
    let opt = |v: Option<f32>| v.map_or(Json::Null, Json::f32);
    Json::object([
        ("kind", Json::str(p.kind.name())),
        ("fov_y_deg", opt(p.fov_y_deg)),
        ("near", Json::f32(p.near)),
        ("far", opt(p.far)),
        ("ortho_height", opt(p.ortho_height)),
    ])
}

fn pixels(g: &LayeredGBuffer) -> u64 {
    u64::from(g.width) * u64::from(g.height)
}

/// How the GPU times were taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Timing {
    /// One frame: the median of `frames_timed` runs after `warmup_frames` (DESIGN §10).
    Median {
        frames_timed: usize,
        warmup_frames: usize,
    },
    /// A sequence: every frame timed once; the reported times are the medians over the frames.
    PerFrame { frames: u32 },
}

impl Timing {
    fn name(self) -> &'static str {
        match self {
            Timing::Median { .. } => "median",
            Timing::PerFrame { .. } => "per frame",
        }
    }

    fn frames_timed(self) -> u64 {
        match self {
            Timing::Median { frames_timed, .. } => frames_timed as u64,
            Timing::PerFrame { frames } => u64::from(frames),
        }
    }

    fn warmup_frames(self) -> u64 {
        match self {
            Timing::Median { warmup_frames, .. } => warmup_frames as u64,
            // The moving camera's frames are the measurement; none is thrown away.
            Timing::PerFrame { .. } => 0,
        }
    }
}

fn path_json(options: &Options) -> Json {
    if options.ao.frames <= 1 {
        return Json::Null;
    }
    let path = options.ao.path;
    let amount = match path {
        CameraPath::Orbit { total_deg } => ("total_deg", Json::f32(total_deg)),
        CameraPath::Dolly { fraction } => ("fraction", Json::f32(fraction)),
    };
    Json::object([("kind", Json::str(path.name())), amount])
}

fn temporal_json(t: Option<TemporalSettings>) -> Json {
    t.map_or(Json::Null, |t| {
        Json::object([
            ("history_weight", Json::f32(t.history_weight)),
            ("depth_tolerance", Json::f32(t.depth_tolerance)),
            ("normal_min_cos", Json::f32(t.normal_min_cos)),
        ])
    })
}

/// The measured coverage of the (last) peel: every peeled layer, the empty probe included.
fn coverage_json(g: &LayeredGBuffer, frame: u32) -> Json {
    let used = g.layers_used();
    let total_px = pixels(g);
    let layers = g
        .coverage_px
        .iter()
        .enumerate()
        .map(|(k, &c)| {
            Json::object([
                ("index", Json::uint(k as u64)),
                ("coverage_px", Json::uint(c)),
                ("coverage_fraction", Json::Num(c as f64 / total_px as f64)),
                ("kept", Json::Bool(k < used as usize)),
            ])
        })
        .collect();
    Json::object([
        ("frame", Json::uint(frame)),
        ("layers_used", Json::uint(used)),
        (
            "empty_probe_peeled",
            Json::Bool(g.coverage_px.len() > used as usize),
        ),
        ("layers", Json::Array(layers)),
    ])
}

/// `plan.json`: what was asked (the flags that are not part of the library's request), the
/// library's plan of the first frame (made before anything was allocated) and of the frame
/// after the last (made from the layers its peel found), the measured coverage, and the
/// G-buffer bytes the peel allocated against the plan's.
pub fn plan_json(
    setup: &Setup,
    options: &Options,
    config: &AoConfig,
    first: &FramePlan,
    next: &FramePlan,
    g: &LayeredGBuffer,
    check: BytesCheck,
) -> Json {
    Json::object([
        ("scene", Json::str(&setup.scene_name)),
        ("width", Json::uint(g.width)),
        ("height", Json::uint(g.height)),
        ("projection", projection_json(setup)),
        (
            "request",
            Json::object([
                ("layers_requested", Json::uint(options.layers)),
                ("radius_source", Json::str(config.radius_source.name())),
                ("relative_epsilon", Json::f32(peel::RELATIVE_EPSILON)),
                ("frames", Json::uint(options.ao.frames)),
                ("camera_path", path_json(options)),
            ]),
        ),
        ("first_frame", first.to_json()),
        ("next_frame", next.to_json()),
        ("coverage", coverage_json(g, options.ao.frames - 1)),
        ("gbuffer_allocated_bytes", Json::uint(check.allocated)),
        ("gbuffer_bytes_match_plan", Json::Bool(check.matches())),
    ])
}

/// `--print-plan`: the library's plan of the first frame, the coverage the (last) peel found,
/// and the plan of the next frame.
pub fn plan_text(
    options: &Options,
    first: &FramePlan,
    next: &FramePlan,
    g: &LayeredGBuffer,
    check: BytesCheck,
) -> String {
    let used = g.layers_used();
    let total_px = pixels(g);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "first frame (planned before the peel; nothing known about the scene):"
    );
    let _ = write!(s, "{first}");
    let which = if options.ao.frames > 1 {
        format!(" of the last frame ({})", options.ao.frames - 1)
    } else {
        String::new()
    };
    let _ = writeln!(s, "coverage{which}: {used} of {} layer(s) kept", options.layers);
    for (k, &c) in g.coverage_px.iter().enumerate() {
        let percent = 100.0 * c as f64 / total_px as f64;
        let what = if k < used as usize {
            "kept"
        } else {
            "empty: peeling stops here; freed"
        };
        let _ = writeln!(s, "  layer {k}: {c:>9} px covered ({percent:5.1}%)  {what}");
    }
    match check.warning() {
        None => {
            let _ = writeln!(
                s,
                "G-buffer allocated: {} bytes, as the next frame's plan counts",
                check.allocated
            );
        }
        Some(text) => {
            let _ = writeln!(s, "{text}");
        }
    }
    let _ = writeln!(s, "next frame (planned from the {used} layer(s) found):");
    let _ = write!(s, "{next}");
    s
}

/// What the ground truth and the comparison against it gave, for `metrics.json`. Plain
/// numbers, so this file does not depend on the `reference` feature.
pub struct ReferenceSummary {
    pub rays_per_pixel: u32,
    pub mean_stderr: f32,
    pub rays_per_second: f64,
    /// Wall-clock seconds of the computation (as stored, for a cache hit).
    pub seconds: f64,
    /// "hit", "computed", or "recomputed (why)".
    pub cache: String,
    pub rmse: f64,
    pub mae: f64,
    pub bias: f64,
    pub psnr: f64,
    pub p95: f64,
    pub edge_rmse: Option<f64>,
    pub pixels: usize,
    pub edge_pixels: usize,
    /// |AO - reference| at which error.png saturates.
    pub heatmap_scale: f32,
    pub noise_floor_warning: Option<String>,
}

/// RMSE over all pixels and over the edge band (`None`: the frame has no edge pixel).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorPair {
    pub rmse: f64,
    pub edge_rmse: Option<f64>,
}

/// One frame of a sequence against its own reference.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameErrors {
    pub unfiltered: ErrorPair,
    /// `None` with `--no-temporal`.
    pub filtered: Option<ErrorPair>,
    pub mean_stderr: f32,
    /// How the cache answered for this frame's camera.
    pub cache: String,
}

impl FrameErrors {
    fn filtered_rmse(&self) -> Option<f64> {
        self.filtered.map(|f| f.rmse)
    }

    fn filtered_edge_rmse(&self) -> Option<f64> {
        self.filtered.and_then(|f| f.edge_rmse)
    }
}

fn opt_num(v: Option<f64>) -> Json {
    v.map_or(Json::Null, Json::Num)
}

fn frames_json(frames: &[FrameRun]) -> Json {
    Json::Array(
        frames
            .iter()
            .map(|f| {
                let e = f.errors.as_ref();
                let eye = f.camera.eye();
                Json::object([
                    ("frame", Json::uint(f.frame)),
                    (
                        "eye",
                        Json::Array(vec![Json::f32(eye.x), Json::f32(eye.y), Json::f32(eye.z)]),
                    ),
                    ("layers_planned", Json::uint(f.layers_planned)),
                    ("layers_used", Json::uint(f.layers_used)),
                    ("gbuffer_ms", Json::Num(f.gbuffer_ms)),
                    ("ao_ms", Json::Num(f.ao_ms)),
                    ("temporal_ms", opt_num(f.temporal_ms)),
                    ("rmse_unfiltered", opt_num(e.map(|e| e.unfiltered.rmse))),
                    ("rmse_filtered", opt_num(e.and_then(FrameErrors::filtered_rmse))),
                    (
                        "edge_rmse_unfiltered",
                        opt_num(e.and_then(|e| e.unfiltered.edge_rmse)),
                    ),
                    (
                        "edge_rmse_filtered",
                        opt_num(e.and_then(FrameErrors::filtered_edge_rmse)),
                    ),
                    (
                        "reference_mean_stderr",
                        e.map_or(Json::Null, |e| Json::f32(e.mean_stderr)),
                    ),
                    ("reference_cache", e.map_or(Json::Null, |e| Json::str(&e.cache))),
                ])
            })
            .collect(),
    )
}

/// `frames.csv`: one row per frame; error columns are empty without `--reference`, the
/// filtered ones and `temporal_ms` also with `--no-temporal`.
pub fn frames_csv(frames: &[FrameRun]) -> String {
    let cell = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
    let mut s = String::from(
        "frame,rmse_unfiltered,rmse_filtered,edge_rmse_unfiltered,edge_rmse_filtered,ao_ms,temporal_ms\n",
    );
    for f in frames {
        let e = f.errors.as_ref();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            f.frame,
            cell(e.map(|e| e.unfiltered.rmse)),
            cell(e.and_then(FrameErrors::filtered_rmse)),
            cell(e.and_then(|e| e.unfiltered.edge_rmse)),
            cell(e.and_then(FrameErrors::filtered_edge_rmse)),
            f.ao_ms,
            cell(f.temporal_ms),
        );
    }
    s
}

/// `metrics.json`: the fields of DESIGN §8, and a few more that say how they were obtained.
/// For a sequence, `error` is the last frame's result (`ao.exr`: filtered unless
/// `--no-temporal`) and `frames` lists every frame.
pub fn metrics_json(
    setup: &Setup,
    options: &Options,
    config: &AoConfig,
    measured: &Measured,
    reference: Option<&ReferenceSummary>,
    frames: &[FrameRun],
) -> Json {
    let s = &config.settings;
    let mut timings = vec![
        ("gbuffer", Json::Num(measured.gbuffer_ms)),
        ("ao", Json::Num(measured.ao_ms)),
    ];
    if let Some(t) = measured.temporal_ms {
        timings.push(("temporal", Json::Num(t)));
    }
    // The sum of the parts' medians (they are measured separately, DESIGN §10).
    let total_ms = measured.gbuffer_ms + measured.ao_ms + measured.temporal_ms.unwrap_or(0.0);
    timings.push(("total", Json::Num(total_ms)));
    let mut fields = vec![
        ("scene", Json::str(&setup.scene_name)),
        ("width", Json::uint(options.width_px)),
        ("height", Json::uint(options.height_px)),
        ("method", Json::str(s.method.name())),
        ("preset", Json::str(s.preset.name())),
        ("layers_requested", Json::uint(options.layers)),
        ("layers_used", Json::uint(measured.layers_used)),
        ("resolution", Json::str(options.ao.resolution.name())),
        ("radius", Json::f32(s.radius)),
        ("radius_source", Json::str(config.radius_source.name())),
        (
            "projection",
            Json::str(projection_info(&setup.camera).kind.name()),
        ),
        // The clip planes actually used (far: null for an infinite projection).
        ("near", Json::f32(projection_info(&setup.camera).near)),
        (
            "far",
            projection_info(&setup.camera).far.map_or(Json::Null, Json::f32),
        ),
        ("min_separation", Json::f32(options.min_separation)),
        (
            "coverage_px",
            Json::Array(measured.coverage_px.iter().map(|&c| Json::uint(c)).collect()),
        ),
        ("device", Json::str(&measured.device)),
        ("timings_ms", Json::object(timings)),
        ("timing", Json::str(measured.timing.name())),
        ("frames_timed", Json::uint(measured.timing.frames_timed())),
        ("warmup_frames", Json::uint(measured.timing.warmup_frames())),
        ("frames_rendered", Json::uint(options.ao.frames)),
        ("camera_path", path_json(options)),
        ("temporal", temporal_json(options.ao.temporal)),
        (
            "validation_messages",
            measured.validation_messages.map_or(Json::Null, Json::uint),
        ),
    ];
    if let Some(r) = reference {
        fields.push((
            "reference",
            Json::object([
                ("rays_per_pixel", Json::uint(r.rays_per_pixel)),
                ("mean_stderr", Json::f32(r.mean_stderr)),
                ("rays_per_second", Json::Num(r.rays_per_second)),
                ("seconds", Json::Num(r.seconds)),
                ("cache", Json::str(&r.cache)),
            ]),
        ));
        let error_of = match (frames.is_empty(), options.ao.temporal.is_some()) {
            (true, _) => "the frame",
            (false, true) => "the last frame, filtered",
            (false, false) => "the last frame, unfiltered (--no-temporal)",
        };
        fields.push((
            "error",
            Json::object([
                ("of", Json::str(error_of)),
                ("rmse", Json::Num(r.rmse)),
                ("mae", Json::Num(r.mae)),
                ("bias", Json::Num(r.bias)),
                // +inf (an exact match) prints as null.
                ("psnr", Json::Num(r.psnr)),
                ("p95", Json::Num(r.p95)),
                ("edge_rmse", opt_num(r.edge_rmse)),
                ("pixels", Json::uint(r.pixels as u64)),
                ("edge_pixels", Json::uint(r.edge_pixels as u64)),
                ("heatmap_scale", Json::f32(r.heatmap_scale)),
                (
                    "noise_floor_warning",
                    r.noise_floor_warning.as_ref().map_or(Json::Null, Json::str),
                ),
            ]),
        ));
    }
    if !frames.is_empty() {
        fields.push(("frames", frames_json(frames)));
    }
    Json::object(fields)
}

/// The mean of the values that are there; `None` when none is.
fn mean(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = values.flatten().collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn fixed(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.4}"))
}

/// The lines printed after a run.
pub fn summary(
    setup: &Setup,
    options: &Options,
    config: &AoConfig,
    m: &Measured,
    reference: Option<&ReferenceSummary>,
    frames: &[FrameRun],
) -> String {
    let s = &config.settings;
    let mut text = format!(
        "{}: {} x {}, {} {} {}, radius {} ({}), {} of {} layers\n",
        setup.scene_name,
        options.width_px,
        options.height_px,
        s.method.name(),
        s.preset.name(),
        options.ao.resolution.name(),
        s.radius,
        config.radius_source.name(),
        m.layers_used,
        options.layers,
    );
    match m.timing {
        Timing::Median {
            frames_timed,
            warmup_frames,
        } => {
            let _ = writeln!(
                text,
                "G-buffer {:.3} ms + AO {:.3} ms = {:.3} ms (medians of {frames_timed} after \
                 {warmup_frames} warm-up on {})",
                m.gbuffer_ms,
                m.ao_ms,
                m.gbuffer_ms + m.ao_ms,
                m.device
            );
        }
        Timing::PerFrame { frames: n } => {
            let path = match options.ao.path {
                CameraPath::Orbit { total_deg } => format!("a {total_deg}-degree orbit"),
                CameraPath::Dolly { fraction } => format!("a dolly of {fraction} of the distance"),
            };
            let filter = match options.ao.temporal {
                Some(t) => format!("temporal filter (history weight {})", t.history_weight),
                None => "no temporal filter (--no-temporal)".to_string(),
            };
            let temporal = m
                .temporal_ms
                .map_or(String::new(), |t| format!(" + temporal {t:.3} ms"));
            let _ = writeln!(
                text,
                "{n} frames along {path}, {filter}\n\
                 G-buffer {:.3} ms + AO {:.3} ms{temporal} = {:.3} ms (medians over the frames, each \
                 timed once, on {})",
                m.gbuffer_ms,
                m.ao_ms,
                m.gbuffer_ms + m.ao_ms + m.temporal_ms.unwrap_or(0.0),
                m.device
            );
        }
    }
    if !frames.is_empty() {
        let _ = writeln!(
            text,
            "frame  layers  rmse unfiltered  rmse filtered  edge unfiltered  edge filtered    ao ms  temporal ms"
        );
        for f in frames {
            let e = f.errors.as_ref();
            let _ = writeln!(
                text,
                "{:>5}  {:>6}  {:>15}  {:>13}  {:>15}  {:>13}  {:>7.3}  {:>11}",
                f.frame,
                f.layers_used,
                fixed(e.map(|e| e.unfiltered.rmse)),
                fixed(e.and_then(FrameErrors::filtered_rmse)),
                fixed(e.and_then(|e| e.unfiltered.edge_rmse)),
                fixed(e.and_then(FrameErrors::filtered_edge_rmse)),
                f.ao_ms,
                f.temporal_ms.map_or("-".to_string(), |t| format!("{t:.3}")),
            );
        }
        let errors = || frames.iter().map(|f| f.errors.as_ref());
        let unfiltered = mean(errors().map(|e| e.map(|e| e.unfiltered.rmse)));
        let filtered = mean(errors().map(|e| e.and_then(FrameErrors::filtered_rmse)));
        let edge_unfiltered = mean(errors().map(|e| e.and_then(|e| e.unfiltered.edge_rmse)));
        let edge_filtered = mean(errors().map(|e| e.and_then(FrameErrors::filtered_edge_rmse)));
        if let Some(u) = unfiltered {
            let _ = write!(
                text,
                "mean over {} frames: RMSE unfiltered {u:.4}, edge RMSE unfiltered {}",
                frames.len(),
                fixed(edge_unfiltered)
            );
            if let Some(f) = filtered {
                let ratio = |a: f64, b: Option<f64>| match b {
                    Some(b) if b > 0.0 => format!(" ({:.2} x unfiltered)", a / b),
                    _ => String::new(),
                };
                let _ = write!(
                    text,
                    "; RMSE filtered {f:.4}{}, edge RMSE filtered {}{}",
                    ratio(f, Some(u)),
                    fixed(edge_filtered),
                    edge_filtered.map_or(String::new(), |e| ratio(e, edge_unfiltered)),
                );
            }
            text.push('\n');
        }
    }
    if let Some(r) = reference {
        let edge = r.edge_rmse.map_or("n/a".to_string(), |e| format!("{e:.4}"));
        let of = if frames.is_empty() {
            ""
        } else {
            " (last frame's result)"
        };
        let _ = writeln!(
            text,
            "reference {} rays/px ({}), mean standard error {:.4}; RMSE {:.4}, MAE {:.4}, \
             bias {:+.4}, PSNR {:.1} dB, p95 {:.4}, edge RMSE {edge}{of}",
            r.rays_per_pixel, r.cache, r.mean_stderr, r.rmse, r.mae, r.bias, r.psnr, r.p95
        );
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::CameraArgs;
    use crate::output::ErrorPair;
    use crate::sequence::FrameRun;
    use layered_ao::ao::{AoMethod, AoSettings, Preset};

    fn measured() -> Measured {
        Measured {
            device: "test device".into(),
            gbuffer_ms: 1.5,
            ao_ms: 2.25,
            temporal_ms: None,
            timing: Timing::Median {
                frames_timed: 20,
                warmup_frames: 3,
            },
            layers_used: 2,
            coverage_px: vec![10, 5, 0],
            validation_messages: Some(0),
        }
    }

    fn keys(j: &Json) -> Vec<&str> {
        match j {
            Json::Object(fields) => fields.iter().map(|(k, _)| k.as_str()).collect(),
            _ => Vec::new(),
        }
    }

    fn field<'a>(j: &'a Json, key: &str) -> Option<&'a Json> {
        match j {
            Json::Object(fields) => fields.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }

    fn config() -> AoConfig {
        AoConfig {
            settings: AoSettings::new(AoMethod::Ssao, Preset::Low, 0.8),
            radius_source: crate::setup::RadiusSource::Scene,
        }
    }

    #[test]
    fn metrics_hold_the_design_fields() {
        let setup = crate::setup::load("halo", &CameraArgs::default(), 4.0 / 3.0).unwrap();
        let mut options = Options::default();
        options.ao.resolution = crate::cli::Resolution::Dual;
        let config = config();
        let plain = metrics_json(&setup, &options, &config, &measured(), None, &[]);
        for key in [
            "scene",
            "width",
            "height",
            "method",
            "preset",
            "layers_requested",
            "layers_used",
            "resolution",
            "radius",
            "near",
            "far",
            "device",
            "timings_ms",
            "frames_timed",
            "validation_messages",
        ] {
            assert!(keys(&plain).contains(&key), "{key} missing");
        }
        assert!(field(&plain, "reference").is_none() && field(&plain, "error").is_none());
        assert!(field(&plain, "frames").is_none(), "one frame has no frames array");
        assert_eq!(field(&plain, "timing"), Some(&Json::str("median")));
        let timings = field(&plain, "timings_ms").unwrap();
        assert_eq!(keys(timings), ["gbuffer", "ao", "total"]);
        assert_eq!(field(timings, "total"), Some(&Json::Num(3.75)));
        assert_eq!(field(&plain, "method"), Some(&Json::str("ssao")));
        assert_eq!(field(&plain, "resolution"), Some(&Json::str("dual")));
        // halo's own camera keeps its own planes.
        assert_eq!(field(&plain, "near"), Some(&Json::f32(2.0)));
        assert_eq!(field(&plain, "far"), Some(&Json::f32(12.0)));

        let summary = ReferenceSummary {
            rays_per_pixel: 64,
            mean_stderr: 0.01,
            rays_per_second: 1e6,
            seconds: 2.0,
            cache: "hit".into(),
            rmse: 0.05,
            mae: 0.02,
            bias: -0.01,
            psnr: 26.0,
            p95: 0.1,
            edge_rmse: None,
            pixels: 15,
            edge_pixels: 0,
            heatmap_scale: 0.25,
            noise_floor_warning: None,
        };
        let with = metrics_json(&setup, &options, &config, &measured(), Some(&summary), &[]);
        let reference = field(&with, "reference").unwrap();
        for key in ["rays_per_pixel", "mean_stderr", "rays_per_second"] {
            assert!(keys(reference).contains(&key), "reference.{key} missing");
        }
        let error = field(&with, "error").unwrap();
        for key in ["rmse", "mae", "bias", "psnr", "p95", "edge_rmse", "heatmap_scale"] {
            assert!(keys(error).contains(&key), "error.{key} missing");
        }
        // An empty edge band is null, not a made-up number.
        assert_eq!(field(error, "edge_rmse"), Some(&Json::Null));
    }

    fn frame_run(frame: u32, errors: Option<FrameErrors>) -> FrameRun {
        FrameRun {
            frame,
            camera: crate::setup::load("halo", &CameraArgs::default(), 4.0 / 3.0)
                .unwrap()
                .camera,
            layers_planned: 3,
            layers_used: 2,
            gbuffer_ms: 1.0,
            ao_ms: 0.5,
            temporal_ms: Some(0.25),
            images: None,
            errors,
        }
    }

    #[test]
    fn a_sequence_reports_every_frame_timed_once() {
        let setup = crate::setup::load("halo", &CameraArgs::default(), 4.0 / 3.0).unwrap();
        let mut options = Options::default();
        options.ao.frames = 2;
        options.ao.temporal = Some(TemporalSettings::default());
        let errors = FrameErrors {
            unfiltered: ErrorPair {
                rmse: 0.1,
                edge_rmse: Some(0.2),
            },
            filtered: Some(ErrorPair {
                rmse: 0.05,
                edge_rmse: None,
            }),
            mean_stderr: 0.01,
            cache: "hit".into(),
        };
        let frames = [frame_run(0, Some(errors)), frame_run(1, None)];
        let mut m = measured();
        m.timing = Timing::PerFrame { frames: 2 };
        m.temporal_ms = Some(0.25);
        let j = metrics_json(&setup, &options, &config(), &m, None, &frames);
        assert_eq!(field(&j, "timing"), Some(&Json::str("per frame")));
        assert_eq!(field(&j, "frames_timed"), Some(&Json::uint(2u32)));
        let timings = field(&j, "timings_ms").unwrap();
        assert_eq!(keys(timings), ["gbuffer", "ao", "temporal", "total"]);
        let Some(Json::Array(list)) = field(&j, "frames") else {
            panic!("no frames array")
        };
        assert_eq!(list.len(), 2);
        assert_eq!(field(&list[0], "rmse_filtered"), Some(&Json::Num(0.05)));
        assert_eq!(field(&list[0], "edge_rmse_filtered"), Some(&Json::Null));
        assert_eq!(field(&list[1], "rmse_unfiltered"), Some(&Json::Null));
        let csv = frames_csv(&frames);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "frame,rmse_unfiltered,rmse_filtered,edge_rmse_unfiltered,edge_rmse_filtered,ao_ms,temporal_ms"
        );
        assert_eq!(lines[1], "0,0.1,0.05,0.2,,0.5,0.25");
        assert_eq!(lines[2], "1,,,,,0.5,0.25");
    }

    #[test]
    fn stale_files_go_and_missing_ones_are_fine() {
        let dir = std::env::temp_dir().join(format!("render-stale-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("error.png"), b"old").unwrap();
        std::fs::write(dir.join("keep.txt"), b"mine").unwrap();
        remove_stale_files(&dir, &REFERENCE_FILES).unwrap();
        assert!(!dir.join("error.png").exists());
        assert!(dir.join("keep.txt").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
