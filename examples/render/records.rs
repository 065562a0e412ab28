//! The files render writes as data: `plan.json`, `metrics.json` and `frames.csv`, each the
//! serialization of one record type, so a field is named in exactly one place.

use crate::cli::{CameraPath, Flags, Options, ProjectionKind};
use crate::common::values::ResolutionName;
use crate::common::Provenance;
use crate::output::{FrameErrors, ReferenceSummary, Timing};
use crate::sequence::FrameRun;
use crate::setup::{projection_info, Setup};
use crate::{AoConfig, BytesCheck, Measured, Peeled};
use layered_ao::ao::{AoMethod, Preset};
use layered_ao::peel;
use layered_ao::plan::FramePlan;
use layered_ao::temporal::TemporalSettings;
use serde::Serialize;

/// The per-frame table of a `--frames N > 1` run.
pub const FRAMES_CSV: &str = "frames.csv";

/// The camera as projected (`None` where a value does not apply).
#[derive(Serialize)]
pub struct ProjectionRecord {
    pub kind: ProjectionKind,
    pub fov_y_deg: Option<f32>,
    pub near: f32,
    pub far: Option<f32>,
    pub ortho_height: Option<f32>,
}

impl ProjectionRecord {
    fn of(setup: &Setup) -> Self {
        let p = projection_info(&setup.camera);
        Self {
            kind: p.kind,
            fov_y_deg: p.fov_y_deg,
            near: p.near,
            far: p.far,
            ortho_height: p.ortho_height,
        }
    }
}

/// The camera path of a multi-frame run.
#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum PathRecord {
    Orbit { total_deg: f32 },
    Dolly { fraction: f32 },
}

fn path_record(options: &Options) -> Option<PathRecord> {
    (options.ao.frames > 1).then_some(match options.ao.path {
        CameraPath::Orbit { total_deg } => PathRecord::Orbit { total_deg },
        CameraPath::Dolly { fraction } => PathRecord::Dolly { fraction },
    })
}

/// What was asked beyond the library's request.
#[derive(Serialize)]
pub struct RequestRecord {
    pub layers_requested: u32,
    pub radius_source: &'static str,
    pub relative_epsilon: f32,
    pub frames: u32,
    pub camera_path: Option<PathRecord>,
}

/// One peeled layer's coverage.
#[derive(Serialize)]
pub struct LayerCoverage {
    pub index: usize,
    pub coverage_px: u64,
    pub coverage_fraction: f64,
    /// Whether the layer had coverage (the empty probe is not kept).
    pub kept: bool,
}

/// The measured coverage of the (last) peel: every peeled layer, the empty probe included.
#[derive(Serialize)]
pub struct CoverageRecord {
    pub frame: u32,
    pub layers_used: u32,
    pub empty_probe_peeled: bool,
    pub layers: Vec<LayerCoverage>,
}

impl CoverageRecord {
    fn of(g: &Peeled, frame: u32) -> Self {
        let used = g.layers_used();
        let total_px = g.gbuffer_px().max(1);
        Self {
            frame,
            layers_used: used,
            empty_probe_peeled: g.coverage_px.len() > used as usize,
            layers: g
                .coverage_px
                .iter()
                .enumerate()
                .map(|(index, &c)| LayerCoverage {
                    index,
                    coverage_px: c,
                    coverage_fraction: c as f64 / total_px as f64,
                    kept: index < used as usize,
                })
                .collect(),
        }
    }
}

/// `plan.json`: the library's plan of the first frame (made before anything was allocated)
/// and of the frame after the last (from the layers its peel found), the measured coverage,
/// and the bytes the pipeline allocated against the plan's.
#[derive(Serialize)]
pub struct PlanFile<'a> {
    pub scene: &'a str,
    pub width: u32,
    pub height: u32,
    pub projection: ProjectionRecord,
    pub request: RequestRecord,
    pub first_frame: &'a FramePlan,
    pub next_frame: &'a FramePlan,
    pub coverage: CoverageRecord,
    pub allocated_bytes: u64,
    pub allocated_bytes_match_plan: bool,
}

impl<'a> PlanFile<'a> {
    pub fn new(
        setup: &'a Setup,
        options: &Options,
        config: &AoConfig,
        (first, next): (&'a FramePlan, &'a FramePlan),
        g: &Peeled,
        check: BytesCheck,
    ) -> Self {
        Self {
            scene: &setup.scene_name,
            width: g.width,
            height: g.height,
            projection: ProjectionRecord::of(setup),
            request: RequestRecord {
                layers_requested: options.layers,
                radius_source: config.radius_source.name(),
                relative_epsilon: peel::RELATIVE_EPSILON,
                frames: options.ao.frames,
                camera_path: path_record(options),
            },
            first_frame: first,
            next_frame: next,
            coverage: CoverageRecord::of(g, options.ao.frames - 1),
            allocated_bytes: check.allocated,
            allocated_bytes_match_plan: check.matches(),
        }
    }
}

/// GPU times, milliseconds; `total` is the sum of the parts' medians (measured separately).
#[derive(Serialize)]
pub struct Timings {
    pub gbuffer: f64,
    pub ao: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temporal: Option<f64>,
    pub total: f64,
}

/// The ground truth's own numbers.
#[derive(Serialize)]
pub struct ReferenceRecord<'a> {
    pub rays_per_pixel: u32,
    pub mean_stderr: f32,
    pub rays_per_second: f64,
    /// Wall-clock seconds of the computation (as stored, for a cache hit).
    pub seconds: f64,
    /// "hit", "computed", or "recomputed (why)".
    pub cache: &'a str,
}

/// The error of the result against the ground truth (`psnr` is null for an exact match,
/// `edge_rmse` for a frame without an edge band).
#[derive(Serialize)]
pub struct ErrorRecord<'a> {
    /// Which image the numbers are of.
    pub of: &'static str,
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
    pub noise_floor_warning: Option<&'a str>,
}

/// One frame of a sequence: a row of `frames.csv` and an entry of `metrics.json`'s `frames`.
/// Error columns are empty without `--reference`, the filtered ones and `temporal_ms` also
/// with `--no-temporal`.
#[derive(Serialize)]
pub struct FrameRecord<'a> {
    pub frame: u32,
    pub eye_x: f32,
    pub eye_y: f32,
    pub eye_z: f32,
    /// Layers this frame recorded (its layers plus the probe, from the frame before).
    pub layers_planned: u32,
    pub layers_used: u32,
    pub gbuffer_ms: f64,
    pub ao_ms: f64,
    pub temporal_ms: Option<f64>,
    pub rmse_unfiltered: Option<f64>,
    pub rmse_filtered: Option<f64>,
    pub edge_rmse_unfiltered: Option<f64>,
    pub edge_rmse_filtered: Option<f64>,
    pub reference_mean_stderr: Option<f32>,
    pub reference_cache: Option<&'a str>,
}

impl<'a> FrameRecord<'a> {
    pub fn of(f: &'a FrameRun) -> Self {
        let e = f.errors.as_ref();
        let eye = f.camera.eye();
        Self {
            frame: f.frame,
            eye_x: eye.x,
            eye_y: eye.y,
            eye_z: eye.z,
            layers_planned: f.layers_planned,
            layers_used: f.layers_used,
            gbuffer_ms: f.gbuffer_ms,
            ao_ms: f.ao_ms,
            temporal_ms: f.temporal_ms,
            rmse_unfiltered: e.map(|e| e.unfiltered.rmse),
            rmse_filtered: e.and_then(FrameErrors::filtered_rmse),
            edge_rmse_unfiltered: e.and_then(|e| e.unfiltered.edge_rmse),
            edge_rmse_filtered: e.and_then(FrameErrors::filtered_edge_rmse),
            reference_mean_stderr: e.map(|e| e.mean_stderr),
            reference_cache: e.map(|e| e.cache.as_str()),
        }
    }
}

/// `metrics.json`: what was rendered, how it was measured, where (provenance), the error
/// against the reference when one was computed, every frame of a sequence, and the flags under
/// `config` (what `--config` reads back). For a sequence, `error` is the last frame's result
/// (`ao.exr`: filtered unless `--no-temporal`).
#[derive(Serialize)]
pub struct MetricsFile<'a> {
    pub scene: &'a str,
    pub width: u32,
    pub height: u32,
    pub method: AoMethod,
    pub preset: Preset,
    pub layers_requested: u32,
    pub layers_used: u32,
    pub resolution: ResolutionName,
    pub radius: f32,
    pub radius_source: &'static str,
    pub projection: ProjectionKind,
    /// The clip planes actually used (far: null for an infinite projection).
    pub near: f32,
    pub far: Option<f32>,
    pub min_separation: f32,
    /// The G-buffer's border beyond the frame on each side (0: none).
    pub guard_band_px: u32,
    /// Covered texels per layer, over the G-buffer with its guard band.
    pub coverage_px: &'a [u64],
    #[serde(flatten)]
    pub provenance: &'a Provenance,
    pub timings_ms: Timings,
    /// "median" (one frame, median of the timed runs) or "per frame" (a sequence).
    pub timing: &'static str,
    pub frames_timed: u64,
    pub warmup_frames: u64,
    pub frames_rendered: u32,
    pub camera_path: Option<PathRecord>,
    pub temporal: Option<TemporalSettings>,
    pub validation_messages: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceRecord<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<ErrorRecord<'a>>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub frames: Vec<FrameRecord<'a>>,
    pub config: &'a Flags,
}

/// What [`MetricsFile::new`] is made from.
pub struct Run<'a> {
    pub setup: &'a Setup,
    pub options: &'a Options,
    pub config: &'a AoConfig,
    pub measured: &'a Measured,
    pub reference: Option<&'a ReferenceSummary>,
    pub frames: &'a [FrameRun],
}

impl<'a> MetricsFile<'a> {
    pub fn new(run: &Run<'a>) -> Self {
        let Run {
            setup,
            options,
            config,
            measured,
            reference,
            frames,
        } = *run;
        let s = &config.settings;
        let projection = projection_info(&setup.camera);
        let error_of = match (frames.is_empty(), options.ao.temporal.is_some()) {
            (true, _) => "the frame",
            (false, true) => "the last frame, filtered",
            (false, false) => "the last frame, unfiltered (--no-temporal)",
        };
        Self {
            scene: &setup.scene_name,
            width: options.width_px,
            height: options.height_px,
            method: s.method,
            preset: s.preset,
            layers_requested: options.layers,
            layers_used: measured.layers_used,
            resolution: options.ao.resolution,
            radius: s.radius,
            radius_source: config.radius_source.name(),
            projection: projection.kind,
            near: projection.near,
            far: projection.far,
            min_separation: options.min_separation,
            guard_band_px: measured.guard_band_px,
            coverage_px: &measured.coverage_px,
            provenance: &measured.provenance,
            timings_ms: Timings {
                gbuffer: measured.gbuffer_ms,
                ao: measured.ao_ms,
                temporal: measured.temporal_ms,
                total: measured.gbuffer_ms + measured.ao_ms + measured.temporal_ms.unwrap_or(0.0),
            },
            timing: measured.timing.name(),
            frames_timed: measured.timing.frames_timed(),
            warmup_frames: measured.timing.warmup_frames(),
            frames_rendered: options.ao.frames,
            camera_path: path_record(options),
            temporal: options.ao.temporal,
            validation_messages: measured.validation_messages,
            reference: reference.map(|r| ReferenceRecord {
                rays_per_pixel: r.rays_per_pixel,
                mean_stderr: r.mean_stderr,
                rays_per_second: r.rays_per_second,
                seconds: r.seconds,
                cache: &r.cache,
            }),
            error: reference.map(|r| ErrorRecord {
                of: error_of,
                rmse: r.rmse,
                mae: r.mae,
                bias: r.bias,
                psnr: r.psnr,
                p95: r.p95,
                edge_rmse: r.edge_rmse,
                pixels: r.pixels,
                edge_pixels: r.edge_pixels,
                heatmap_scale: r.heatmap_scale,
                noise_floor_warning: r.noise_floor_warning.as_deref(),
            }),
            frames: frames.iter().map(FrameRecord::of).collect(),
            config: &options.flags,
        }
    }
}

impl Timing {
    pub fn name(self) -> &'static str {
        match self {
            Timing::Median { .. } => "median",
            Timing::PerFrame { .. } => "per frame",
        }
    }

    pub fn frames_timed(self) -> u64 {
        match self {
            Timing::Median { frames_timed, .. } => frames_timed as u64,
            Timing::PerFrame { frames } => u64::from(frames),
        }
    }

    pub fn warmup_frames(self) -> u64 {
        match self {
            Timing::Median { warmup_frames, .. } => warmup_frames as u64,
            // The moving camera's frames are the measurement; none is thrown away.
            Timing::PerFrame { .. } => 0,
        }
    }
}

#[cfg(test)]
mod tests;
