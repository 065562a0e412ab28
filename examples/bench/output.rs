//! Writing the benchmark's files: CSV, JSON, the Markdown report with its ratios, the plots and
//! the contact sheets.

use crate::cli::{BenchArgs, Flags};
use crate::common::files::{write_csv, write_json};
use crate::common::Provenance;
use crate::sweep::{BoxError, Results, Row};
use layered_ao::ao::{AoMethod, Preset};
use serde::Serialize;
use std::fmt::Write as _;

pub fn write_all(args: &BenchArgs, results: &Results) -> Result<(), BoxError> {
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let pareto = pareto_flags(&results.rows);
    let records = || results.rows.iter().zip(&pareto).map(|(r, &p)| Record::of(r, p));
    write_csv(&args.out.join("results.csv"), records())?;
    let file = ResultsFile {
        provenance: &results.provenance,
        frames_timed: args.frames,
        warmup_frames: args.warmup,
        reference_rays_per_pixel: results.reference_rays,
        quick: args.quick,
        validation_messages: results.validation_messages,
        rows: records().collect(),
        config: &args.flags,
    };
    write_json(&args.out.join("results.json"), &file)?;
    let md = markdown(args, results);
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
    pub method: AoMethod,
    pub preset: Preset,
    pub layers_requested: u32,
    pub layers_used: u32,
    pub resolution: &'r str,
    pub width: u32,
    pub height: u32,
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
}

impl<'r> Record<'r> {
    fn of(r: &'r Row, pareto: bool) -> Self {
        let m = &r.metrics;
        Self {
            scene: &r.scene,
            method: r.method,
            preset: r.preset,
            layers_requested: r.layers_requested,
            layers_used: r.layers_used,
            resolution: r.resolution,
            width: r.width,
            height: r.height,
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
        }
    }
}

/// results.json: where the run was made, how it measured, every configuration, and the flags
/// under `config` (what `--config` reads back).
#[derive(Serialize)]
struct ResultsFile<'r> {
    #[serde(flatten)]
    provenance: &'r Provenance,
    frames_timed: usize,
    warmup_frames: usize,
    reference_rays_per_pixel: u32,
    quick: bool,
    validation_messages: Option<u64>,
    rows: Vec<Record<'r>>,
    config: &'r Flags,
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

fn markdown(args: &BenchArgs, results: &Results) -> String {
    let pareto = pareto_flags(&results.rows);
    let mut md = String::new();
    let _ = writeln!(md, "# layered-ao benchmark\n");
    let _ = writeln!(
        md,
        "Device: {}. Size {}x{}. GPU times are medians of {} timed frames after {} warm-up frames, from \
         timestamp queries{}. Error is against the ray-traced k_A with {} rays per pixel. `*` marks the \
         Pareto front (per scene, total time vs RMSE).\n",
        results.provenance.device,
        args.width,
        args.height,
        args.frames,
        args.warmup,
        if args.quick {
            " (quick mode: too few frames for a stable median)"
        } else {
            ""
        },
        results.reference_rays
    );
    for scene in &results.scenes {
        let _ = writeln!(
            md,
            "## {} (reference mean standard error {:.4})\n",
            scene.name, scene.reference.mean_stderr
        );
        let _ = writeln!(
            md,
            "| method | preset | K | used | res | G-buffer ms | AO ms | total ms | floor ms | AO/floor | RMSE | edge RMSE | bias | memory KiB |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        for (r, on_front) in results
            .rows
            .iter()
            .zip(&pareto)
            .filter(|(r, _)| r.scene == scene.name)
        {
            let m = &r.metrics;
            let _ = writeln!(
                md,
                "| {}{} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.4} | {} | {:+.4} | {:.0} |",
                r.method.name(),
                if *on_front { " *" } else { "" },
                r.preset.name(),
                r.layers_requested,
                r.layers_used,
                r.resolution,
                r.gbuffer_ms,
                r.ao_ms,
                r.total_ms(),
                r.floor_ms,
                r.ao_ms / r.floor_ms,
                m.rmse,
                m.edge_rmse.map_or("-".to_string(), |e| format!("{e:.4}")),
                m.bias,
                r.memory_bytes as f64 / 1024.0
            );
        }
        md.push('\n');
    }
    md.push_str(&ratios(results));
    md.push('\n');
    md.push_str(&crate::summary::markdown(results, geo_mean));
    md
}

/// Geometric mean of positive values (ratios average multiplicatively).
fn geo_mean(values: &[f64]) -> Option<f64> {
    let v: Vec<f64> = values
        .iter()
        .copied()
        .filter(|x| x.is_finite() && *x > 0.0)
        .collect();
    (!v.is_empty()).then(|| (v.iter().map(|x| x.ln()).sum::<f64>() / v.len() as f64).exp())
}

fn find<'r>(rows: &'r [Row], scene: &str, m: AoMethod, p: Preset, k: u32) -> Option<&'r Row> {
    find_res(rows, scene, m, p, k, "full")
}

fn find_res<'r>(rows: &'r [Row], scene: &str, m: AoMethod, p: Preset, k: u32, res: &str) -> Option<&'r Row> {
    rows.iter().find(|r| {
        r.scene == scene && r.method == m && r.preset == p && r.layers_requested == k && r.resolution == res
    })
}

/// The ratios the report states outright, all from this run: K=4 over K=1 (time and error),
/// time per preset step, and AO time over the fetch floor. Each is the geometric mean over the
/// scenes (and presets where stated).
fn ratios(results: &Results) -> String {
    let rows = &results.rows;
    let mut md = String::from("## Ratios (geometric means over scenes, same run)\n\n");
    let ks: Vec<u32> = {
        let mut k: Vec<u32> = rows.iter().map(|r| r.layers_requested).collect();
        k.sort_unstable();
        k.dedup();
        k
    };
    let methods: Vec<AoMethod> = AoMethod::ALL
        .into_iter()
        .filter(|m| rows.iter().any(|r| r.method == *m))
        .collect();
    let presets: Vec<Preset> = Preset::ALL
        .into_iter()
        .filter(|p| rows.iter().any(|r| r.preset == *p))
        .collect();
    if let (Some(&k_lo), Some(&k_hi)) = (ks.first(), ks.last()) {
        if k_hi > k_lo {
            let _ = writeln!(md, "| method | K={k_hi}/K={k_lo} total time | K={k_hi}/K={k_lo} AO time | K={k_hi}/K={k_lo} RMSE |");
            let _ = writeln!(md, "|---|---|---|---|");
            for &m in &methods {
                let (mut t, mut a, mut e) = (Vec::new(), Vec::new(), Vec::new());
                for s in &results.scenes {
                    for &p in &presets {
                        if let (Some(lo), Some(hi)) =
                            (find(rows, &s.name, m, p, k_lo), find(rows, &s.name, m, p, k_hi))
                        {
                            t.push(hi.total_ms() / lo.total_ms());
                            a.push(hi.ao_ms / lo.ao_ms);
                            e.push(hi.metrics.rmse / lo.metrics.rmse);
                        }
                    }
                }
                let f = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:.2}"));
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {} |",
                    m.name(),
                    f(geo_mean(&t)),
                    f(geo_mean(&a)),
                    f(geo_mean(&e))
                );
            }
            md.push('\n');
        }
    }
    if presets.len() > 1 {
        let _ = writeln!(
            md,
            "AO time per preset step (next preset / previous, all layer counts):\n"
        );
        let _ = writeln!(
            md,
            "| method | {} |",
            presets
                .windows(2)
                .map(|w| format!("{}/{}", w[1].name(), w[0].name()))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(md, "|---|{}", "---|".repeat(presets.len() - 1));
        for &m in &methods {
            let cells: Vec<String> = presets
                .windows(2)
                .map(|w| {
                    let v: Vec<f64> = rows
                        .iter()
                        .filter(|r| r.method == m && r.preset == w[0])
                        .filter_map(|lo| {
                            find(rows, &lo.scene, m, w[1], lo.layers_requested).map(|hi| hi.ao_ms / lo.ao_ms)
                        })
                        .collect();
                    geo_mean(&v).map_or("-".into(), |x| format!("{x:.2}"))
                })
                .collect();
            let _ = writeln!(md, "| {} | {} |", m.name(), cells.join(" | "));
        }
        md.push('\n');
    }
    let _ = writeln!(
        md,
        "AO time over its fetch floor (same fetches, no AO math), full-resolution configurations \
         (a dual configuration's time is its whole chain; the next table compares it with full \
         resolution):\n"
    );
    let _ = writeln!(md, "| method | AO/floor |");
    let _ = writeln!(md, "|---|---|");
    for &m in &methods {
        let v: Vec<f64> = rows
            .iter()
            .filter(|r| r.method == m && r.resolution == "full")
            .map(|r| r.ao_ms / r.floor_ms)
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} |",
            m.name(),
            geo_mean(&v).map_or("-".into(), |x| format!("{x:.2}"))
        );
    }
    if rows.iter().any(|r| r.resolution == "dual") {
        let _ = writeln!(md, "\nDual over full resolution (same method, preset and K):\n");
        let _ = writeln!(
            md,
            "| method | dual/full AO time | dual/full total time | dual/full RMSE |"
        );
        let _ = writeln!(md, "|---|---|---|---|");
        for &m in &methods {
            let (mut a, mut t, mut e) = (Vec::new(), Vec::new(), Vec::new());
            for d in rows.iter().filter(|r| r.method == m && r.resolution == "dual") {
                if let Some(f) = find_res(rows, &d.scene, m, d.preset, d.layers_requested, "full") {
                    a.push(d.ao_ms / f.ao_ms);
                    t.push(d.total_ms() / f.total_ms());
                    e.push(d.metrics.rmse / f.metrics.rmse);
                }
            }
            let g = |v: &[f64]| geo_mean(v).map_or("-".into(), |x| format!("{x:.2}"));
            let _ = writeln!(md, "| {} | {} | {} | {} |", m.name(), g(&a), g(&t), g(&e));
        }
    }
    md
}
