//! The accuracy targets of a corpus set (tuning or held-out), checked on this run's rows so
//! that the report states them: the best configuration's PSNR per scene, Crytek SSAO with
//! layers against without, what layers buy hbao and gtao on the thin structures, and dual
//! resolution against full per family. A view is one camera of a scene (`scene/camera`).

use crate::summary::{config_name, same_config};
use crate::sweep::Row;
use crate::tables::{find_res, geo_mean};
use layered_ao::ao::AoMethod;
use std::fmt::Write as _;

/// PSNR the best configuration of every scene reaches (RMSE 0.04).
const BEST_PSNR_DB: f64 = 28.0;
/// hbao and gtao with K = 4 at most this fraction of K = 1's RMSE on the thin family.
const THIN_K4_RATIO: f64 = 0.7;
/// Dual resolution's RMSE at most this multiple of full resolution's, per family and overall.
const DUAL_RMSE_RATIO: f64 = 1.1;

fn scene_of(view: &str) -> &str {
    view.split('/').next().unwrap_or(view)
}

/// One RMSE over several views: the root of their pixel-weighted mean squared error.
fn pooled_rmse(rows: &[&Row]) -> f64 {
    let px: f64 = rows.iter().map(|r| r.metrics.pixels as f64).sum();
    let se: f64 = rows
        .iter()
        .map(|r| r.metrics.rmse * r.metrics.rmse * r.metrics.pixels as f64)
        .sum();
    (se / px.max(1.0)).sqrt()
}

pub fn markdown(rows: &[Row]) -> String {
    if rows.iter().all(|r| r.set == "builtin") {
        return String::new();
    }
    let mut md = String::from("\n### Corpus targets, from this run\n\n");
    md.push_str(&best_per_scene(rows));
    md.push_str(&layers_help(rows));
    md.push_str(&dual_per_family(rows));
    md
}

/// Per scene, the configuration with the lowest RMSE over all its views.
fn best_per_scene(rows: &[Row]) -> String {
    let mut scenes: Vec<(&str, &str)> = rows.iter().map(|r| (scene_of(&r.scene), r.family)).collect();
    scenes.dedup();
    let mut md = format!(
        "Best configuration per scene (RMSE over all its views; PSNR = 20 log10(1 / RMSE)), target \
         >= {BEST_PSNR_DB} dB:\n\n| scene | family | best configuration | RMSE | PSNR dB | worst view RMSE |\n|---|---|---|---|---|---|\n"
    );
    let mut met = 0;
    for &(scene, family) in &scenes {
        let of_scene: Vec<&Row> = rows.iter().filter(|r| scene_of(&r.scene) == scene).collect();
        let best = of_scene
            .iter()
            .map(|r| {
                let group: Vec<&Row> = of_scene.iter().copied().filter(|o| same_config(o, r)).collect();
                let worst = group.iter().map(|o| o.metrics.rmse).fold(0.0, f64::max);
                (pooled_rmse(&group), worst, *r)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let Some((rmse, worst, r)) = best else { continue };
        let psnr = -20.0 * rmse.log10();
        met += (psnr >= BEST_PSNR_DB) as usize;
        let _ = writeln!(
            md,
            "| {scene} | {family} | {} | {rmse:.4} | {psnr:.1} | {worst:.4} |",
            config_name(r)
        );
    }
    let _ = writeln!(
        md,
        "\n{met} of {} scenes reach {BEST_PSNR_DB} dB: {}.\n",
        scenes.len(),
        if met == scenes.len() { "met" } else { "not met" }
    );
    md
}

/// Crytek SSAO's K = 4 against K = 1 on every view, and hbao's and gtao's on the thin family,
/// per resolution (dual resolution's terms see the layers differently).
fn layers_help(rows: &[Row]) -> String {
    let mut md: String = ["full", "dual"]
        .iter()
        .map(|res| layers_help_at(rows, res))
        .collect();
    md.push('\n');
    md
}

fn layers_help_at(rows: &[Row], resolution: &str) -> String {
    let mut md = String::new();
    let pairs = |m: AoMethod| -> Vec<(&Row, f64)> {
        rows.iter()
            .filter(|r| r.method == m && r.layers_requested == 4 && r.resolution == resolution)
            .filter_map(|r| {
                find_res(rows, &r.scene, r.method, r.preset, 1, r.resolution)
                    .map(|one| (r, r.metrics.rmse / one.metrics.rmse))
            })
            .collect()
    };
    let ssao = pairs(AoMethod::Ssao);
    if !ssao.is_empty() {
        let worse: Vec<String> = ssao
            .iter()
            .filter(|(_, q)| *q > 1.0)
            .map(|(r, q)| format!("{} ({q:.3}x)", r.scene))
            .collect();
        let _ = writeln!(
            md,
            "- {resolution} resolution, Crytek SSAO K = 4 RMSE <= K = 1 on every view: {} of {} \
             (view, preset) pairs, geometric mean {:.3}x; {}.",
            ssao.len() - worse.len(),
            ssao.len(),
            geo_mean(&ssao.iter().map(|p| p.1).collect::<Vec<_>>()).unwrap_or(f64::NAN),
            if worse.is_empty() {
                "met".to_string()
            } else {
                format!("not met: {}", worse.join(", "))
            }
        );
    }
    for m in [AoMethod::Hbao, AoMethod::Gtao] {
        let thin: Vec<f64> = pairs(m)
            .iter()
            .filter(|(r, _)| r.family == "thin")
            .map(|p| p.1)
            .collect();
        let Some(g) = geo_mean(&thin) else { continue };
        let worst = thin.iter().copied().fold(0.0, f64::max);
        let _ = writeln!(
            md,
            "- {resolution} resolution, {} K = 4 / K = 1 RMSE on the thin family (geometric mean \
             over {} views) at most {THIN_K4_RATIO}: {g:.3}x (worst {worst:.3}x); {}.",
            m.name(),
            thin.len(),
            if g <= THIN_K4_RATIO { "met" } else { "not met" }
        );
    }
    md
}

/// Dual over full resolution per method: RMSE per family and overall, and AO time.
fn dual_per_family(rows: &[Row]) -> String {
    let duals: Vec<(&Row, &Row)> = rows
        .iter()
        .filter(|r| r.resolution == "dual")
        .filter_map(|r| {
            find_res(rows, &r.scene, r.method, r.preset, r.layers_requested, "full").map(|f| (r, f))
        })
        .collect();
    if duals.is_empty() {
        return String::new();
    }
    let mut families: Vec<&str> = rows.iter().map(|r| r.family).collect();
    families.sort_unstable();
    families.dedup();
    let mut md = format!(
        "Dual over full resolution (geometric means over the views' (preset, K) pairs), target RMSE \
         ratio <= {DUAL_RMSE_RATIO} overall and in every family:\n\n| method | {} | all | met? | AO time |\n|---|{}---|---|---|\n",
        families.join(" | "),
        "---|".repeat(families.len())
    );
    for m in AoMethod::ALL {
        let of: Vec<&(&Row, &Row)> = duals.iter().filter(|(d, _)| d.method == m).collect();
        if of.is_empty() {
            continue;
        }
        let ratio = |sel: &dyn Fn(&Row) -> bool| {
            geo_mean(
                &of.iter()
                    .filter(|(d, _)| sel(d))
                    .map(|(d, f)| d.metrics.rmse / f.metrics.rmse)
                    .collect::<Vec<_>>(),
            )
        };
        let per_family: Vec<Option<f64>> = families
            .iter()
            .map(|fam| ratio(&|d: &Row| d.family == *fam))
            .collect();
        let cells: Vec<String> = per_family
            .iter()
            .map(|g| g.map_or("-".into(), |g| format!("{g:.3}")))
            .collect();
        let all = ratio(&|_| true).unwrap_or(f64::NAN);
        let met = all <= DUAL_RMSE_RATIO && per_family.iter().flatten().all(|g| *g <= DUAL_RMSE_RATIO);
        let time =
            geo_mean(&of.iter().map(|(d, f)| d.ao_ms / f.ao_ms).collect::<Vec<_>>()).unwrap_or(f64::NAN);
        let _ = writeln!(
            md,
            "| {} | {} | {all:.3} | {} | {time:.3}x |",
            m.name(),
            cells.join(" | "),
            if met { "met" } else { "not met" }
        );
    }
    md.push('\n');
    md
}
