//! The plots' and sheets' text: a TrueType font from the system (Debian's fonts-dejavu-core,
//! which `scripts/setup` installs), or the file `LAYERED_AO_FONT` names. No font ships with
//! the crate.

use std::path::PathBuf;
use std::sync::OnceLock;

/// The family name the text of the pictures asks plotters for.
pub const FAMILY: &str = "sans-serif";

/// Where the font is looked for, in order, after `LAYERED_AO_FONT`.
const SYSTEM_FONTS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

static REGISTERED: OnceLock<Result<PathBuf, String>> = OnceLock::new();

/// Registers the font with plotters once; the error says what to install.
pub fn ensure() -> Result<(), String> {
    REGISTERED
        .get_or_init(load)
        .as_ref()
        .map(drop)
        .map_err(Clone::clone)
}

fn load() -> Result<PathBuf, String> {
    let candidates: Vec<PathBuf> = std::env::var_os("LAYERED_AO_FONT")
        .map(PathBuf::from)
        .into_iter()
        .chain(SYSTEM_FONTS.iter().map(PathBuf::from))
        .collect();
    let path = candidates.iter().find(|p| p.is_file()).ok_or_else(|| {
        format!(
            "no font for the plots' text: install fonts-dejavu-core (scripts/setup does) or set \
             LAYERED_AO_FONT to a .ttf file (looked for {})",
            SYSTEM_FONTS.join(", ")
        )
    })?;
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read the font {}: {e}", path.display()))?;
    // plotters keeps fonts for the whole run: the bytes live as long as the program.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, bytes)
        .map_err(|_| format!("{} is not a TrueType or OpenType font", path.display()))?;
    Ok(path.clone())
}
