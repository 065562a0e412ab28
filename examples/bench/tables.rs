//! The Markdown report: per set (built-in, tuning, held-out) the geometric means per family,
//! the ratios, the summary with its targets, and a table per view.

use crate::cli::BenchArgs;
use crate::output::pareto_flags;
use crate::summary::same_config;
use crate::sweep::{Results, Row, SceneResult};
use layered_ao::ao::{AoMethod, Preset};
use std::fmt::Write as _;

/// The sets in the order they are reported.
pub const SETS: [&str; 3] = ["builtin", "tuning", "held-out"];

pub fn markdown(args: &BenchArgs, results: &Results) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# layered-ao benchmark\n");
    let _ = writeln!(
        md,
        "Device: {}. Size {}x{}, guard band {}. GPU times are medians of {} timed frames after {} \
         warm-up frames, from timestamp queries{}. Error is against the ray-traced k_A with {} rays \
         per pixel. Sweep: {} measured, {} estimated beforehand.\n",
        results.provenance.device,
        args.width,
        args.height,
        args.flags.guard_band,
        args.frames,
        args.warmup,
        if args.quick {
            " (quick mode: too few frames for a stable median)"
        } else {
            ""
        },
        results.reference_rays,
        crate::progress::duration(results.wall_s),
        crate::progress::duration(results.estimate_s),
    );
    for set in SETS {
        let views: Vec<&SceneResult> = results.scenes.iter().filter(|s| s.set == set).collect();
        if views.is_empty() {
            continue;
        }
        let rows: Vec<Row> = results.rows.iter().filter(|r| r.set == set).cloned().collect();
        md.push_str(&set_markdown(set, &rows, &views));
    }
    md
}

fn set_markdown(set: &str, rows: &[Row], views: &[&SceneResult]) -> String {
    let names: Vec<&str> = views.iter().map(|v| v.name.as_str()).collect();
    let stderr: Vec<f64> = views.iter().map(|v| f64::from(v.reference.mean_stderr)).collect();
    let mut md = format!(
        "## Set `{set}`: {} views\n\nReference mean standard error: {:.4} (mean over the views; worst \
         {:.4}). Within a family, each configuration's times are geometric means over the \
         family's views; RMSE is given as the mean and the geometric mean (which views with \
         almost no error, such as `plane` for gtao, pull far down).\n\n",
        views.len(),
        stderr.iter().sum::<f64>() / stderr.len().max(1) as f64,
        stderr.iter().copied().fold(0.0, f64::max),
    );
    let mut families: Vec<&str> = views.iter().map(|v| v.family).collect();
    families.dedup();
    families.sort_unstable();
    families.dedup();
    for family in families {
        md.push_str(&family_table(family, rows, views));
    }
    md.push_str(&ratios(rows, &names));
    md.push('\n');
    md.push_str(&crate::summary::markdown(rows, names.len(), geo_mean));
    md.push_str(&crate::corpus_targets::markdown(rows));
    md.push_str(&view_tables(rows, views));
    md.push_str(&directional_tables(rows, views));
    md
}

/// With `--outputs bent-normals|ssdo`: per view, each configuration's bent-normal angle and
/// SSDO error beside its times (`-` where not asked for; ssao has neither).
fn directional_tables(rows: &[Row], views: &[&SceneResult]) -> String {
    if rows.iter().all(|r| r.directional.is_none()) {
        return String::new();
    }
    let mut md = String::from(
        "\n### Bent normals and SSDO\n\nBent normals: angle to the reference's, degrees, over pixels with \
         reference k_A >= 0.02. SSDO: RMSE and PSNR of linear RGB radiance against the reference; \
         baseline: this configuration's k_A times the unoccluded sky, no bounce. `SSDO ms`: the AO \
         stage of a frame that also computes them. ssao reads no normals: it has no directions.\n\n",
    );
    let num = |v: Option<f64>, digits: usize| v.map_or("-".to_string(), |x| format!("{x:.digits$}"));
    for scene in views {
        let _ = writeln!(md, "#### {}\n", scene.name);
        let _ = writeln!(
            md,
            "| method | preset | K | res | AO ms | SSDO ms | bent mean deg | bent p95 deg | SSDO RMSE | SSDO PSNR dB | baseline RMSE | RMSE / baseline |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
        for r in rows.iter().filter(|r| r.scene == scene.name) {
            let head = format!(
                "| {} | {} | {} | {} | {:.2} |",
                r.method.name(),
                r.preset.name(),
                r.layers_requested,
                r.resolution,
                r.ao_ms
            );
            let Some(d) = &r.directional else {
                let _ = writeln!(md, "{head} none (reads no normals) | | | | | | |");
                continue;
            };
            let ratio = d.ssdo_rmse.zip(d.ssdo_baseline_rmse).map(|(a, b)| a / b);
            let _ = writeln!(
                md,
                "{head} {:.2} | {} | {} | {} | {} | {} | {} |",
                d.directional_ao_ms,
                num(d.bent_normal_mean_deg, 2),
                num(d.bent_normal_p95_deg, 2),
                num(d.ssdo_rmse, 4),
                num(d.ssdo_psnr, 1),
                num(d.ssdo_baseline_rmse, 4),
                num(ratio, 3),
            );
        }
        md.push('\n');
    }
    md
}

/// One family's table: each configuration's geometric means over the family's views.
fn family_table(family: &str, rows: &[Row], views: &[&SceneResult]) -> String {
    let names: Vec<&str> = views
        .iter()
        .filter(|v| v.family == family)
        .map(|v| v.name.as_str())
        .collect();
    let mut md = format!(
        "### Family `{family}` ({} views: {})\n\n",
        names.len(),
        names.join(", ")
    );
    let _ = writeln!(
        md,
        "| method | preset | K | res | G-buffer ms | AO ms | total ms | RMSE mean | RMSE geo. mean | PSNR dB | bias |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
    let in_family: Vec<&Row> = rows
        .iter()
        .filter(|r| names.contains(&r.scene.as_str()))
        .collect();
    let mut done: Vec<&Row> = Vec::new();
    for r in &in_family {
        if done.iter().any(|d| same_config(d, r)) {
            continue;
        }
        done.push(r);
        let group: Vec<&&Row> = in_family.iter().filter(|o| same_config(o, r)).collect();
        let g = |f: &dyn Fn(&Row) -> f64| {
            let v: Vec<f64> = group.iter().map(|o| f(o)).collect();
            geo_mean(&v).unwrap_or(f64::NAN)
        };
        let n = group.len() as f64;
        let rmse = group.iter().map(|o| o.metrics.rmse).sum::<f64>() / n;
        let bias = group.iter().map(|o| o.metrics.bias).sum::<f64>() / n;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.4} | {:.4} | {:.1} | {:+.4} |",
            r.method.name(),
            r.preset.name(),
            r.layers_requested,
            r.resolution,
            g(&|o| o.gbuffer_ms),
            g(&|o| o.ao_ms),
            g(&|o| o.total_ms()),
            rmse,
            g(&|o| o.metrics.rmse),
            // PSNR of the mean RMSE (k_A spans 0..1).
            -20.0 * rmse.log10(),
            bias
        );
    }
    md.push('\n');
    md
}

/// A table per view: every configuration, `*` on the view's Pareto front.
fn view_tables(rows: &[Row], views: &[&SceneResult]) -> String {
    let pareto = pareto_flags(rows);
    let mut md =
        String::from("\n### Views\n\n`*` marks the Pareto front (per view, total time vs RMSE).\n\n");
    for scene in views {
        let _ = writeln!(
            md,
            "#### {} ({}, reference mean standard error {:.4})\n",
            scene.name, scene.family, scene.reference.mean_stderr
        );
        let _ = writeln!(
            md,
            "| method | preset | K | used | res | G-buffer ms | AO ms | total ms | floor ms | AO/floor | RMSE | edge RMSE | bias | memory KiB |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        for (r, on_front) in rows.iter().zip(&pareto).filter(|(r, _)| r.scene == scene.name) {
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
    md
}

/// Geometric mean of positive values (ratios average multiplicatively).
pub fn geo_mean(values: &[f64]) -> Option<f64> {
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

pub fn find_res<'r>(
    rows: &'r [Row],
    scene: &str,
    m: AoMethod,
    p: Preset,
    k: u32,
    res: &str,
) -> Option<&'r Row> {
    rows.iter().find(|r| {
        r.scene == scene && r.method == m && r.preset == p && r.layers_requested == k && r.resolution == res
    })
}

/// The ratios the report states outright, all from this run: K=4 over K=1 (time and error),
/// time per preset step, and AO time over the fetch floor. Each is the geometric mean over the
/// scenes (and presets where stated).
fn ratios(rows: &[Row], views: &[&str]) -> String {
    let mut md = String::from("### Ratios (geometric means over the set's views, same run)\n\n");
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
                for s in views {
                    for &p in &presets {
                        if let (Some(lo), Some(hi)) = (find(rows, s, m, p, k_lo), find(rows, s, m, p, k_hi)) {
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
