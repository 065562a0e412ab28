//! The benchmark's pictures: an error-against-time scatter plot and labelled contact sheets,
//! drawn on a small RGBA canvas with an embedded bitmap font, written as PNG.
//!
//! Everything is drawn here rather than with a plotting crate so the `images` feature adds no
//! dependencies beyond the PNG encoder, and the output is identical on every machine (no
//! system fonts, no antialiasing differences).

pub mod canvas;
pub mod font;
pub mod plot;
pub mod sheet;

pub use canvas::{BlitError, Canvas, MarkerShape, Rgba};
pub use font::{draw_text, draw_text_up, text_height, text_width};
pub use plot::{
    linear_ticks, log_ticks, marker_shape, pareto_front, plot_error_vs_time, LogTicks, PlotPoint,
};
pub use sheet::{contact_sheet, contact_sheet_scaled, SheetTile, TilePixels};
