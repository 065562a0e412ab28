//! The benchmark's pictures: per set, each configuration's mean over the set's views (RMSE
//! against GPU time, PNG and SVG); per view, its configurations' plot and a contact sheet.

use crate::directional::tone_map;
use crate::output::pareto_flags;
use crate::plot::{self, PlotPoint};
use crate::scenes::file_stem;
use crate::sheet::{self, Tile};
use crate::summary::scene_means;
use crate::sweep::{BoxError, Results, Row, SceneResult};
use crate::tables::SETS;
use layered_ao::reference::{error_heatmap_rgba8, DEFAULT_HEATMAP_SCALE};
use std::path::Path;

/// Plot size: wide enough for the legend beside the data, labels legible.
pub const PLOT_SIZE_PX: (u32, u32) = (1200, 800);

fn series(r: &Row) -> String {
    if r.resolution == "dual" {
        format!("{} dual", r.method.name())
    } else {
        r.method.name().to_string()
    }
}

pub fn write_pictures(dir: &Path, results: &Results) -> Result<(), BoxError> {
    // Per view: every configuration, with the view's Pareto front.
    let pareto = pareto_flags(&results.rows);
    for scene in &results.scenes {
        let points: Vec<PlotPoint> = results
            .rows
            .iter()
            .zip(&pareto)
            .filter(|(r, _)| r.scene == scene.name)
            .map(|(r, p)| PlotPoint {
                series: series(r),
                layers: r.layers_requested,
                x_ms: r.total_ms(),
                y_rmse: r.metrics.rmse,
                pareto: *p,
            })
            .collect();
        let title = format!("{} ({}): RMSE against GPU time", scene.name, scene.set);
        let stem = dir.join(format!("plot_{}", file_stem(&scene.name)));
        plot::write(&points, &title, &stem, PLOT_SIZE_PX)?;
        write_sheet(dir, scene)?;
        write_ssdo_sheet(dir, scene)?;
    }
    // Per set: each configuration's mean time and mean RMSE over the set's views.
    for set in SETS {
        let rows: Vec<Row> = results.rows.iter().filter(|r| r.set == set).cloned().collect();
        if rows.is_empty() {
            continue;
        }
        let views = results.scenes.iter().filter(|s| s.set == set).count();
        let points: Vec<PlotPoint> = scene_means(&rows)
            .iter()
            .map(|m| PlotPoint {
                series: series(m.row),
                layers: m.row.layers_requested,
                x_ms: m.total_ms,
                y_rmse: m.rmse,
                pareto: m.on_front,
            })
            .collect();
        let title = format!("Set {set}, mean over {views} views: RMSE against GPU time");
        plot::write(&points, &title, &dir.join(format!("plot_{set}")), PLOT_SIZE_PX)?;
    }
    Ok(())
}

fn write_sheet(dir: &Path, scene: &SceneResult) -> Result<(), BoxError> {
    let r = &scene.reference;
    let (w, h) = (r.width, r.height);
    let mut tiles = vec![Tile::gray("reference".into(), &r.ao, w, h)?];
    for (name, ao) in &scene.images {
        tiles.push(Tile::gray(name.clone(), ao, w, h)?);
        let heat = error_heatmap_rgba8(ao, r, DEFAULT_HEATMAP_SCALE)?;
        tiles.push(Tile::rgba(format!("error {name}"), &heat, w, h)?);
    }
    let title = format!(
        "{}: reference, AO, error (red too dark, blue too bright, +-{})",
        scene.name, DEFAULT_HEATMAP_SCALE
    );
    // Small benchmark sizes are scaled up so that captions fit and details are visible.
    let scale = (320 / w.max(1)).clamp(1, 8);
    let path = dir.join(format!("sheet_{}.png", file_stem(&scene.name)));
    sheet::write(&path, &title, &tiles, 4, scale)
}

/// `ssdo_<view>.png`: the SSDO radiance of one configuration, the reference's and the AO-only
/// baseline's, tone-mapped alike ([`crate::directional::tone_map`]).
fn write_ssdo_sheet(dir: &Path, scene: &SceneResult) -> Result<(), BoxError> {
    let Some((reference, images)) = &scene.ssdo else {
        return Ok(());
    };
    let (w, h) = (scene.reference.width, scene.reference.height);
    let tile = |label: String, values: &[glam::Vec3]| Tile::rgb(label, &tone_map(values), w, h);
    let tiles = [
        tile(format!("SSDO {}", images.label), &images.ssdo)?,
        tile("reference".into(), reference)?,
        tile("AO-only baseline".into(), &images.baseline)?,
    ];
    let title = format!(
        "{}: SSDO, reference, AO-only baseline (x/(1+x), sRGB)",
        scene.name
    );
    let scale = (320 / w.max(1)).clamp(1, 8);
    let path = dir.join(format!("ssdo_{}.png", file_stem(&scene.name)));
    sheet::write(&path, &title, &tiles, 3, scale)
}
