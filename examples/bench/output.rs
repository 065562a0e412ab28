//! Writing the benchmark's files: CSV, JSON, the Markdown report with its ratios, the plots and
//! the contact sheets.

use crate::args::BenchArgs;
use crate::sweep::{BoxError, Results, Row};
use layered_ao::ao::{AoMethod, Preset};
use layered_ao::json::Json;
use std::fmt::Write as _;
use std::path::Path;

pub fn write_all(args: &BenchArgs, results: &Results) -> Result<(), BoxError> {
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    write(&args.out.join("results.csv"), &csv(results))?;
    write(&args.out.join("results.json"), &json(args, results).to_pretty())?;
    let md = markdown(args, results);
    write(&args.out.join("results.md"), &md)?;
    crate::pictures::write_pictures(&args.out, results)?;
    print!("{md}");
    eprintln!("bench: wrote {}", args.out.display());
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<(), BoxError> {
    std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()).into())
}

const CSV_HEADER: &str =
    "scene,method,preset,layers_requested,layers_used,resolution,width,height,directions,steps,\
gbuffer_ms,ao_ms,total_ms,floor_ms,ao_over_floor,memory_bytes,rmse,mae,bias,psnr,p95,edge_rmse,pareto";

fn csv(results: &Results) -> String {
    let pareto = pareto_flags(&results.rows);
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for (r, on_front) in results.rows.iter().zip(pareto) {
        let m = &r.metrics;
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.3},{},{:.6},{:.6},{:.6},{:.3},{:.6},{},{}",
            r.scene,
            r.method.name(),
            r.preset.name(),
            r.layers_requested,
            r.layers_used,
            r.resolution,
            r.width,
            r.height,
            r.directions,
            r.steps,
            r.gbuffer_ms,
            r.ao_ms,
            r.total_ms(),
            r.floor_ms,
            r.ao_ms / r.floor_ms,
            r.memory_bytes,
            m.rmse,
            m.mae,
            m.bias,
            m.psnr,
            m.p95,
            m.edge_rmse.map_or("".to_string(), |e| format!("{e:.6}")),
            on_front
        );
    }
    out
}

fn json(args: &BenchArgs, results: &Results) -> Json {
    let pareto = pareto_flags(&results.rows);
    let rows = results
        .rows
        .iter()
        .zip(pareto)
        .map(|(r, on_front)| {
            let m = &r.metrics;
            Json::object([
                ("scene", Json::str(&r.scene)),
                ("method", Json::str(r.method.name())),
                ("preset", Json::str(r.preset.name())),
                ("layers_requested", Json::uint(r.layers_requested)),
                ("layers_used", Json::uint(r.layers_used)),
                ("resolution", Json::str(r.resolution)),
                ("width", Json::uint(r.width)),
                ("height", Json::uint(r.height)),
                ("directions", Json::uint(r.directions)),
                ("steps", Json::uint(r.steps)),
                (
                    "timings_ms",
                    Json::object([
                        ("gbuffer", Json::Num(r.gbuffer_ms)),
                        ("ao", Json::Num(r.ao_ms)),
                        ("total", Json::Num(r.total_ms())),
                        ("fetch_floor", Json::Num(r.floor_ms)),
                    ]),
                ),
                ("memory_bytes", Json::uint(r.memory_bytes)),
                (
                    "error",
                    Json::object([
                        ("rmse", Json::Num(m.rmse)),
                        ("mae", Json::Num(m.mae)),
                        ("bias", Json::Num(m.bias)),
                        ("psnr", Json::Num(m.psnr)),
                        ("p95", Json::Num(m.p95)),
                        ("edge_rmse", m.edge_rmse.map_or(Json::Null, Json::Num)),
                    ]),
                ),
                ("pareto", Json::Bool(on_front)),
            ])
        })
        .collect();
    Json::object([
        ("device", Json::str(&results.device)),
        ("frames_timed", Json::uint(args.frames as u64)),
        ("warmup_frames", Json::uint(args.warmup as u64)),
        ("reference_rays_per_pixel", Json::uint(results.reference_rays)),
        ("quick", Json::Bool(args.quick)),
        (
            "validation_messages",
            results.validation_messages.map_or(Json::Null, Json::uint),
        ),
        ("rows", Json::Array(rows)),
    ])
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
        results.device,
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
