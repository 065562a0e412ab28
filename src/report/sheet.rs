//! A labelled contact sheet: images in a grid, a caption above each, a title on top. The
//! benchmark puts the reference, each method's AO and the error heat maps side by side in one.

use super::canvas::{rgb, Canvas, Rgba, BLACK, WHITE};
use super::font::{draw_text, text_height, text_width, ADVANCE};

/// The pixels of a tile.
#[derive(Clone, Debug, PartialEq)]
pub enum TilePixels {
    /// One value per pixel, 0..1 shown black..white (AO images); NaN shows as magenta.
    Gray(Vec<f32>),
    /// 4 bytes per pixel (heat maps), copied as they are.
    Rgba(Vec<u8>),
}

/// One image of a contact sheet, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct SheetTile {
    pub label: String,
    pub pixels: TilePixels,
    pub width: u32,
    pub height: u32,
}

/// Space around and between cells.
const PAD: u32 = 8;
/// Space between a caption and its image.
const LABEL_GAP: u32 = 4;
/// Cells at least this wide get captions at scale 2, narrower ones at scale 1.
const WIDE_CELL: u32 = 240;
const FRAME: Rgba = rgb(0xB0B0B0);
const CAPTION: Rgba = rgb(0x202020);
/// Tiles whose pixels do not match their size are drawn as a box in this colour with a cross.
const BAD_TILE: Rgba = rgb(0xC00000);

/// Where everything goes on a sheet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct SheetLayout {
    columns: u32,
    rows: u32,
    /// Size of the image part of a cell (the largest scaled tile).
    cell_w: u32,
    cell_h: u32,
    label_scale: u32,
    /// One step larger than the captions so the title reads as the heading.
    title_scale: u32,
    /// Top of the first row of cells.
    grid_top: u32,
    width: u32,
    height: u32,
}

impl SheetLayout {
    fn new(title: &str, tiles: &[SheetTile], columns: u32, scale: u32) -> SheetLayout {
        let scale = scale.max(1);
        let n = tiles.len() as u32;
        let columns = columns.clamp(1, n.max(1));
        let rows = n.div_ceil(columns);
        let cell_w = tiles
            .iter()
            .map(|t| t.width.saturating_mul(scale))
            .max()
            .unwrap_or(0);
        let cell_h = tiles
            .iter()
            .map(|t| t.height.saturating_mul(scale))
            .max()
            .unwrap_or(0);
        let label_scale = if cell_w >= WIDE_CELL { 2 } else { 1 };
        let title_scale = label_scale + 1;
        let grid_top = PAD + text_height(title_scale) + PAD;
        let grid_w = PAD + columns * (cell_w + PAD);
        let width = grid_w.max(text_width(title, title_scale) + 2 * PAD);
        let height = grid_top + rows * Self::row_height(label_scale, cell_h);
        SheetLayout {
            columns,
            rows,
            cell_w,
            cell_h,
            label_scale,
            title_scale,
            grid_top,
            width,
            height,
        }
    }

    fn row_height(label_scale: u32, cell_h: u32) -> u32 {
        text_height(label_scale) + LABEL_GAP + cell_h + PAD
    }

    /// Top-left of the caption of cell `i`.
    fn cell_origin(&self, i: u32) -> (i32, i32) {
        let (col, row) = (i % self.columns, i / self.columns);
        let x = PAD + col * (self.cell_w + PAD);
        let y = self.grid_top + row * Self::row_height(self.label_scale, self.cell_h);
        (x as i32, y as i32)
    }
}

/// `label` cut (with "...") to fit `max_w` pixels at `scale`, so it cannot run into the next
/// cell.
fn fit_label(label: &str, max_w: u32, scale: u32) -> String {
    if text_width(label, scale) <= max_w {
        return label.to_string();
    }
    let fits = ((max_w + scale) / (ADVANCE * scale)) as usize;
    if fits <= 3 {
        return label.chars().take(fits).collect();
    }
    let mut cut: String = label.chars().take(fits - 3).collect();
    cut.push_str("...");
    cut
}

/// Draws one tile's pixels; `false` when they do not match its size (nothing drawn then).
fn draw_tile_pixels(canvas: &mut Canvas, tile: &SheetTile, x: i32, y: i32, scale: u32) -> bool {
    if tile.width == 0 || tile.height == 0 {
        return false;
    }
    let result = match &tile.pixels {
        TilePixels::Gray(v) => canvas.blit_gray(v, tile.width, tile.height, x, y, scale),
        TilePixels::Rgba(v) => canvas.blit_rgba(v, tile.width, tile.height, x, y, scale),
    };
    result.is_ok()
}

/// A box with a cross where a tile that could not be drawn would have gone.
fn draw_bad_tile(canvas: &mut Canvas, x: i32, y: i32, w: u32, h: u32) {
    let (w, h) = (w.max(8), h.max(8));
    canvas.rect(x, y, w, h, BAD_TILE, 2);
    let (x1, y1) = (x + w as i32 - 1, y + h as i32 - 1);
    canvas.line(x, y, x1, y1, BAD_TILE, 2);
    canvas.line(x, y1, x1, y, BAD_TILE, 2);
}

fn draw_cell(canvas: &mut Canvas, l: &SheetLayout, i: u32, tile: &SheetTile, scale: u32) {
    let (x, y) = l.cell_origin(i);
    let img_y = y + (text_height(l.label_scale) + LABEL_GAP) as i32;
    let (w, h) = (
        tile.width.saturating_mul(scale),
        tile.height.saturating_mul(scale),
    );
    // Smaller tiles are centred in their cell so a column of mixed sizes stays tidy.
    let img_x = x + ((l.cell_w - w) / 2) as i32;
    let ok = draw_tile_pixels(canvas, tile, img_x, img_y, scale);
    let label = if ok {
        tile.label.clone()
    } else {
        format!("{} (bad size)", tile.label)
    };
    let caption = fit_label(&label, l.cell_w.max(w), l.label_scale);
    draw_text(
        canvas,
        x,
        y,
        &caption,
        if ok { CAPTION } else { BAD_TILE },
        l.label_scale,
    );
    if ok {
        // A frame just outside the image, so white (unoccluded) edges stay visible on the
        // white page.
        canvas.rect(img_x - 1, img_y - 1, w + 2, h + 2, FRAME, 1);
    } else {
        draw_bad_tile(canvas, img_x, img_y, w.min(l.cell_w), h.min(l.cell_h));
    }
}

/// A contact sheet of `tiles` in a grid of `columns` (at least 1, at most the tile count),
/// each tile at its own size under its label, cells sized by the largest tile.
pub fn contact_sheet(title: &str, tiles: &[SheetTile], columns: u32) -> Canvas {
    contact_sheet_scaled(title, tiles, columns, 1)
}

/// [`contact_sheet`] with every tile enlarged `scale` times (nearest neighbour), for the small
/// images a quick benchmark renders.
pub fn contact_sheet_scaled(title: &str, tiles: &[SheetTile], columns: u32, scale: u32) -> Canvas {
    let scale = scale.max(1);
    let l = SheetLayout::new(title, tiles, columns, scale);
    let mut canvas = Canvas::new(l.width, l.height, WHITE);
    draw_text(&mut canvas, PAD as i32, PAD as i32, title, BLACK, l.title_scale);
    for (i, tile) in tiles.iter().enumerate() {
        draw_cell(&mut canvas, &l, i as u32, tile, scale);
    }
    canvas
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gray_tile(label: &str, w: u32, h: u32) -> SheetTile {
        let v = (0..w * h).map(|i| (i % w) as f32 / w as f32).collect();
        SheetTile {
            label: label.into(),
            pixels: TilePixels::Gray(v),
            width: w,
            height: h,
        }
    }

    #[test]
    fn size_follows_from_tiles_and_columns() {
        let tiles: Vec<SheetTile> = (0..5).map(|i| gray_tile(&format!("t{i}"), 64, 48)).collect();
        let c = contact_sheet("t", &tiles, 2);
        let rows = 3;
        let row_h = text_height(1) + LABEL_GAP + 48 + PAD;
        assert_eq!(c.width, PAD + 2 * (64 + PAD));
        assert_eq!(c.height, PAD + text_height(2) + PAD + rows * row_h);
        assert_eq!(c.pixels.len(), (c.width * c.height * 4) as usize);
        // More columns than tiles: one row of five.
        let c = contact_sheet("t", &tiles, 9);
        assert_eq!(c.width, PAD + 5 * (64 + PAD));
        // Zero columns means one.
        let c = contact_sheet("t", &tiles, 0);
        assert_eq!(c.width, PAD + 64 + PAD);
        // Scaling scales the cells.
        let c = contact_sheet_scaled("t", &tiles, 5, 2);
        assert_eq!(c.width, PAD + 5 * (128 + PAD));
    }

    #[test]
    fn tiles_land_in_their_cells() {
        let black = SheetTile {
            label: "black".into(),
            pixels: TilePixels::Gray(vec![0.0; 16 * 8]),
            width: 16,
            height: 8,
        };
        let red = SheetTile {
            label: "red".into(),
            pixels: TilePixels::Rgba([250, 0, 0, 255].repeat(16 * 8)),
            width: 16,
            height: 8,
        };
        let c = contact_sheet("x", &[black, red], 2);
        let l = SheetLayout::new("x", &[], 2, 1);
        let img_y = (l.grid_top + text_height(1) + LABEL_GAP) as i32;
        assert_eq!(c.pixel(PAD as i32 + 3, img_y + 3), Some(BLACK));
        assert_eq!(
            c.pixel((PAD + 16 + PAD) as i32 + 3, img_y + 3),
            Some([250, 0, 0, 255])
        );
    }

    #[test]
    fn a_long_title_widens_the_sheet() {
        let title = "a title much wider than one small tile";
        let c = contact_sheet(title, &[gray_tile("a", 8, 8)], 1);
        assert_eq!(c.width, text_width(title, 2) + 2 * PAD);
    }

    #[test]
    fn bad_tiles_are_marked_not_fatal() {
        let bad = SheetTile {
            label: "bad".into(),
            pixels: TilePixels::Gray(vec![0.5; 10]),
            width: 8,
            height: 8,
        };
        let empty = SheetTile {
            label: "empty".into(),
            pixels: TilePixels::Rgba(Vec::new()),
            width: 0,
            height: 0,
        };
        let c = contact_sheet("bad", &[gray_tile("ok", 32, 32), bad, empty], 3);
        assert!(c.pixels.chunks_exact(4).any(|p| p == BAD_TILE));
        let _ = contact_sheet("nothing", &[], 3);
    }

    #[test]
    fn labels_are_cut_to_fit() {
        assert_eq!(fit_label("short", 100, 1), "short");
        let cut = fit_label("a label far too long for the cell", 60, 1);
        assert!(text_width(&cut, 1) <= 60 && cut.ends_with("..."), "{cut}");
        assert!(text_width(&fit_label("abcdef", 10, 1), 1) <= 10);
    }

    /// Writes a sample sheet for eyeballing: `cargo test --all-features --lib report -- --ignored`.
    #[test]
    #[ignore]
    fn demo_sheet() {
        let (w, h) = (160u32, 90u32);
        let ao = |k: f32| -> Vec<f32> {
            (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32 / w as f32, (i / w) as f32 / h as f32);
                    (1.0 - k * (-(8.0 * (x - 0.5)).powi(2) - (6.0 * (y - 0.7)).powi(2)).exp()).clamp(0.0, 1.0)
                })
                .collect()
        };
        let heat: Vec<u8> = (0..w * h)
            .flat_map(|i| {
                let e = ((i % w) as f32 / w as f32 * 2.0 - 1.0) * 255.0;
                let (r, b) = if e > 0.0 {
                    (255.0, 255.0 - e)
                } else {
                    (255.0 + e, 255.0)
                };
                let g = 255.0 - e.abs();
                [r as u8, g as u8, b as u8, 255]
            })
            .collect();
        let mut tiles = vec![SheetTile {
            label: "reference (1024 rays)".into(),
            pixels: TilePixels::Gray(ao(0.8)),
            width: w,
            height: h,
        }];
        for (name, k) in [
            ("ssao high K=1", 0.5),
            ("hbao high K=2", 0.7),
            ("gtao ultra K=4 dual", 0.78),
        ] {
            tiles.push(SheetTile {
                label: name.into(),
                pixels: TilePixels::Gray(ao(k)),
                width: w,
                height: h,
            });
        }
        tiles.push(SheetTile {
            label: "error: gtao ultra K=4 dual - reference".into(),
            pixels: TilePixels::Rgba(heat),
            width: w,
            height: h,
        });
        let c = contact_sheet_scaled("Contact sheet demo: cornell-like scene", &tiles, 3, 2);
        c.save_png(&std::env::temp_dir().join("report_demo_sheet.png"))
            .unwrap();
        let c = contact_sheet("Unscaled, 4 columns", &tiles, 4);
        c.save_png(&std::env::temp_dir().join("report_demo_sheet_small.png"))
            .unwrap();
    }
}
