//! The summary of a set: each configuration's mean over the set's views, the Pareto front of those
//! means, and the benchmark's two targets checked on this run's numbers (so the report states
//! them, not a person reading the tables).

use crate::sweep::Row;
use layered_ao::ao::AoMethod;
use std::fmt::Write as _;

/// Which of `points` (time, error) no other point dominates (at least as fast and as accurate,
/// strictly better in one). Quadratic: a sweep has a few hundred configurations.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<bool> {
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let dominates = |a: &(f64, f64), b: &(f64, f64)| a.0 <= b.0 && a.1 <= b.1 && (a.0 < b.0 || a.1 < b.1);
    points
        .iter()
        .map(|p| finite(p) && !points.iter().any(|q| finite(q) && dominates(q, p)))
        .collect()
}

/// The fetch-floor target: each method's AO time at most this multiple of its floor.
const FLOOR_TARGET: f64 = 1.5;

/// One configuration (method, preset, K, resolution) averaged over the scenes that ran it.
pub struct MeanConfig<'r> {
    /// The configuration's first row (for its method, preset, K and resolution).
    pub row: &'r Row,
    pub gbuffer_ms: f64,
    pub ao_ms: f64,
    pub total_ms: f64,
    pub rmse: f64,
    /// Mean over the scenes that have an edge band.
    pub edge_rmse: Option<f64>,
    pub on_front: bool,
}

/// A configuration's name in the report: method, preset, K and resolution.
pub fn config_name(r: &Row) -> String {
    format!(
        "{} {} K={} {}",
        r.method.name(),
        r.preset.name(),
        r.layers_requested,
        r.resolution
    )
}

impl MeanConfig<'_> {
    fn name(&self) -> String {
        config_name(self.row)
    }

    fn multi_layer(&self) -> bool {
        self.row.layers_requested > 1
    }
}

pub fn same_config(a: &Row, b: &Row) -> bool {
    a.method == b.method
        && a.preset == b.preset
        && a.layers_requested == b.layers_requested
        && a.resolution == b.resolution
}

/// Every configuration's means over the scenes, in the run's order, with the Pareto front of
/// (mean total time, mean RMSE) marked.
pub fn scene_means(rows: &[Row]) -> Vec<MeanConfig<'_>> {
    let mut means: Vec<MeanConfig<'_>> = Vec::new();
    for r in rows {
        if means.iter().any(|m| same_config(m.row, r)) {
            continue;
        }
        let group: Vec<&Row> = rows.iter().filter(|o| same_config(o, r)).collect();
        let n = group.len() as f64;
        let mean = |f: &dyn Fn(&Row) -> f64| group.iter().map(|o| f(o)).sum::<f64>() / n;
        let edges: Vec<f64> = group.iter().filter_map(|o| o.metrics.edge_rmse).collect();
        means.push(MeanConfig {
            row: r,
            gbuffer_ms: mean(&|o| o.gbuffer_ms),
            ao_ms: mean(&|o| o.ao_ms),
            total_ms: mean(&|o| o.total_ms()),
            rmse: mean(&|o| o.metrics.rmse),
            edge_rmse: (!edges.is_empty()).then(|| edges.iter().sum::<f64>() / edges.len() as f64),
            on_front: false,
        });
    }
    let front = pareto_front(&means.iter().map(|m| (m.total_ms, m.rmse)).collect::<Vec<_>>());
    for (m, on) in means.iter_mut().zip(front) {
        m.on_front = on;
    }
    means
}

/// The Markdown of the summary: the table of means, the front, and the targets.
pub fn markdown(rows: &[Row], views: usize, geo_mean: impl Fn(&[f64]) -> Option<f64>) -> String {
    let means = scene_means(rows);
    let mut md = format!("### Means over the {views} views (`*` = on the Pareto front of the means)\n\n");
    let _ = writeln!(
        md,
        "| method | preset | K | res | G-buffer ms | AO ms | total ms | RMSE | edge RMSE |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    for m in &means {
        let r = m.row;
        let _ = writeln!(
            md,
            "| {}{} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.4} | {} |",
            r.method.name(),
            if m.on_front { " *" } else { "" },
            r.preset.name(),
            r.layers_requested,
            r.resolution,
            m.gbuffer_ms,
            m.ao_ms,
            m.total_ms,
            m.rmse,
            m.edge_rmse.map_or("-".to_string(), |e| format!("{e:.4}"))
        );
    }
    let mut front: Vec<&MeanConfig<'_>> = means.iter().filter(|m| m.on_front).collect();
    front.sort_by(|a, b| a.total_ms.total_cmp(&b.total_ms));
    let listed: Vec<String> = front
        .iter()
        .map(|m| format!("{} ({:.1} ms, RMSE {:.4})", m.name(), m.total_ms, m.rmse))
        .collect();
    let _ = writeln!(
        md,
        "\nPareto front of the means, fastest first: {}.\n",
        listed.join("; ")
    );
    md.push_str(&targets(rows, &means, &front, geo_mean));
    md
}

/// The benchmark's targets, as this run measured them.
fn targets(
    rows: &[Row],
    means: &[MeanConfig<'_>],
    front: &[&MeanConfig<'_>],
    geo_mean: impl Fn(&[f64]) -> Option<f64>,
) -> String {
    let mut md = String::from("### Targets, from this run\n\n");
    // The fetch floor, per method: the geometric mean over the full-resolution configurations
    // and the worst. The floor is the full-resolution kernel's (sweep.rs); a dual configuration's
    // AO time is its whole chain (downsample, two kernels, upsample), which says how dual
    // compares with full resolution (the ratios' own table), not how close a kernel is to its
    // fetches.
    let mut floor_cells = Vec::new();
    let mut floor_met = true;
    for m in AoMethod::ALL {
        let ratios: Vec<f64> = rows
            .iter()
            .filter(|r| r.method == m && r.resolution == "full")
            .map(|r| r.ao_ms / r.floor_ms)
            .collect();
        let Some(g) = geo_mean(&ratios) else { continue };
        let worst = ratios.iter().copied().fold(f64::NAN, f64::max);
        floor_met &= g <= FLOOR_TARGET;
        floor_cells.push(format!("{} {g:.2}x (worst {worst:.2}x)", m.name()));
    }
    let _ = writeln!(
        md,
        "- AO time within {FLOOR_TARGET}x of the fetch floor (geometric mean of each method's \
         full-resolution configurations): {}. {}.",
        floor_cells.join(", "),
        match (floor_cells.is_empty(), floor_met) {
            (true, _) => "Not measured (no full-resolution configuration in this run)",
            (false, true) => "Met",
            (false, false) => "Not met",
        }
    );
    // The front: a K = 1 configuration does a subset of the work of the same configuration with
    // more layers, so below the cheapest multi-layer configuration only single-layer ones exist;
    // what can hold is that from there on every front point is multi-layer.
    let cheapest_multi = means
        .iter()
        .filter(|m| m.multi_layer())
        .min_by(|a, b| a.total_ms.total_cmp(&b.total_ms));
    match cheapest_multi {
        None => {
            let _ = writeln!(md, "- Pareto front: no multi-layer configuration in this run.");
        }
        Some(c) => {
            let below: Vec<String> = front
                .iter()
                .filter(|m| m.total_ms < c.total_ms)
                .map(|m| format!("{} ({:.1} ms)", m.name(), m.total_ms))
                .collect();
            let single_above: Vec<String> = front
                .iter()
                .filter(|m| m.total_ms >= c.total_ms && !m.multi_layer())
                .map(|m| format!("{} ({:.1} ms, RMSE {:.4})", m.name(), m.total_ms, m.rmse))
                .collect();
            let _ = writeln!(
                md,
                "- Pareto front of the means: from the cheapest multi-layer configuration ({}, {:.1} ms) \
                 on, the lowest error at every budget is {}. Below {:.1} ms only single-layer \
                 configurations exist (each is a subset of the work of its multi-layer counterpart); \
                 on the front there: {}.",
                c.name(),
                c.total_ms,
                if single_above.is_empty() {
                    "a multi-layer configuration's".to_string()
                } else {
                    format!("not always multi-layer: single-layer {}", single_above.join("; "))
                },
                c.total_ms,
                if below.is_empty() {
                    "none".to_string()
                } else {
                    below.join("; ")
                }
            );
        }
    }
    md
}
