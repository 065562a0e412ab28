//! Writing the benchmark's files: CSV, JSON, the Markdown report with its ratios, the plots and
//! the contact sheets.

use crate::cli::{BenchArgs, Flags};
use crate::common::files::{write_csv, write_json};
use crate::common::Provenance;
use crate::directional::DirectionalRow;
use crate::sweep::{BoxError, Results, Row};
use layered_ao::ao::{AoMethod, Preset};
use serde::Serialize;

pub fn write_all(args: &BenchArgs, results: &Results) -> Result<(), BoxError> {
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let pareto = pareto_flags(&results.rows);
    let records = || results.rows.iter().zip(&pareto).map(|(r, &p)| Record::of(r, p));
    let csv = args.out.join("results.csv");
    match args.outputs.any() {
        // The directional columns after the others, empty for a method without them.
        true => write_csv(
            &csv,
            records()
                .map(|r| (DirectionalColumns::of(r.row), r))
                .map(|(d, r)| (r, d)),
        )?,
        false => write_csv(&csv, records())?,
    }
    let views = results
        .scenes
        .iter()
        .map(|s| ViewRecord {
            name: &s.name,
            set: s.set,
            family: s.family,
            reference_mean_stderr: s.reference.mean_stderr,
            reference_seconds: s.reference.seconds,
        })
        .collect();
    let file = ResultsFile {
        provenance: &results.provenance,
        corpus: args.corpus.name(),
        guard_band: args.flags.guard_band.to_string(),
        estimated_s: results.estimate_s,
        wall_s: results.wall_s,
        cost_model: results.cost_model,
        views,
        frames_timed: args.frames,
        warmup_frames: args.warmup,
        reference_rays_per_pixel: results.reference_rays,
        quick: args.quick,
        validation_messages: results.validation_messages,
        outputs: args.outputs.names(),
        rows: records()
            .map(|r| JsonRow {
                directional: r.row.directional,
                record: r,
            })
            .collect(),
        config: &args.flags,
    };
    write_json(&args.out.join("results.json"), &file)?;
    let md = crate::tables::markdown(args, results);
    std::fs::write(args.out.join("results.md"), &md)
        .map_err(|e| format!("cannot write {}: {e}", args.out.join("results.md").display()))?;
    crate::pictures::write_pictures(&args.out, results)?;
    print!("{md}");
    eprintln!("bench: wrote {}", args.out.display());
    Ok(())
}

/// One configuration's measurement: a row of results.csv and an entry of results.json's
/// `rows`, so the columns are named once. Times are GPU milliseconds (medians), `edge_rmse` is
/// empty (null) where the scene has no edge band, `pareto` marks the scene's Pareto front of
/// total time against RMSE.
#[derive(Serialize)]
pub struct Record<'r> {
    pub scene: &'r str,
    pub set: &'r str,
    pub family: &'r str,
    pub method: AoMethod,
    pub preset: Preset,
    pub layers_requested: u32,
    pub layers_used: u32,
    pub resolution: &'r str,
    pub width: u32,
    pub height: u32,
    pub guard_band_px: u32,
    pub near: f32,
    pub far: f32,
    pub directions: u32,
    pub steps: u32,
    pub gbuffer_ms: f64,
    pub ao_ms: f64,
    pub total_ms: f64,
    pub floor_ms: f64,
    pub ao_over_floor: f64,
    pub memory_bytes: u64,
    pub rmse: f64,
    pub mae: f64,
    pub bias: f64,
    pub psnr: f64,
    pub p95: f64,
    pub edge_rmse: Option<f64>,
    pub pareto: bool,
    #[serde(skip)]
    pub row: &'r Row,
}

/// The directional columns of results.csv, all present with `--outputs bent-normals|ssdo`
/// (empty where the method has none or the quantity was not asked for).
#[derive(Serialize)]
struct DirectionalColumns {
    directional_ao_ms: Option<f64>,
    bent_normal_mean_deg: Option<f64>,
    bent_normal_p95_deg: Option<f64>,
    ssdo_rmse: Option<f64>,
    ssdo_psnr: Option<f64>,
    ssdo_baseline_rmse: Option<f64>,
    ssdo_baseline_psnr: Option<f64>,
}

impl DirectionalColumns {
    fn of(r: &Row) -> Self {
        let d = r.directional;
        Self {
            directional_ao_ms: d.map(|d| d.directional_ao_ms),
            bent_normal_mean_deg: d.and_then(|d| d.bent_normal_mean_deg),
            bent_normal_p95_deg: d.and_then(|d| d.bent_normal_p95_deg),
            ssdo_rmse: d.and_then(|d| d.ssdo_rmse),
            ssdo_psnr: d.and_then(|d| d.ssdo_psnr),
            ssdo_baseline_rmse: d.and_then(|d| d.ssdo_baseline_rmse),
            ssdo_baseline_psnr: d.and_then(|d| d.ssdo_baseline_psnr),
        }
    }
}

/// A row of results.json: the record and, where computed, its directional fields.
#[derive(Serialize)]
struct JsonRow<'r> {
    #[serde(flatten)]
    record: Record<'r>,
    #[serde(flatten)]
    directional: Option<DirectionalRow>,
}

impl<'r> Record<'r> {
    fn of(r: &'r Row, pareto: bool) -> Self {
        let m = &r.metrics;
        Self {
            scene: &r.scene,
            set: r.set,
            family: r.family,
            method: r.method,
            preset: r.preset,
            layers_requested: r.layers_requested,
            layers_used: r.layers_used,
            resolution: r.resolution,
            width: r.width,
            height: r.height,
            guard_band_px: r.guard_band_px,
            near: r.near,
            far: r.far,
            directions: r.directions,
            steps: r.steps,
            gbuffer_ms: r.gbuffer_ms,
            ao_ms: r.ao_ms,
            total_ms: r.total_ms(),
            floor_ms: r.floor_ms,
            ao_over_floor: r.ao_ms / r.floor_ms,
            memory_bytes: r.memory_bytes,
            rmse: m.rmse,
            mae: m.mae,
            bias: m.bias,
            psnr: m.psnr,
            p95: m.p95,
            edge_rmse: m.edge_rmse,
            pareto,
            row: r,
        }
    }
}

/// results.json: where the run was made, how it measured, every configuration, and the flags
/// under `config` (what `--config` reads back).
#[derive(Serialize)]
struct ResultsFile<'r> {
    #[serde(flatten)]
    provenance: &'r Provenance,
    corpus: &'static str,
    /// As given: pixels, `auto` or `off` (each row has its pixels).
    guard_band: String,
    /// The sweep's wall-clock seconds, estimated before it started and measured.
    estimated_s: f64,
    wall_s: f64,
    cost_model: crate::progress::CostModel,
    views: Vec<ViewRecord<'r>>,
    frames_timed: usize,
    warmup_frames: usize,
    reference_rays_per_pixel: u32,
    quick: bool,
    validation_messages: Option<u64>,
    /// What each configuration computed (`--outputs`): `ao`, and `bent-normals`, `ssdo`.
    outputs: Vec<&'static str>,
    rows: Vec<JsonRow<'r>>,
    config: &'r Flags,
}

/// A view's reference: its set, family and Monte-Carlo error.
#[derive(Serialize)]
struct ViewRecord<'r> {
    name: &'r str,
    set: &'r str,
    family: &'r str,
    /// Mean over the covered pixels of the per-pixel standard error.
    reference_mean_stderr: f32,
    /// Wall-clock seconds the reference took (when it was computed; a cached one keeps them).
    reference_seconds: f64,
}

/// Pareto front per scene over (total GPU time, RMSE): a configuration is on it when no other
/// configuration of the same scene is at least as fast and at least as accurate, and strictly
/// better in one.
pub fn pareto_flags(rows: &[Row]) -> Vec<bool> {
    rows.iter()
        .map(|a| {
            a.metrics.rmse.is_finite()
                && !rows.iter().any(|b| {
                    b.scene == a.scene
                        && b.total_ms() <= a.total_ms()
                        && b.metrics.rmse <= a.metrics.rmse
                        && (b.total_ms() < a.total_ms() || b.metrics.rmse < a.metrics.rmse)
                })
        })
        .collect()
}
