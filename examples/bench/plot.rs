//! RMSE against GPU time, both axes logarithmic: one colour per method and resolution, one
//! marker per layer count, the Pareto front as a line. Drawn by plotters into PNG (through an
//! RGB buffer that `image` saves) and SVG.

use crate::font;
use crate::sweep::BoxError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One configuration on the plot.
#[derive(Clone, Debug)]
pub struct PlotPoint {
    /// Colour and legend entry: `hbao`, `hbao dual`.
    pub series: String,
    /// Marker: the layer count K.
    pub layers: u32,
    pub x_ms: f64,
    pub y_rmse: f64,
    pub pareto: bool,
}

/// Writes `stem.png` and `stem.svg` of `size_px`.
pub fn write(points: &[PlotPoint], title: &str, stem: &Path, size_px: (u32, u32)) -> Result<(), BoxError> {
    font::ensure()?;
    let (w, h) = size_px;
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size_px).into_drawing_area();
        draw(&root, points, title).map_err(|e| format!("plot {title}: {e}"))?;
        root.present().map_err(|e| format!("plot {title}: {e}"))?;
    }
    let png = stem.with_extension("png");
    image::RgbImage::from_raw(w, h, rgb)
        .ok_or("plot buffer has the wrong size")?
        .save(&png)
        .map_err(|e| format!("cannot write {}: {e}", png.display()))?;
    let svg = stem.with_extension("svg");
    let root = SVGBackend::new(&svg, size_px).into_drawing_area();
    draw(&root, points, title).map_err(|e| format!("plot {title}: {e}"))?;
    root.present()
        .map_err(|e| format!("cannot write {}: {e}", svg.display()))?;
    Ok(())
}

/// A log axis range around `values` with a little room on each side.
fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return 0.1..1.0;
    }
    let (lo, hi) = if hi / lo < 1.5 {
        (lo / 1.25, hi * 1.25)
    } else {
        (lo, hi)
    };
    lo / 1.1..hi * 1.1
}

/// Labelled ticks 1, 2, 5 times a power of ten within `range`; light lines at every integer
/// multiple.
fn ticks(range: &std::ops::Range<f64>) -> (Vec<f64>, Vec<f64>) {
    let (mut bold, mut light) = (Vec::new(), Vec::new());
    let first = range.start.log10().floor() as i32;
    let last = range.end.log10().ceil() as i32;
    for e in first..=last {
        for m in 1..10 {
            let v = f64::from(m) * 10f64.powi(e);
            if range.contains(&v) {
                if matches!(m, 1 | 2 | 5) {
                    bold.push(v);
                }
                light.push(v);
            }
        }
    }
    (bold, light)
}

/// Series colours, distinct on white (the Tableau 10 palette).
const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Width of the legend beside the chart.
const LEGEND_PX: u32 = 220;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    points: &[PlotPoint],
    title: &str,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let root = root.titled(title, (font::FAMILY, 28))?;
    let (width, _) = root.dim_in_pixel();
    let (area, legend) = root.split_horizontally(width.saturating_sub(LEGEND_PX));
    let x = log_range(points.iter().map(|p| p.x_ms));
    let y = log_range(points.iter().map(|p| p.y_rmse));
    let ((x_bold, x_light), (y_bold, y_light)) = (ticks(&x), ticks(&y));
    let mut chart = ChartBuilder::on(&area)
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(
            x.log_scale().with_key_points(x_bold).with_light_points(x_light),
            y.log_scale().with_key_points(y_bold).with_light_points(y_light),
        )?;
    chart
        .configure_mesh()
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .light_line_style(RGBColor(238, 238, 238))
        .x_desc("GPU time per frame, ms (G-buffer + AO), log scale")
        .y_desc("RMSE against the ray-traced reference, log scale")
        .label_style((font::FAMILY, 16))
        .axis_desc_style((font::FAMILY, 18))
        .draw()?;
    let mut series: Vec<&str> = Vec::new();
    for p in points {
        if !series.contains(&p.series.as_str()) {
            series.push(&p.series);
        }
    }
    // The front, fastest first, under the markers.
    let mut front: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.pareto)
        .map(|p| (p.x_ms, p.y_rmse))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart.draw_series(LineSeries::new(front, BLACK.stroke_width(1)))?;
    for (i, name) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()].to_rgba();
        let mine: Vec<&PlotPoint> = points.iter().filter(|p| p.series == *name).collect();
        chart.draw_series(mine.iter().map(|p| marker(p, colour)))?;
    }
    // The legend: series colours, the front, the markers' layer counts.
    let text = |s: &str, y: i32| Text::new(s.to_string(), (30, y), (font::FAMILY, 16).into_font());
    let mut y = 40;
    for (i, name) in series.iter().enumerate() {
        legend.draw(&Circle::new((14, y + 8), 6, COLOURS[i % COLOURS.len()].filled()))?;
        legend.draw(&text(name, y))?;
        y += 24;
    }
    legend.draw(&PathElement::new([(6, y + 8), (24, y + 8)], BLACK))?;
    legend.draw(&text("Pareto front", y))?;
    y += 40;
    for (k, label) in [(1, "K = 1"), (2, "K = 2"), (4, "K >= 3")] {
        let probe = PlotPoint {
            series: String::new(),
            layers: k,
            x_ms: 0.0,
            y_rmse: 0.0,
            pareto: false,
        };
        legend.draw(&key_marker(&probe, (14, y + 8)))?;
        legend.draw(&text(label, y))?;
        y += 24;
    }
    Ok(())
}

/// A legend's marker in pixel coordinates.
fn key_marker<DB: DrawingBackend>(p: &PlotPoint, at: (i32, i32)) -> DynElement<'static, DB, (i32, i32)> {
    let colour = BLACK.to_rgba();
    match p.layers {
        1 => Circle::new(at, 5, colour.filled()).into_dyn(),
        2 => TriangleMarker::new(at, 7, colour.filled()).into_dyn(),
        _ => Cross::new(at, 6, colour.stroke_width(2)).into_dyn(),
    }
}

/// A tick label with two significant digits: `0.031`, `4.5`, `120`.
fn tick(v: f64) -> String {
    let digits = (1 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

fn marker<DB: DrawingBackend>(p: &PlotPoint, colour: RGBAColor) -> DynElement<'static, DB, (f64, f64)> {
    let at = (p.x_ms, p.y_rmse);
    let style = colour.filled();
    match p.layers {
        1 => Circle::new(at, 5, style).into_dyn(),
        2 => TriangleMarker::new(at, 7, style).into_dyn(),
        _ => Cross::new(at, 6, colour.stroke_width(2)).into_dyn(),
    }
}
