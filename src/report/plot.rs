//! The benchmark's error-against-time scatter plot.
//!
//! x is GPU time per frame on a log scale (methods span two to three orders of magnitude
//! between a low SSAO preset on half resolution and four-layer GTAO ultra), y is RMSE against
//! the ray-traced reference on a linear scale from 0 (so bar-like comparisons of error stay
//! honest). Colour says the method, marker shape the layer count, and the Pareto front (what
//! is worth running at each time budget) is drawn as a staircase through highlighted markers.
//!
//! Legends sit in their own column right of the axes, so they can never hide a data point.

use super::canvas::{rgb, with_alpha, Canvas, MarkerShape, Rgba, BLACK, WHITE};
use super::font::{draw_text, draw_text_up, text_height, text_width, CAP_HEIGHT};

/// One configuration in the plot.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotPoint {
    /// The method (one colour per distinct series, in order of first appearance).
    pub series: String,
    /// The layer count K; 1, 2 and 4 get distinct shapes (see [`marker_shape`]).
    pub marker: u32,
    /// A short name drawn next to the point when it is on the Pareto front and there is room.
    pub label: String,
    /// GPU time per frame in milliseconds; must be positive and finite to be drawn.
    pub x_ms: f64,
    /// RMSE against the reference; must be finite and not negative to be drawn.
    pub y_rmse: f64,
    /// Whether the point is on the Pareto front; the caller decides, normally with
    /// [`pareto_front`] over the same points.
    pub pareto: bool,
}

/// The X-axis title.
pub const X_TITLE: &str = "GPU time per frame [ms], log scale";
/// The Y-axis title.
pub const Y_TITLE: &str = "RMSE vs ray-traced k_A";

/// Which points are on the Pareto front when both coordinates are to be minimised.
///
/// A point is on the front when no other point is at least as good in both coordinates and
/// better in one. Exact duplicates do not dominate each other, so all copies of a front point
/// are on it; a point that only ties another in one coordinate and is worse in the other is
/// off. Points with a NaN or infinite coordinate are never on the front and dominate nothing.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<bool> {
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let dominates = |a: &(f64, f64), b: &(f64, f64)| a.0 <= b.0 && a.1 <= b.1 && (a.0 < b.0 || a.1 < b.1);
    // Quadratic, which is fine for a benchmark's few hundred configurations and obviously
    // right about ties.
    points
        .iter()
        .map(|p| finite(p) && !points.iter().any(|q| finite(q) && dominates(q, p)))
        .collect()
}

/// Tick positions of a log axis.
#[derive(Clone, Debug, PartialEq)]
pub struct LogTicks {
    /// Powers of ten within the range.
    pub major: Vec<f64>,
    /// 2..9 times a power of ten within the range.
    pub minor: Vec<f64>,
}

/// `k * 10^e`, computed so that it is the f64 nearest the decimal value (0.3, not
/// 0.30000000000000004), which keeps tick labels short.
fn decimal(k: f64, e: i32) -> f64 {
    if e >= 0 {
        k * 10f64.powi(e)
    } else {
        k / 10f64.powi(-e)
    }
}

/// The ticks of a log axis covering `lo..=hi` (both positive; empty otherwise).
pub fn log_ticks(lo: f64, hi: f64) -> LogTicks {
    let mut ticks = LogTicks {
        major: Vec::new(),
        minor: Vec::new(),
    };
    if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
        return ticks;
    }
    // A tick exactly at an end counts as inside, whatever rounding log10 does.
    let inside = |v: f64| v >= lo * (1.0 - 1e-12) && v <= hi * (1.0 + 1e-12);
    let (e0, e1) = (lo.log10().floor() as i32 - 1, hi.log10().ceil() as i32 + 1);
    for e in e0..=e1 {
        if inside(decimal(1.0, e)) {
            ticks.major.push(decimal(1.0, e));
        }
        for k in 2..=9 {
            let v = decimal(f64::from(k), e);
            if inside(v) {
                ticks.minor.push(v);
            }
        }
    }
    ticks
}

/// Ticks of a linear axis from 0 to at least `max`, 1-2-5 steps, about five intervals. A
/// `max` that is not a positive finite number gives 0..1.
pub fn linear_ticks(max: f64) -> Vec<f64> {
    let max = if max > 0.0 && max.is_finite() { max } else { 1.0 };
    let step = nice_step(max / 5.0);
    // The small slack keeps an exact multiple (0.1 with a step of 0.02) from adding a tick.
    let n = (max / step - 1e-9).ceil().max(1.0) as i32;
    (0..=n).map(|i| step_value(i, step)).collect()
}

/// The nearest of 1, 2, 5 times a power of ten at or above `raw`.
fn nice_step(raw: f64) -> f64 {
    let e = raw.log10().floor() as i32;
    let norm = raw / decimal(1.0, e);
    let k = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .find(|&k| norm <= k * (1.0 + 1e-9))
        .unwrap_or(10.0);
    decimal(k, e)
}

/// `i * step` rounded to the step's decimal places, so labels print without float noise.
fn step_value(i: i32, step: f64) -> f64 {
    let places = step_decimals(step);
    let p = 10f64.powi(places as i32);
    (f64::from(i) * step * p).round() / p
}

/// How many decimal places labels of a linear axis with this step need.
fn step_decimals(step: f64) -> usize {
    (-(step.log10() + 1e-9).floor()).max(0.0) as usize
}

/// A short label for a log-axis tick value: plain decimals in the usual range of frame times,
/// exponent notation outside it.
fn log_label(v: f64) -> String {
    if (1e-3..1e5).contains(&v) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The shape for a layer count: 1 circle, 2 square, 4 triangle, 8 cross, anything else a
/// diamond.
pub fn marker_shape(layers: u32) -> MarkerShape {
    match layers {
        1 => MarkerShape::Circle,
        2 => MarkerShape::Square,
        4 => MarkerShape::Triangle,
        8 => MarkerShape::Cross,
        _ => MarkerShape::Diamond,
    }
}

/// The colour of the `index`-th series: the Okabe-Ito colour-blind-safe palette (yellow left
/// out, it vanishes on white), then a few extra, then round again.
pub fn series_colour(index: usize) -> Rgba {
    const PALETTE: [u32; 9] = [
        0x0072B2, 0xD55E00, 0x009E73, 0xCC79A7, 0xE69F00, 0x56B4E9, 0x000000, 0x8C564B, 0x7F7F7F,
    ];
    rgb(PALETTE[index % PALETTE.len()])
}

const GRID_MAJOR: Rgba = [0, 0, 0, 40];
const GRID_MINOR: Rgba = [0, 0, 0, 16];
const AXIS: Rgba = rgb(0x303030);
const FRONT_LINE: Rgba = rgb(0x404040);
const LEGEND_BORDER: Rgba = rgb(0xB0B0B0);
const NOTE: Rgba = rgb(0x905000);

/// The distinct series names in order of first appearance.
fn series_names(points: &[PlotPoint]) -> Vec<&str> {
    let mut names: Vec<&str> = Vec::new();
    for p in points {
        if !names.contains(&p.series.as_str()) {
            names.push(&p.series);
        }
    }
    names
}

/// The distinct layer counts, ascending.
fn layer_counts(points: &[PlotPoint]) -> Vec<u32> {
    let mut k: Vec<u32> = points.iter().map(|p| p.marker).collect();
    k.sort_unstable();
    k.dedup();
    k
}

/// Whether a point can be drawn on a log-x, linear-from-0 y plot.
fn drawable(p: &PlotPoint) -> bool {
    p.x_ms > 0.0 && p.x_ms.is_finite() && p.y_rmse >= 0.0 && p.y_rmse.is_finite()
}

/// Pixel sizes that follow from the text scale.
#[derive(Clone, Copy, Debug)]
struct Metrics {
    /// Text scale of labels; the title is one step larger.
    s: u32,
    /// General padding.
    pad: i32,
    tick: i32,
    /// Marker radius of ordinary points; front points are larger.
    radius: f64,
}

impl Metrics {
    /// Text scale 2 at 1200 x 800 (the benchmark's size), 1 for small plots, at most 4.
    fn for_size(width: u32, height: u32) -> Metrics {
        let s = ((f64::from(width.min(height)) / 400.0).round() as u32).clamp(1, 4);
        let si = s as i32;
        Metrics {
            s,
            pad: 6 * si,
            tick: 4 * si,
            radius: 3.5 * f64::from(s) + 1.5,
        }
    }

    fn text_h(&self) -> i32 {
        text_height(self.s) as i32
    }

    fn cap_h(&self) -> i32 {
        (CAP_HEIGHT * self.s) as i32
    }

    /// Scale of point labels and the note: smaller than the axis labels so they crowd less.
    fn small(&self) -> u32 {
        self.s.saturating_sub(1).max(1)
    }
}

/// A rectangle in pixels, `x0..x1` by `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Rect {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

impl Rect {
    fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    fn contains(&self, o: &Rect) -> bool {
        o.x0 >= self.x0 && o.x1 <= self.x1 && o.y0 >= self.y0 && o.y1 <= self.y1
    }
}

/// The data-to-pixel mapping of the axes.
#[derive(Clone, Copy, Debug)]
struct Axes {
    /// The plotting area; its frame is drawn on its edges.
    frame: Rect,
    /// log10 of the x range.
    lx0: f64,
    lx1: f64,
    /// The top of the y axis (the bottom is 0).
    ytop: f64,
}

impl Axes {
    fn px(&self, x_ms: f64) -> f64 {
        let f = &self.frame;
        f64::from(f.x0) + (x_ms.log10() - self.lx0) / (self.lx1 - self.lx0) * f64::from(f.x1 - f.x0)
    }

    fn py(&self, y: f64) -> f64 {
        let f = &self.frame;
        f64::from(f.y1) - y / self.ytop * f64::from(f.y1 - f.y0)
    }
}

/// The log10 x range shown: the data's, widened to at least a factor of 4 (so some ticks fall
/// inside) and padded by 6% so edge markers are not cut by the frame.
fn x_range(points: &[&PlotPoint]) -> (f64, f64) {
    let logs = points.iter().map(|p| p.x_ms.log10());
    let (mut lo, mut hi) = logs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if lo > hi {
        // No data: 1 to 100 ms.
        (lo, hi) = (0.0, 2.0);
    }
    let min_span = 4f64.log10();
    if hi - lo < min_span {
        let mid = 0.5 * (lo + hi);
        (lo, hi) = (mid - 0.5 * min_span, mid + 0.5 * min_span);
    }
    let pad = 0.06 * (hi - lo);
    (lo - pad, hi + pad)
}

/// The y ticks: 0 to a little above the largest error, so the worst point clears the frame.
fn y_ticks(points: &[&PlotPoint]) -> Vec<f64> {
    let max = points.iter().map(|p| p.y_rmse).fold(0.0, f64::max);
    linear_ticks(if max > 0.0 { max * 1.04 } else { 0.1 })
}

/// Labels of the y ticks, all with the step's decimal places.
fn y_labels(ticks: &[f64]) -> Vec<String> {
    let step = if ticks.len() > 1 { ticks[1] - ticks[0] } else { 1.0 };
    let places = step_decimals(step);
    ticks.iter().map(|v| format!("{v:.places$}")).collect()
}

/// One legend row: a swatch and its text.
enum Swatch {
    /// A series colour, drawn as a short thick bar so it is not mistaken for a marker shape.
    Colour(Rgba),
    /// A layer-count shape, drawn in neutral grey.
    Shape(MarkerShape),
    /// The Pareto front: a bit of the staircase and a highlighted marker.
    Front,
    /// A heading without a swatch.
    Heading,
}

struct LegendRow {
    swatch: Swatch,
    text: String,
}

fn legend_rows(points: &[PlotPoint]) -> Vec<LegendRow> {
    let mut rows = vec![LegendRow {
        swatch: Swatch::Heading,
        text: "Method".into(),
    }];
    for (i, name) in series_names(points).into_iter().enumerate() {
        rows.push(LegendRow {
            swatch: Swatch::Colour(series_colour(i)),
            text: name.to_string(),
        });
    }
    // An empty row between groups, so the headings read as group titles.
    for text in ["", "Layers"] {
        rows.push(LegendRow {
            swatch: Swatch::Heading,
            text: text.into(),
        });
    }
    for k in layer_counts(points) {
        rows.push(LegendRow {
            swatch: Swatch::Shape(marker_shape(k)),
            text: format!("K={k}"),
        });
    }
    if points.iter().any(|p| p.pareto && drawable(p)) {
        rows.push(LegendRow {
            swatch: Swatch::Heading,
            text: String::new(),
        });
        rows.push(LegendRow {
            swatch: Swatch::Front,
            text: "Pareto front".into(),
        });
    }
    rows
}

/// Width of the swatch column of the legend.
fn swatch_width(m: &Metrics) -> i32 {
    (4.0 * m.radius) as i32
}

fn row_height(m: &Metrics) -> i32 {
    m.text_h().max((2.6 * m.radius) as i32) + m.s as i32 * 2
}

/// The legend's size in pixels.
fn legend_size(rows: &[LegendRow], m: &Metrics) -> (i32, i32) {
    let text_w = rows
        .iter()
        .map(|r| text_width(&r.text, m.s) as i32)
        .max()
        .unwrap_or(0);
    let w = m.pad + swatch_width(m) + m.pad + text_w + m.pad;
    let h = m.pad + rows.len() as i32 * row_height(m) + m.pad;
    (w, h)
}

/// Everything about where things go, worked out before anything is drawn.
struct Layout {
    m: Metrics,
    axes: Axes,
    x_ticks: LogTicks,
    y_ticks: Vec<f64>,
    y_labels: Vec<String>,
    legend: Vec<LegendRow>,
    /// Top-left of the legend box.
    legend_at: (i32, i32),
    legend_size: (i32, i32),
    /// How many points could not be drawn.
    skipped: usize,
}

fn layout(points: &[PlotPoint], width: u32, height: u32) -> Layout {
    let m = Metrics::for_size(width, height);
    let shown: Vec<&PlotPoint> = points.iter().filter(|p| drawable(p)).collect();
    let skipped = points.len() - shown.len();
    let (lx0, lx1) = x_range(&shown);
    let y_ticks = y_ticks(&shown);
    let y_labels = y_labels(&y_ticks);
    let legend = legend_rows(points);
    let legend_size = legend_size(&legend, &m);

    let label_w = y_labels
        .iter()
        .map(|l| text_width(l, m.s) as i32)
        .max()
        .unwrap_or(0);
    let th = m.text_h();
    let left = m.pad + th + m.pad + label_w + m.s as i32 * 2 + m.tick;
    let top = m.pad + text_height(m.s + 1) as i32 + m.pad * 2;
    let note_h = if skipped > 0 {
        text_height(m.small()) as i32 + m.pad
    } else {
        0
    };
    let bottom = m.tick + m.s as i32 * 3 + th + m.pad + th + m.pad + note_h;
    let right = m.pad * 2 + legend_size.0 + m.pad;
    let (w, h) = (width as i32, height as i32);
    // A canvas too small for the margins still gets a (tiny) plotting area rather than an
    // inverted one.
    let x1 = (w - right).max(left + 1);
    let y1 = (h - bottom).max(top + 1);
    let frame = Rect {
        x0: left,
        y0: top,
        x1,
        y1,
    };
    let axes = Axes {
        frame,
        lx0,
        lx1,
        ytop: *y_ticks.last().unwrap_or(&1.0),
    };
    Layout {
        m,
        axes,
        x_ticks: log_ticks(10f64.powf(lx0), 10f64.powf(lx1)),
        y_ticks,
        y_labels,
        legend,
        legend_at: (x1 + m.pad * 2, top),
        legend_size,
        skipped,
    }
}

/// Draws `text` centred horizontally on `cx`, top at `y`.
fn text_centred(canvas: &mut Canvas, cx: i32, y: i32, text: &str, colour: Rgba, scale: u32) {
    draw_text(
        canvas,
        cx - text_width(text, scale) as i32 / 2,
        y,
        text,
        colour,
        scale,
    );
}

fn draw_grid(canvas: &mut Canvas, l: &Layout) {
    let f = l.axes.frame;
    for &v in &l.x_ticks.minor {
        let x = l.axes.px(v).round() as i32;
        canvas.line(x, f.y0, x, f.y1, GRID_MINOR, 1);
    }
    for &v in &l.x_ticks.major {
        let x = l.axes.px(v).round() as i32;
        canvas.line(x, f.y0, x, f.y1, GRID_MAJOR, 1);
    }
    for &v in &l.y_ticks[1..] {
        let y = l.axes.py(v).round() as i32;
        canvas.line(f.x0, y, f.x1, y, GRID_MAJOR, 1);
    }
}

/// The mantissa (1..9) of a log-axis tick.
fn mantissa(v: f64) -> u32 {
    (v / decimal(1.0, v.log10().floor() as i32)).round() as u32
}

/// Which x ticks get labels, best first: decades always; 2 and 5 when at most three decades
/// are in view (a reader needs a few values per decade to read a time off); every multiple
/// when fewer than two decades are. Labels that would crowd a better one are dropped later.
fn x_label_order(t: &LogTicks) -> Vec<f64> {
    let mut order = t.major.clone();
    if t.major.len() <= 3 {
        order.extend(t.minor.iter().filter(|&&v| matches!(mantissa(v), 2 | 5)));
    }
    if t.major.len() < 2 {
        order.extend(t.minor.iter().filter(|&&v| !matches!(mantissa(v), 2 | 5)));
    }
    order
}

/// Ticks, tick labels and title of the x axis.
fn draw_x_axis(canvas: &mut Canvas, l: &Layout) {
    let (m, f) = (&l.m, l.axes.frame);
    let ticks = l.x_ticks.major.iter().map(|&v| (v, m.tick));
    for (v, len) in ticks.chain(l.x_ticks.minor.iter().map(|&v| (v, m.tick / 2))) {
        let x = l.axes.px(v).round() as i32;
        canvas.line(x, f.y1, x, f.y1 + len, AXIS, m.s.div_ceil(2));
    }
    let label_y = f.y1 + m.tick + m.s as i32 * 3;
    let mut placed: Vec<Rect> = Vec::new();
    for v in x_label_order(&l.x_ticks) {
        let x = l.axes.px(v).round() as i32;
        let text = log_label(v);
        let w = text_width(&text, m.s) as i32;
        // The box is widened by a padding so neighbouring labels never touch.
        let r = Rect {
            x0: x - w / 2 - m.pad,
            y0: label_y,
            x1: x - w / 2 + w + m.pad,
            y1: label_y + m.text_h(),
        };
        let on_canvas = x - w / 2 >= 0 && x - w / 2 + w <= canvas.width as i32;
        if on_canvas && placed.iter().all(|p| !p.overlaps(&r)) {
            draw_text(canvas, x - w / 2, label_y, &text, AXIS, m.s);
            placed.push(r);
        }
    }
    let title_y = label_y + m.text_h() + m.pad;
    text_centred(canvas, (f.x0 + f.x1) / 2, title_y, X_TITLE, BLACK, m.s);
}

fn draw_y_axis(canvas: &mut Canvas, l: &Layout) {
    let (m, f) = (&l.m, l.axes.frame);
    for (v, text) in l.y_ticks.iter().zip(&l.y_labels) {
        let y = l.axes.py(*v).round() as i32;
        canvas.line(f.x0 - m.tick, y, f.x0, y, AXIS, m.s.div_ceil(2));
        let w = text_width(text, m.s) as i32;
        let x = f.x0 - m.tick - m.s as i32 * 2 - w;
        draw_text(canvas, x, y - m.cap_h() / 2, text, AXIS, m.s);
    }
    let title_w = text_width(Y_TITLE, m.s) as i32;
    let cy = (f.y0 + f.y1) / 2;
    draw_text_up(canvas, m.pad, cy + title_w / 2, Y_TITLE, BLACK, m.s);
}

/// Pixel position of a drawable point.
fn position(l: &Layout, p: &PlotPoint) -> (f64, f64) {
    (l.axes.px(p.x_ms), l.axes.py(p.y_rmse))
}

/// The corners of the staircase through the front: from each front point right to the next
/// one's time, then down to its error, and from the last one right to the frame; that is the
/// best error reachable within each time budget.
fn front_path(l: &Layout, points: &[PlotPoint]) -> Vec<(i32, i32)> {
    let mut front: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.pareto && drawable(p))
        .map(|p| position(l, p))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)));
    let r = |v: f64| v.round() as i32;
    let mut path = Vec::with_capacity(2 * front.len());
    for (i, &(x, y)) in front.iter().enumerate() {
        if i > 0 {
            // The corner: the previous point's error at this point's time.
            let prev_y = path.last().map_or(r(y), |&(_, py)| py);
            path.push((r(x), prev_y));
        }
        path.push((r(x), r(y)));
    }
    if let Some(&(_, y)) = path.last() {
        path.push((l.axes.frame.x1, y));
    }
    path
}

fn draw_front_line(canvas: &mut Canvas, l: &Layout, path: &[(i32, i32)]) {
    for seg in path.windows(2) {
        canvas.line(seg[0].0, seg[0].1, seg[1].0, seg[1].1, FRONT_LINE, l.m.s);
    }
}

/// The boxes the staircase covers, so labels can keep off it.
fn path_boxes(path: &[(i32, i32)], slack: i32) -> impl Iterator<Item = Rect> + '_ {
    path.windows(2).map(move |seg| Rect {
        x0: seg[0].0.min(seg[1].0) - slack,
        y0: seg[0].1.min(seg[1].1) - slack,
        x1: seg[0].0.max(seg[1].0) + slack + 1,
        y1: seg[0].1.max(seg[1].1) + slack + 1,
    })
}

/// A front marker: larger, solid, with a black rim so it stands out from the rest.
fn front_marker(canvas: &mut Canvas, x: f64, y: f64, shape: MarkerShape, radius: f64, colour: Rgba) {
    let rim = (radius * 0.22).max(1.5);
    canvas.marker(x, y, shape, radius, BLACK, true);
    canvas.marker(x, y, shape, radius - rim, colour, true);
}

/// An ordinary marker: a translucent fill (overlapping points stay visible) and a solid rim.
fn plain_marker(canvas: &mut Canvas, x: f64, y: f64, shape: MarkerShape, radius: f64, colour: Rgba) {
    canvas.marker(x, y, shape, radius, with_alpha(colour, 110), true);
    canvas.marker(x, y, shape, radius, colour, false);
}

fn draw_points(canvas: &mut Canvas, l: &Layout, points: &[PlotPoint]) {
    let names = series_names(points);
    let colour_of = |p: &PlotPoint| series_colour(names.iter().position(|n| *n == p.series).unwrap_or(0));
    // Front markers last, so they are on top of anything they overlap.
    for front in [false, true] {
        for p in points.iter().filter(|p| drawable(p) && p.pareto == front) {
            let (x, y) = position(l, p);
            let shape = marker_shape(p.marker);
            if front {
                front_marker(canvas, x, y, shape, l.m.radius * 1.3, colour_of(p));
            } else {
                plain_marker(canvas, x, y, shape, l.m.radius, colour_of(p));
            }
        }
    }
}

/// Labels of front points, each put at the first of a few spots around its marker that is
/// inside the axes and clear of every marker and label already there; a label with no such
/// spot is left out rather than drawn over something.
fn draw_front_labels(canvas: &mut Canvas, l: &Layout, points: &[PlotPoint], path: &[(i32, i32)]) {
    let (m, s) = (&l.m, l.m.small());
    let reach = (l.m.radius * 1.3).ceil() as i32;
    let box_of = |x: f64, y: f64| Rect {
        x0: x as i32 - reach,
        y0: y as i32 - reach,
        x1: x as i32 + reach,
        y1: y as i32 + reach,
    };
    let mut taken: Vec<Rect> = points
        .iter()
        .filter(|p| drawable(p))
        .map(|p| position(l, p))
        .map(|(x, y)| box_of(x, y))
        .collect();
    taken.extend(path_boxes(path, m.s as i32));
    let inner = l.axes.frame;
    for p in points
        .iter()
        .filter(|p| p.pareto && drawable(p) && !p.label.is_empty())
    {
        let (x, y) = position(l, p);
        let (x, y) = (x as i32, y as i32);
        let (w, h) = (text_width(&p.label, s) as i32, text_height(s) as i32);
        let gap = reach + m.s as i32 * 2;
        // Left and below first: nothing lies below-left of the front (such a point would be
        // on it), so those spots are usually free.
        let spots = [
            (x - gap - w, y - h / 2),
            (x - w / 2, y + gap),
            (x - gap - w, y + gap - h / 2),
            (x + gap, y - h / 2),
            (x - w / 2, y - gap - h),
            (x + gap, y - gap - h / 2),
        ];
        let halo = s as i32;
        let rect_at = |(tx, ty): (i32, i32)| Rect {
            x0: tx - halo,
            y0: ty - halo,
            x1: tx + w + halo,
            y1: ty + h + halo,
        };
        let free = spots
            .into_iter()
            .map(rect_at)
            .find(|r| inner.contains(r) && taken.iter().all(|t| !t.overlaps(r)));
        if let Some(r) = free {
            canvas.fill_rect(
                r.x0,
                r.y0,
                (r.x1 - r.x0) as u32,
                (r.y1 - r.y0) as u32,
                [255, 255, 255, 200],
            );
            draw_text(canvas, r.x0 + halo, r.y0 + halo, &p.label, BLACK, s);
            taken.push(r);
        }
    }
}

fn draw_swatch(canvas: &mut Canvas, m: &Metrics, x: i32, cy: i32, swatch: &Swatch) {
    let sw = swatch_width(m);
    let cx = f64::from(x) + f64::from(sw) / 2.0;
    match *swatch {
        Swatch::Colour(c) => {
            let h = (m.radius * 0.9) as u32;
            canvas.fill_rect(x, cy - h as i32 / 2, sw as u32, h, c);
        }
        Swatch::Shape(shape) => plain_marker(canvas, cx, f64::from(cy), shape, m.radius, rgb(0x505050)),
        Swatch::Front => {
            canvas.line(x, cy, x + sw, cy, FRONT_LINE, m.s);
            front_marker(
                canvas,
                cx,
                f64::from(cy),
                MarkerShape::Circle,
                m.radius * 1.3,
                rgb(0xA0A0A0),
            );
        }
        Swatch::Heading => {}
    }
}

fn draw_legend(canvas: &mut Canvas, l: &Layout) {
    let m = &l.m;
    let (x, y) = l.legend_at;
    let (w, h) = l.legend_size;
    canvas.fill_rect(x, y, w as u32, h as u32, WHITE);
    canvas.rect(x, y, w as u32, h as u32, LEGEND_BORDER, 1);
    let rh = row_height(m);
    for (i, row) in l.legend.iter().enumerate() {
        let top = y + m.pad + i as i32 * rh;
        let cy = top + rh / 2;
        let text_y = cy - m.cap_h() / 2;
        if let Swatch::Heading = row.swatch {
            // Headings start at the swatch column so the entries read as indented under them.
            draw_text(canvas, x + m.pad, text_y, &row.text, BLACK, m.s);
        } else {
            draw_swatch(canvas, m, x + m.pad, cy, &row.swatch);
            draw_text(
                canvas,
                x + m.pad * 2 + swatch_width(m),
                text_y,
                &row.text,
                AXIS,
                m.s,
            );
        }
    }
}

/// The note about points that cannot be drawn (a log axis has no place for 0 ms or NaN).
fn draw_note(canvas: &mut Canvas, l: &Layout) {
    if l.skipped == 0 {
        return;
    }
    let s = l.m.small();
    let plural = if l.skipped == 1 { "" } else { "s" };
    let text = format!(
        "{} point{plural} not shown: time <= 0 or not finite, or error not finite",
        l.skipped
    );
    let y = canvas.height as i32 - l.m.pad - text_height(s) as i32;
    draw_text(canvas, l.m.pad, y, &text, NOTE, s);
}

/// Draws the error-against-time scatter plot of `points` on a `width` x `height` canvas.
///
/// Points whose time is not a positive finite number, or whose error is not a finite
/// non-negative number, are left out and counted in a note at the bottom. The front drawn is
/// the points flagged `pareto` (see [`pareto_front`]). Text scale follows the canvas size: 2
/// at 1200 x 800.
pub fn plot_error_vs_time(points: &[PlotPoint], title: &str, width: u32, height: u32) -> Canvas {
    let mut canvas = Canvas::new(width, height, WHITE);
    let l = layout(points, width, height);
    text_centred(&mut canvas, width as i32 / 2, l.m.pad, title, BLACK, l.m.s + 1);
    draw_grid(&mut canvas, &l);
    let f = l.axes.frame;
    canvas.rect(
        f.x0,
        f.y0,
        (f.x1 - f.x0 + 1) as u32,
        (f.y1 - f.y0 + 1) as u32,
        AXIS,
        1,
    );
    draw_x_axis(&mut canvas, &l);
    draw_y_axis(&mut canvas, &l);
    let path = front_path(&l, points);
    draw_front_line(&mut canvas, &l, &path);
    draw_points(&mut canvas, &l, points);
    draw_front_labels(&mut canvas, &l, points, &path);
    draw_legend(&mut canvas, &l);
    draw_note(&mut canvas, &l);
    canvas
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(series: &str, k: u32, x: f64, y: f64) -> PlotPoint {
        PlotPoint {
            series: series.into(),
            marker: k,
            label: format!("{series} K={k}"),
            x_ms: x,
            y_rmse: y,
            pareto: false,
        }
    }

    /// A benchmark-like set with the front flagged by [`pareto_front`].
    fn sample_points() -> Vec<PlotPoint> {
        let mut pts = Vec::new();
        let methods = [
            ("ssao", 1.0, 0.09),
            ("ssao-normal", 1.3, 0.07),
            ("hbao", 2.5, 0.05),
            ("gtao", 3.2, 0.04),
        ];
        for (mi, &(name, cost, err)) in methods.iter().enumerate() {
            for (pi, preset) in ["low", "medium", "high", "ultra"].iter().enumerate() {
                for k in [1u32, 2, 4] {
                    let x = cost * (1.0 + pi as f64 * 1.6) * (0.6 + 0.55 * f64::from(k)) * 1.7;
                    let y = err * (1.0 - 0.12 * pi as f64) * (1.0 - 0.18 * (f64::from(k)).log2())
                        + 0.004 * ((mi * 7 + pi * 3 + k as usize) % 5) as f64;
                    let mut p = point(name, k, x, y);
                    p.label = format!("{name} {preset} K={k}");
                    pts.push(p);
                }
            }
        }
        let front = pareto_front(&pts.iter().map(|p| (p.x_ms, p.y_rmse)).collect::<Vec<_>>());
        for (p, f) in pts.iter_mut().zip(front) {
            p.pareto = f;
        }
        pts
    }

    #[test]
    fn pareto_front_drops_dominated_points() {
        let pts = [(1.0, 0.5), (2.0, 0.3), (3.0, 0.4), (0.5, 1.0), (4.0, 0.1)];
        assert_eq!(pareto_front(&pts), [true, true, false, true, true]);
        assert!(pareto_front(&[]).is_empty());
        assert_eq!(pareto_front(&[(5.0, 5.0)]), [true]);
    }

    #[test]
    fn pareto_front_ties() {
        // Exact duplicates are both on the front.
        assert_eq!(pareto_front(&[(1.0, 1.0), (1.0, 1.0)]), [true, true]);
        // Equal time, worse error: off. Equal error, slower: off.
        assert_eq!(pareto_front(&[(1.0, 1.0), (1.0, 2.0)]), [true, false]);
        assert_eq!(pareto_front(&[(1.0, 1.0), (2.0, 1.0)]), [true, false]);
        // A duplicate of a dominated point is still dominated.
        assert_eq!(
            pareto_front(&[(0.5, 0.5), (1.0, 1.0), (1.0, 1.0)]),
            [true, false, false]
        );
    }

    #[test]
    fn pareto_front_ignores_non_finite_points() {
        let pts = [
            (f64::NAN, 0.0),
            (1.0, 1.0),
            (0.0, f64::NAN),
            (f64::NEG_INFINITY, -1.0),
            (2.0, f64::INFINITY),
        ];
        assert_eq!(pareto_front(&pts), [false, true, false, false, false]);
        assert_eq!(pareto_front(&[(f64::NAN, f64::NAN)]), [false]);
    }

    #[test]
    fn log_ticks_are_decades_and_their_multiples() {
        let t = log_ticks(0.5, 300.0);
        assert_eq!(t.major, [1.0, 10.0, 100.0]);
        assert_eq!(t.minor.first(), Some(&0.5));
        assert_eq!(t.minor.last(), Some(&300.0));
        assert_eq!(t.minor.len(), 5 + 8 + 8 + 2);
        assert!(t.minor.contains(&0.7) && t.minor.contains(&20.0));
        let labels: Vec<String> = t.major.iter().chain(&t.minor).map(|&v| log_label(v)).collect();
        assert!(labels.iter().all(|l| l.len() <= 3), "{labels:?}");
        // Ends exactly on a decade count as inside.
        assert_eq!(log_ticks(1.0, 1000.0).major, [1.0, 10.0, 100.0, 1000.0]);
        assert_eq!(log_ticks(0.001, 0.01).major, [0.001, 0.01]);
        assert_eq!(log_ticks(3.0, 7.0).major, Vec::<f64>::new());
        assert_eq!(log_ticks(3.0, 7.0).minor, [3.0, 4.0, 5.0, 6.0, 7.0]);
        assert_eq!(log_ticks(0.0, 7.0), log_ticks(-1.0, f64::NAN));
        assert_eq!(log_label(1e5), "1e5");
        assert_eq!(log_label(0.0002), "2e-4");
    }

    #[test]
    fn x_labels_prefer_decades_then_twos_and_fives() {
        let wide = x_label_order(&log_ticks(0.05, 3000.0));
        assert_eq!(wide, [0.1, 1.0, 10.0, 100.0, 1000.0]);
        let mid = x_label_order(&log_ticks(1.5, 120.0));
        assert_eq!(mid, [10.0, 100.0, 2.0, 5.0, 20.0, 50.0]);
        let narrow = x_label_order(&log_ticks(3.0, 12.0));
        assert_eq!(narrow, [10.0, 5.0, 3.0, 4.0, 6.0, 7.0, 8.0, 9.0]);
        assert_eq!(mantissa(0.3), 3);
        assert_eq!(mantissa(700.0), 7);
    }

    #[test]
    fn linear_ticks_are_nice() {
        let t = linear_ticks(0.083);
        assert_eq!(t, [0.0, 0.02, 0.04, 0.06, 0.08, 0.1]);
        assert_eq!(linear_ticks(0.1), [0.0, 0.02, 0.04, 0.06, 0.08, 0.1]);
        assert_eq!(linear_ticks(7.0), [0.0, 2.0, 4.0, 6.0, 8.0]);
        assert_eq!(linear_ticks(0.0), [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        assert_eq!(linear_ticks(f64::NAN).len(), 6);
        assert_eq!(y_labels(&linear_ticks(0.083))[1], "0.02");
        assert_eq!(y_labels(&linear_ticks(7.0))[1], "2");
    }

    #[test]
    fn x_range_covers_data_and_some_ticks() {
        let p = [point("a", 1, 0.5, 0.1), point("a", 1, 300.0, 0.1)];
        let refs: Vec<&PlotPoint> = p.iter().collect();
        let (lo, hi) = x_range(&refs);
        assert!(lo < 0.5f64.log10() && hi > 300f64.log10());
        let single = [point("a", 1, 5.0, 0.1)];
        let (lo, hi) = x_range(&single.iter().collect::<Vec<_>>());
        let t = log_ticks(10f64.powf(lo), 10f64.powf(hi));
        assert!(t.major.len() + t.minor.len() >= 2, "{t:?}");
    }

    #[test]
    fn layer_counts_get_distinct_shapes() {
        let shapes: Vec<MarkerShape> = [1, 2, 4, 8, 3].into_iter().map(marker_shape).collect();
        for i in 0..shapes.len() {
            for j in i + 1..shapes.len() {
                assert_ne!(shapes[i], shapes[j]);
            }
        }
    }

    #[test]
    fn rendered_plot_has_its_size_and_draws_inside_the_axes() {
        let pts = sample_points();
        let c = plot_error_vs_time(&pts, "test", 1200, 800);
        assert_eq!((c.width, c.height, c.pixels.len()), (1200, 800, 1200 * 800 * 4));
        let l = layout(&pts, 1200, 800);
        let f = l.axes.frame;
        let inside_ink = (f.y0 + 2..f.y1 - 1)
            .flat_map(|y| (f.x0 + 2..f.x1 - 1).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                c.pixel(x, y)
                    .is_some_and(|p| p[0] < 200 || p[1] < 200 || p[2] < 200)
            })
            .count();
        assert!(inside_ink > 2000, "{inside_ink} dark pixels inside the axes");
        assert!(l.legend_at.0 > f.x1);
        assert!(l.legend_at.0 + l.legend_size.0 <= 1200);
        assert_eq!(l.skipped, 0);
    }

    #[test]
    fn front_markers_sit_at_their_data_positions() {
        // Well apart, so no marker hides another.
        let mut pts = vec![
            point("ssao", 1, 1.0, 0.08),
            point("hbao", 2, 4.0, 0.05),
            point("gtao", 4, 30.0, 0.02),
            point("gtao", 1, 60.0, 0.07),
        ];
        let front = pareto_front(&pts.iter().map(|p| (p.x_ms, p.y_rmse)).collect::<Vec<_>>());
        assert_eq!(front, [true, true, true, false]);
        for (p, f) in pts.iter_mut().zip(front) {
            p.pareto = f;
        }
        let c = plot_error_vs_time(&pts, "positions", 1200, 800);
        let l = layout(&pts, 1200, 800);
        let f = l.axes.frame;
        for (i, p) in pts.iter().enumerate().filter(|(_, p)| p.pareto) {
            let (x, y) = position(&l, p);
            assert_eq!(
                c.pixel(x as i32, y as i32),
                Some(series_colour(i.min(2))),
                "{}",
                p.label
            );
            assert!(f.x0 as f64 <= x && x <= f.x1 as f64 && f.y0 as f64 <= y && y <= f.y1 as f64);
        }
        assert!(l.legend_at.0 > f.x1);
        assert!(l.legend_at.0 + l.legend_size.0 <= 1200);
        assert_eq!(l.skipped, 0);
    }

    #[test]
    fn undrawable_points_are_counted_not_plotted() {
        let mut pts = vec![point("a", 1, 2.0, 0.1), point("a", 2, 4.0, 0.05)];
        pts.push(point("b", 1, 0.0, 0.1));
        pts.push(point("b", 1, f64::NAN, 0.1));
        pts.push(point("b", 4, 3.0, f64::INFINITY));
        pts.push(point("b", 4, -1.0, 0.1));
        let l = layout(&pts, 800, 600);
        assert_eq!(l.skipped, 4);
        let c = plot_error_vs_time(&pts, "skips", 800, 600);
        // The note is drawn in its own colour at the bottom.
        let note_pixels = c.pixels.chunks_exact(4).filter(|p| *p == NOTE).count();
        assert!(note_pixels > 50);
    }

    #[test]
    fn degenerate_plots_do_not_panic() {
        let _ = plot_error_vs_time(&[], "empty", 1200, 800);
        let _ = plot_error_vs_time(&sample_points(), "tiny", 40, 30);
        let _ = plot_error_vs_time(&sample_points(), "none", 0, 0);
        let all_zero = [point("a", 1, 1.0, 0.0), point("a", 1, 1.0, 0.0)];
        let _ = plot_error_vs_time(&all_zero, "zero", 600, 400);
        let huge = [point("a", 3, 1e-9, 1e9), point("a", 1, 1e12, 1e-12)];
        let _ = plot_error_vs_time(&huge, "huge", 600, 400);
    }

    /// Writes a sample plot for eyeballing: `cargo test --all-features --lib report -- --ignored`.
    #[test]
    #[ignore]
    fn demo_plot() {
        let mut pts = sample_points();
        pts.push(point("gtao", 1, 0.0, 0.02));
        let c = plot_error_vs_time(&pts, "Error vs GPU time: sponza-like demo, 1920x1080", 1200, 800);
        c.save_png(&std::env::temp_dir().join("report_demo_plot.png"))
            .unwrap();
        let small = plot_error_vs_time(&pts[..9], "Small demo", 600, 400);
        small
            .save_png(&std::env::temp_dir().join("report_demo_plot_small.png"))
            .unwrap();
    }
}
