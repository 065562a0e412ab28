//! A contact sheet: images in a grid, each scaled up by a whole factor and captioned, a title
//! on top. Composed with `image`; the text drawn by plotters on the same pixels.

use crate::font;
use crate::sweep::BoxError;
use image::imageops::{self, FilterType};
use image::{Rgb, RgbImage};
use plotters::prelude::*;
use std::path::Path;

/// One image of a sheet, RGB8, row 0 at the top.
pub struct Tile {
    pub label: String,
    pub image: RgbImage,
}

impl Tile {
    /// AO values 0..1 as grey (NaN, which no pass should write, as magenta).
    pub fn gray(label: String, values: &[f32], width: u32, height: u32) -> Result<Tile, BoxError> {
        let pixels: Vec<u8> = values
            .iter()
            .flat_map(|&v| match v.is_nan() {
                true => [255, 0, 255],
                false => [(v.clamp(0.0, 1.0) * 255.0).round() as u8; 3],
            })
            .collect();
        let image = RgbImage::from_raw(width, height, pixels).ok_or("an AO image of the wrong size")?;
        Ok(Tile { label, image })
    }

    /// RGB8 pixels.
    pub fn rgb(label: String, rgb: &[u8], width: u32, height: u32) -> Result<Tile, BoxError> {
        let image =
            RgbImage::from_raw(width, height, rgb.to_vec()).ok_or("an RGB image of the wrong size")?;
        Ok(Tile { label, image })
    }

    /// RGBA8 pixels (heat maps) without their alpha.
    pub fn rgba(label: String, rgba: &[u8], width: u32, height: u32) -> Result<Tile, BoxError> {
        let pixels: Vec<u8> = rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
        let image = RgbImage::from_raw(width, height, pixels).ok_or("a heat map of the wrong size")?;
        Ok(Tile { label, image })
    }
}

/// Space around and between cells, the caption's and the title's height, pixels.
const PAD_PX: u32 = 8;
const CAPTION_PX: u32 = 20;
const TITLE_PX: u32 = 32;

/// Writes the sheet of `tiles` (`columns` per row, each scaled by `scale`) as PNG.
pub fn write(path: &Path, title: &str, tiles: &[Tile], columns: u32, scale: u32) -> Result<(), BoxError> {
    font::ensure()?;
    let scale = scale.max(1);
    let columns = columns.clamp(1, (tiles.len() as u32).max(1));
    let rows = (tiles.len() as u32).div_ceil(columns);
    let cell_w = tiles.iter().map(|t| t.image.width() * scale).max().unwrap_or(1);
    let cell_h = tiles.iter().map(|t| t.image.height() * scale).max().unwrap_or(1);
    let width = PAD_PX + columns * (cell_w + PAD_PX);
    let height = TITLE_PX + PAD_PX + rows * (CAPTION_PX + cell_h + PAD_PX);
    let mut sheet = RgbImage::from_pixel(width, height, Rgb([255, 255, 255]));
    let origin = |i: u32| {
        (
            PAD_PX + (i % columns) * (cell_w + PAD_PX),
            TITLE_PX + PAD_PX + (i / columns) * (CAPTION_PX + cell_h + PAD_PX),
        )
    };
    for (i, tile) in tiles.iter().enumerate() {
        let (x, y) = origin(i as u32);
        let scaled = imageops::resize(
            &tile.image,
            tile.image.width() * scale,
            tile.image.height() * scale,
            FilterType::Nearest,
        );
        imageops::overlay(&mut sheet, &scaled, i64::from(x), i64::from(y + CAPTION_PX));
    }
    {
        let buffer: &mut [u8] = &mut sheet;
        let root = BitMapBackend::with_buffer(buffer, (width, height)).into_drawing_area();
        let text = |s: &str, at: (u32, u32), size: u32| {
            root.draw(&Text::new(
                s.to_string(),
                (at.0 as i32, at.1 as i32),
                (font::FAMILY, size).into_font(),
            ))
        };
        text(title, (PAD_PX, 6), 22).map_err(|e| format!("sheet {title}: {e}"))?;
        for (i, tile) in tiles.iter().enumerate() {
            let (x, y) = origin(i as u32);
            text(&tile.label, (x, y + 2), 15).map_err(|e| format!("sheet {title}: {e}"))?;
        }
        root.present().map_err(|e| format!("sheet {title}: {e}"))?;
    }
    sheet
        .save(path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(())
}
