//! An RGBA8 canvas with just the drawing the report needs: rectangles, thick clipped lines,
//! plot markers, and blits of AO images and heat maps.
//!
//! Coordinates are pixels with (0, 0) at the top-left, matching the images (row 0 at the top).
//! Everything drawn is clipped to the canvas, so callers may place shapes partly or wholly off
//! it (a far-away data point, a label at the edge) without checks of their own. Colours with
//! alpha below 255 are blended over what is there ("source over"), which is how grid lines and
//! label backgrounds stay light; blits copy their pixels unchanged.

use std::fmt;
use std::path::Path;

use crate::image_io::{write_png_rgba8, ImageIoError};

/// A colour: red, green, blue, alpha (255 = opaque).
pub type Rgba = [u8; 4];

pub const WHITE: Rgba = [255, 255, 255, 255];
pub const BLACK: Rgba = [0, 0, 0, 255];
/// What NaN AO values are shown as: a colour AO never has, so a NaN cannot pass for a value.
pub const NAN_COLOUR: Rgba = [255, 0, 255, 255];

/// An opaque colour from a 0xRRGGBB literal.
pub const fn rgb(hex: u32) -> Rgba {
    [(hex >> 16) as u8, (hex >> 8) as u8, hex as u8, 255]
}

/// `colour` with its alpha replaced.
pub const fn with_alpha(colour: Rgba, alpha: u8) -> Rgba {
    [colour[0], colour[1], colour[2], alpha]
}

/// The shapes a plot marker can take.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MarkerShape {
    Circle,
    Square,
    /// Pointing up.
    Triangle,
    Diamond,
    /// A diagonal cross (an "x").
    Cross,
}

/// Why an image could not be blitted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BlitError {
    /// `len` values (pixels, or bytes for RGBA) do not make a `width` x `height` image.
    Size { width: u32, height: u32, len: usize },
}

impl fmt::Display for BlitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BlitError::Size { width, height, len } => {
                write!(f, "{len} values do not make a {width} x {height} image")
            }
        }
    }
}

impl std::error::Error for BlitError {}

/// An RGBA8 image being drawn on: `pixels` holds 4 bytes per pixel, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<u8>,
}

impl Canvas {
    /// A `width` x `height` canvas filled with `background`.
    pub fn new(width: u32, height: u32, background: Rgba) -> Canvas {
        let n = width as usize * height as usize;
        let mut pixels = Vec::with_capacity(4 * n);
        for _ in 0..n {
            pixels.extend_from_slice(&background);
        }
        Canvas {
            width,
            height,
            pixels,
        }
    }

    /// Overwrites every pixel with `colour` (no blending: this is a reset).
    pub fn fill(&mut self, colour: Rgba) {
        for p in self.pixels.chunks_exact_mut(4) {
            p.copy_from_slice(&colour);
        }
    }

    /// The byte offset of pixel (`x`, `y`), or `None` off the canvas.
    fn offset(&self, x: i64, y: i64) -> Option<usize> {
        if x < 0 || y < 0 || x >= i64::from(self.width) || y >= i64::from(self.height) {
            return None;
        }
        Some(4 * (y as usize * self.width as usize + x as usize))
    }

    /// The colour of pixel (`x`, `y`), or `None` off the canvas.
    pub fn pixel(&self, x: i32, y: i32) -> Option<Rgba> {
        let o = self.offset(i64::from(x), i64::from(y))?;
        let p = &self.pixels[o..o + 4];
        Some([p[0], p[1], p[2], p[3]])
    }

    /// Blends `colour` over pixel (`x`, `y`); off the canvas nothing happens.
    pub fn put(&mut self, x: i32, y: i32, colour: Rgba) {
        self.put64(i64::from(x), i64::from(y), colour);
    }

    fn put64(&mut self, x: i64, y: i64, colour: Rgba) {
        let Some(o) = self.offset(x, y) else { return };
        let dst = &mut self.pixels[o..o + 4];
        let a = u32::from(colour[3]);
        if a == 255 {
            dst.copy_from_slice(&colour);
            return;
        }
        // Source-over with rounding; integer maths keeps results exact for a = 0 and 255.
        for c in 0..3 {
            let mixed = u32::from(colour[c]) * a + u32::from(dst[c]) * (255 - a);
            dst[c] = ((mixed + 127) / 255) as u8;
        }
        dst[3] = (a + (u32::from(dst[3]) * (255 - a) + 127) / 255) as u8;
    }

    /// Fills the part of the rectangle `x .. x + w`, `y .. y + h` that lies on the canvas.
    fn fill_rect64(&mut self, x: i64, y: i64, w: i64, h: i64, colour: Rgba) {
        let x0 = x.max(0);
        let y0 = y.max(0);
        let x1 = x.saturating_add(w).min(i64::from(self.width));
        let y1 = y.saturating_add(h).min(i64::from(self.height));
        for py in y0..y1 {
            for px in x0..x1 {
                self.put64(px, py, colour);
            }
        }
    }

    /// A `size` x `size` square at (`x`, `y`): one scaled font pixel. Takes i64 so that text
    /// near the ends of the i32 range cannot overflow.
    pub(crate) fn fill_block(&mut self, x: i64, y: i64, size: i64, colour: Rgba) {
        self.fill_rect64(x, y, size, size, colour);
    }

    /// Fills the rectangle with top-left (`x`, `y`) and size `w` x `h`, clipped.
    pub fn fill_rect(&mut self, x: i32, y: i32, w: u32, h: u32, colour: Rgba) {
        self.fill_rect64(i64::from(x), i64::from(y), i64::from(w), i64::from(h), colour);
    }

    /// The outline of a rectangle, `thickness` pixels wide, drawn inside `w` x `h`.
    pub fn rect(&mut self, x: i32, y: i32, w: u32, h: u32, colour: Rgba, thickness: u32) {
        let t = i64::from(thickness.max(1)).min(i64::from(w.min(h)).max(1));
        let (x, y, w, h) = (i64::from(x), i64::from(y), i64::from(w), i64::from(h));
        self.fill_rect64(x, y, w, t, colour);
        self.fill_rect64(x, y + h - t, w, t, colour);
        // The sides skip the rows the top and bottom already covered, so a translucent
        // outline is not blended twice at the corners.
        self.fill_rect64(x, y + t, t, h - 2 * t, colour);
        self.fill_rect64(x + w - t, y + t, t, h - 2 * t, colour);
    }

    /// A straight line from (`x0`, `y0`) to (`x1`, `y1`), both ends included, drawn with a
    /// square brush `thickness` pixels wide. The line is clipped to the canvas before it is
    /// walked, so ends millions of pixels away cost no more than ends on the canvas.
    pub fn line(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, colour: Rgba, thickness: u32) {
        let t = i64::from(thickness.max(1));
        // The brush reaches `t` pixels beyond the centre line at most; clip to a margin that
        // wide so the clipped ends still paint the edge pixels.
        let margin = t as f64;
        let bounds = (
            -margin,
            -margin,
            f64::from(self.width) - 1.0 + margin,
            f64::from(self.height) - 1.0 + margin,
        );
        let p0 = (f64::from(x0), f64::from(y0));
        let p1 = (f64::from(x1), f64::from(y1));
        let Some((a, b)) = clip_segment(p0, p1, bounds) else {
            return;
        };
        let lo = -((t - 1) / 2);
        let walk = bresenham(round(a), round(b));
        for (px, py) in walk {
            self.fill_rect64(px + lo, py + lo, t, t, colour);
        }
    }

    /// A plot marker centred at (`cx`, `cy`) whose size is set by `radius` (a circle's radius;
    /// the other shapes are scaled to look about as large). Outlined markers have a ring about
    /// a quarter of the radius wide, so hollow and filled markers stay distinct at any size.
    pub fn marker(&mut self, cx: f64, cy: f64, shape: MarkerShape, radius: f64, colour: Rgba, filled: bool) {
        if !(cx.is_finite() && cy.is_finite() && radius > 0.0) {
            return;
        }
        let ring = (radius * 0.25).max(1.0);
        let reach = radius * 1.4 + 1.0;
        let (x0, x1) = ((cx - reach).floor() as i64, (cx + reach).ceil() as i64);
        let (y0, y1) = ((cy - reach).floor() as i64, (cy + reach).ceil() as i64);
        for py in y0.max(0)..=y1.min(i64::from(self.height) - 1) {
            for px in x0.max(0)..=x1.min(i64::from(self.width) - 1) {
                // Sample at the pixel's centre.
                let d = shape_distance(shape, px as f64 + 0.5 - cx, py as f64 + 0.5 - cy, radius);
                if d <= 0.0 && (filled || d > -ring) {
                    self.put64(px, py, colour);
                }
            }
        }
    }

    /// Copies a one-channel image of values in 0..1 (an AO image) as grey, top-left at
    /// (`x`, `y`), each value a `scale` x `scale` block (0 is treated as 1). Values are
    /// clamped; NaN is drawn as [`NAN_COLOUR`].
    pub fn blit_gray(
        &mut self,
        values: &[f32],
        w: u32,
        h: u32,
        x: i32,
        y: i32,
        scale: u32,
    ) -> Result<(), BlitError> {
        check_len(values.len(), w, h, 1)?;
        self.blit_with(w, h, x, y, scale, |i| grey(values[i]));
        Ok(())
    }

    /// Copies an RGBA8 image (4 bytes per pixel, row 0 at the top) unchanged, top-left at
    /// (`x`, `y`), each pixel a `scale` x `scale` block (0 is treated as 1).
    pub fn blit_rgba(
        &mut self,
        rgba: &[u8],
        w: u32,
        h: u32,
        x: i32,
        y: i32,
        scale: u32,
    ) -> Result<(), BlitError> {
        check_len(rgba.len(), w, h, 4)?;
        self.blit_with(w, h, x, y, scale, |i| {
            let p = &rgba[4 * i..4 * i + 4];
            [p[0], p[1], p[2], p[3]]
        });
        Ok(())
    }

    /// Shared blit loop: walks only the destination pixels on the canvas, so a huge or
    /// far-off image costs nothing beyond its visible part.
    fn blit_with(&mut self, w: u32, h: u32, x: i32, y: i32, scale: u32, colour_of: impl Fn(usize) -> Rgba) {
        let s = i64::from(scale.max(1));
        let (x, y) = (i64::from(x), i64::from(y));
        let dx0 = x.max(0);
        let dy0 = y.max(0);
        // Saturating: a u32 size times a u32 scale can pass i64::MAX.
        let dx1 = x
            .saturating_add(i64::from(w).saturating_mul(s))
            .min(i64::from(self.width));
        let dy1 = y
            .saturating_add(i64::from(h).saturating_mul(s))
            .min(i64::from(self.height));
        for dy in dy0..dy1 {
            let sy = ((dy - y) / s) as usize;
            for dx in dx0..dx1 {
                let sx = ((dx - x) / s) as usize;
                let colour = colour_of(sy * w as usize + sx);
                if let Some(o) = self.offset(dx, dy) {
                    self.pixels[o..o + 4].copy_from_slice(&colour);
                }
            }
        }
    }

    /// Writes the canvas as an RGBA8 PNG.
    pub fn save_png(&self, path: &Path) -> Result<(), ImageIoError> {
        write_png_rgba8(path, self.width, self.height, &self.pixels)
    }
}

/// Checks that `len` items of `per_pixel` each fill a `w` x `h` image.
fn check_len(len: usize, w: u32, h: u32, per_pixel: usize) -> Result<(), BlitError> {
    let expected = (w as usize)
        .checked_mul(h as usize)
        .and_then(|n| n.checked_mul(per_pixel));
    if expected == Some(len) {
        Ok(())
    } else {
        Err(BlitError::Size {
            width: w,
            height: h,
            len,
        })
    }
}

/// The grey of an AO value (clamped to 0..1; NaN gets [`NAN_COLOUR`]).
fn grey(v: f32) -> Rgba {
    if v.is_nan() {
        return NAN_COLOUR;
    }
    let g = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    [g, g, g, 255]
}

fn round(p: (f64, f64)) -> (i64, i64) {
    (p.0.round() as i64, p.1.round() as i64)
}

/// Liang-Barsky clipping of the segment `p0`-`p1` to the box (xmin, ymin, xmax, ymax);
/// `None` when no part of it lies inside.
fn clip_segment(p0: (f64, f64), p1: (f64, f64), b: (f64, f64, f64, f64)) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (p1.0 - p0.0, p1.1 - p0.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    // Each pair is (-direction, distance to the edge) for one of the four edges.
    let edges = [
        (-dx, p0.0 - b.0),
        (dx, b.2 - p0.0),
        (-dy, p0.1 - b.1),
        (dy, b.3 - p0.1),
    ];
    for (p, q) in edges {
        if p == 0.0 {
            // Parallel to this edge: either wholly outside it or no constraint.
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| (p0.0 + t * dx, p0.1 + t * dy);
    Some((at(t0), at(t1)))
}

/// The pixels of a Bresenham line from `a` to `b`, both included.
fn bresenham(a: (i64, i64), b: (i64, i64)) -> impl Iterator<Item = (i64, i64)> {
    let dx = (b.0 - a.0).abs();
    let dy = -(b.1 - a.1).abs();
    let sx = if a.0 < b.0 { 1 } else { -1 };
    let sy = if a.1 < b.1 { 1 } else { -1 };
    let mut err = dx + dy;
    let (mut x, mut y) = a;
    let steps = dx.max(-dy) + 1;
    (0..steps).map(move |_| {
        let here = (x, y);
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
        here
    })
}

/// Signed distance (in pixels, negative inside) from the offset (`dx`, `dy`) to the outline of
/// `shape` centred at the origin. Sizes are scaled from `r` so that the shapes look about as
/// large as a circle of radius `r` (a square of side 2r looks much bigger than the circle).
fn shape_distance(shape: MarkerShape, dx: f64, dy: f64, r: f64) -> f64 {
    const SQRT_HALF: f64 = std::f64::consts::FRAC_1_SQRT_2;
    const COS_30: f64 = 0.866_025_403_784_438_6;
    match shape {
        MarkerShape::Circle => dx.hypot(dy) - r,
        MarkerShape::Square => dx.abs().max(dy.abs()) - 0.85 * r,
        MarkerShape::Diamond => (dx.abs() + dy.abs() - 1.2 * r) * SQRT_HALF,
        MarkerShape::Triangle => {
            // Equilateral, centred on its centroid; the inradius is half the circumradius.
            let inradius = 0.65 * r;
            // Nudged down so the triangle's visual centre (not its centroid) sits on the point.
            let dy = dy + 0.15 * r;
            let bottom = dy - inradius;
            let left = -COS_30 * dx - 0.5 * dy - inradius;
            let right = COS_30 * dx - 0.5 * dy - inradius;
            bottom.max(left).max(right)
        }
        MarkerShape::Cross => {
            let u = (dx + dy) * SQRT_HALF;
            let v = (dx - dy) * SQRT_HALF;
            let (len, half_width) = (1.1 * r, (0.3 * r).max(1.0));
            let bar1 = (u.abs() - len).max(v.abs() - half_width);
            let bar2 = (v.abs() - len).max(u.abs() - half_width);
            bar1.min(bar2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(c: &Canvas, colour: Rgba) -> usize {
        c.pixels.chunks_exact(4).filter(|p| *p == colour).count()
    }

    #[test]
    fn new_canvas_has_the_requested_size_and_colour() {
        let c = Canvas::new(7, 3, [1, 2, 3, 4]);
        assert_eq!(c.pixels.len(), 7 * 3 * 4);
        assert_eq!(c.pixel(6, 2), Some([1, 2, 3, 4]));
        assert_eq!(c.pixel(7, 0), None);
        assert_eq!(c.pixel(-1, 0), None);
    }

    #[test]
    fn blending_mixes_by_alpha() {
        let mut c = Canvas::new(1, 1, WHITE);
        c.put(0, 0, [0, 0, 0, 0]);
        assert_eq!(c.pixel(0, 0), Some(WHITE));
        c.put(0, 0, [0, 0, 0, 128]);
        assert_eq!(c.pixel(0, 0), Some([127, 127, 127, 255]));
        c.put(0, 0, [10, 20, 30, 255]);
        assert_eq!(c.pixel(0, 0), Some([10, 20, 30, 255]));
    }

    #[test]
    fn rectangles_are_clipped() {
        let mut c = Canvas::new(10, 10, WHITE);
        c.fill_rect(-5, -5, 8, 8, BLACK);
        assert_eq!(count(&c, BLACK), 9);
        c.fill_rect(i32::MAX, i32::MAX, u32::MAX, u32::MAX, BLACK);
        c.rect(-3, -3, 100, 100, BLACK, 2);
        assert_eq!(c.pixel(9, 9), Some(WHITE));
    }

    #[test]
    fn rect_outline_has_the_given_thickness() {
        let mut c = Canvas::new(10, 10, WHITE);
        c.rect(1, 1, 8, 8, BLACK, 2);
        // 8x8 minus the 4x4 inside.
        assert_eq!(count(&c, BLACK), 64 - 16);
        assert_eq!(c.pixel(4, 4), Some(WHITE));
    }

    #[test]
    fn lines_hit_both_ends_and_are_continuous() {
        let mut c = Canvas::new(20, 20, WHITE);
        c.line(2, 3, 17, 11, BLACK, 1);
        assert_eq!(c.pixel(2, 3), Some(BLACK));
        assert_eq!(c.pixel(17, 11), Some(BLACK));
        // An x-major line has exactly one pixel per column.
        assert_eq!(count(&c, BLACK), 16);
        let mut c = Canvas::new(20, 20, WHITE);
        c.line(5, 0, 5, 19, BLACK, 3);
        assert_eq!(count(&c, BLACK), 3 * 20);
    }

    #[test]
    fn line_clipping_never_writes_outside_the_canvas() {
        let mut c = Canvas::new(16, 9, WHITE);
        let far = [
            i32::MIN,
            -1_000_000_000,
            -17,
            -1,
            0,
            8,
            15,
            16,
            1_000_000,
            i32::MAX,
        ];
        for &x0 in &far {
            for &y0 in &far {
                for &(x1, y1) in &[(i32::MAX, i32::MIN), (8, 4), (-5, 20), (i32::MIN, i32::MAX)] {
                    c.line(x0, y0, x1, y1, BLACK, 5);
                }
            }
        }
        assert_eq!(c.pixels.len(), 16 * 9 * 4);
        // A line wholly off the canvas draws nothing; one crossing it draws its visible part.
        let mut c = Canvas::new(16, 9, WHITE);
        c.line(-100, -50, 100, -50, BLACK, 3);
        c.line(-1_000_000, 30, 1_000_000, 30, BLACK, 1);
        assert_eq!(count(&c, BLACK), 0);
        c.line(-1_000_000, 4, 1_000_000, 4, BLACK, 1);
        assert_eq!(count(&c, BLACK), 16);
        // A clipped diagonal lies where the unclipped one would.
        let mut a = Canvas::new(16, 9, WHITE);
        a.line(-900, -900, 900, 900, BLACK, 1);
        let mut b = Canvas::new(16, 9, WHITE);
        b.line(0, 0, 8, 8, BLACK, 1);
        assert_eq!(a, b);
    }

    #[test]
    fn markers_are_distinct_and_outlines_are_hollow() {
        let shapes = [
            MarkerShape::Circle,
            MarkerShape::Square,
            MarkerShape::Triangle,
            MarkerShape::Diamond,
            MarkerShape::Cross,
        ];
        let mut pictures = Vec::new();
        for shape in shapes {
            let mut filled = Canvas::new(31, 31, WHITE);
            filled.marker(15.5, 15.5, shape, 10.0, BLACK, true);
            let mut hollow = Canvas::new(31, 31, WHITE);
            hollow.marker(15.5, 15.5, shape, 10.0, BLACK, false);
            let (nf, nh) = (count(&filled, BLACK), count(&hollow, BLACK));
            assert!(nf > 60, "{shape:?} filled covers {nf}");
            assert!(nh > 20 && nh < nf, "{shape:?} outline covers {nh} of {nf}");
            if shape != MarkerShape::Cross {
                assert_eq!(
                    hollow.pixel(15, 15),
                    Some(WHITE),
                    "{shape:?} outline is not hollow"
                );
            }
            pictures.push(filled);
        }
        for i in 0..pictures.len() {
            for j in i + 1..pictures.len() {
                assert_ne!(pictures[i], pictures[j]);
            }
        }
        // Off-canvas and non-finite markers are ignored.
        let mut c = Canvas::new(4, 4, WHITE);
        c.marker(f64::NAN, 1.0, MarkerShape::Circle, 3.0, BLACK, true);
        c.marker(-1e12, 1e12, MarkerShape::Square, 3.0, BLACK, true);
        assert_eq!(count(&c, BLACK), 0);
    }

    #[test]
    fn gray_blit_scales_clamps_and_flags_nan() {
        let mut c = Canvas::new(6, 4, WHITE);
        c.blit_gray(&[0.0, 1.0, 2.0, f32::NAN], 2, 2, 1, 0, 2).unwrap();
        assert_eq!(c.pixel(1, 0), Some(BLACK));
        assert_eq!(c.pixel(2, 1), Some(BLACK));
        assert_eq!(c.pixel(3, 0), Some(WHITE));
        assert_eq!(c.pixel(4, 3), Some(NAN_COLOUR));
        assert_eq!(c.pixel(0, 0), Some(WHITE));
        assert!(matches!(
            c.blit_gray(&[0.0; 3], 2, 2, 0, 0, 1),
            Err(BlitError::Size { len: 3, .. })
        ));
    }

    #[test]
    fn rgba_blit_copies_and_clips() {
        let mut c = Canvas::new(3, 3, WHITE);
        let img = [10, 20, 30, 255, 40, 50, 60, 255];
        c.blit_rgba(&img, 2, 1, 2, 1, 1).unwrap();
        assert_eq!(c.pixel(2, 1), Some([10, 20, 30, 255]));
        c.blit_rgba(&img, 2, 1, -1, 0, 1).unwrap();
        assert_eq!(c.pixel(0, 0), Some([40, 50, 60, 255]));
        c.blit_rgba(&img, 2, 1, i32::MAX, i32::MIN, 1000).unwrap();
        assert!(c.blit_rgba(&img[..7], 2, 1, 0, 0, 1).is_err());
    }

    #[test]
    fn saves_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.png");
        let mut c = Canvas::new(5, 4, WHITE);
        c.line(0, 0, 4, 3, BLACK, 1);
        c.save_png(&path).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 0);
    }
}
