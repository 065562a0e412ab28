//! The benchmark's pictures: error-against-time plots (all scenes and per scene) and a contact
//! sheet per scene.

use crate::output::pareto_flags;
use crate::summary::scene_means;
use crate::sweep::{BoxError, Results, Row};
use layered_ao::reference::{error_heatmap_rgba8, DEFAULT_HEATMAP_SCALE};
use layered_ao::report::plot::{plot_error_vs_time, PlotPoint};
use layered_ao::report::sheet::{contact_sheet_scaled, SheetTile, TilePixels};
use std::path::Path;

/// Plot size: wide enough for the legend beside the data, labels legible at scale 2.
const PLOT_SIZE_PX: (u32, u32) = (1200, 800);

fn series(r: &Row) -> String {
    if r.resolution == "dual" {
        format!("{} dual", r.method.name())
    } else {
        r.method.name().to_string()
    }
}

fn label(r: &Row) -> String {
    format!("{} {} K{}", r.method.name(), r.preset.name(), r.layers_requested)
}

pub fn write_pictures(dir: &Path, results: &Results) -> Result<(), BoxError> {
    // Per scene: every configuration, with the per-scene Pareto front.
    let pareto = pareto_flags(&results.rows);
    for scene in &results.scenes {
        let points: Vec<PlotPoint> = results
            .rows
            .iter()
            .zip(&pareto)
            .filter(|(r, _)| r.scene == scene.name)
            .map(|(r, p)| PlotPoint {
                series: series(r),
                marker: r.layers_requested,
                label: label(r),
                x_ms: r.total_ms(),
                y_rmse: r.metrics.rmse,
                pareto: *p,
            })
            .collect();
        let title = format!("{}: RMSE against GPU time", scene.name);
        plot_error_vs_time(&points, &title, PLOT_SIZE_PX.0, PLOT_SIZE_PX.1)
            .save_png(&dir.join(format!("plot_{}.png", scene.name)))?;
        write_sheet(dir, scene)?;
    }
    // All scenes: each configuration's mean time and mean RMSE over the scenes.
    let points: Vec<PlotPoint> = scene_means(&results.rows)
        .iter()
        .map(|m| PlotPoint {
            series: series(m.row),
            marker: m.row.layers_requested,
            label: label(m.row),
            x_ms: m.total_ms,
            y_rmse: m.rmse,
            pareto: m.on_front,
        })
        .collect();
    let title = format!("Mean over {} scenes: RMSE against GPU time", results.scenes.len());
    plot_error_vs_time(&points, &title, PLOT_SIZE_PX.0, PLOT_SIZE_PX.1).save_png(&dir.join("plot.png"))?;
    Ok(())
}

fn write_sheet(dir: &Path, scene: &crate::sweep::SceneResult) -> Result<(), BoxError> {
    let r = &scene.reference;
    let mut tiles = vec![SheetTile {
        label: "reference".into(),
        pixels: TilePixels::Gray(r.ao.clone()),
        width: r.width,
        height: r.height,
    }];
    for (name, ao) in &scene.images {
        tiles.push(SheetTile {
            label: name.clone(),
            pixels: TilePixels::Gray(ao.clone()),
            width: r.width,
            height: r.height,
        });
        let heat = error_heatmap_rgba8(ao, r, DEFAULT_HEATMAP_SCALE)?;
        tiles.push(SheetTile {
            label: format!("error {name}"),
            pixels: TilePixels::Rgba(heat),
            width: r.width,
            height: r.height,
        });
    }
    let title = format!(
        "{}: reference, AO, error (red too dark, blue too bright, +-{})",
        scene.name, DEFAULT_HEATMAP_SCALE
    );
    // Small benchmark sizes are scaled up so that captions fit and details are visible.
    let scale = (320 / r.width.max(1)).clamp(1, 8);
    contact_sheet_scaled(&title, &tiles, 4, scale)
        .save_png(&dir.join(format!("sheet_{}.png", scene.name)))?;
    Ok(())
}
