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
    let path = find(std::env::var_os("LAYERED_AO_FONT").map(PathBuf::from))?;
    let bytes = std::fs::read(&path).map_err(|e| format!("cannot read the font {}: {e}", path.display()))?;
    // plotters keeps fonts for the whole run: the bytes live as long as the program.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, bytes)
        .map_err(|_| format!("{} is not a TrueType or OpenType font", path.display()))?;
    Ok(path)
}

/// The font file: `chosen` (from `LAYERED_AO_FONT`) when given, else the first system font
/// that exists.
fn find(chosen: Option<PathBuf>) -> Result<PathBuf, String> {
    if let Some(path) = chosen {
        return match path.is_file() {
            true => Ok(path),
            false => Err(format!("LAYERED_AO_FONT: no font file {}", path.display())),
        };
    }
    SYSTEM_FONTS
        .iter()
        .map(PathBuf::from)
        .find(|p| p.is_file())
        .ok_or_else(|| {
            format!(
                "no font for the plots' text: install fonts-dejavu-core (scripts/setup does) or set \
                 LAYERED_AO_FONT to a .ttf file (looked for {})",
                SYSTEM_FONTS.join(", ")
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_font_is_named() {
        let missing = std::env::temp_dir().join("layered-ao-no-such-font.ttf");
        let e = find(Some(missing.clone())).unwrap_err();
        assert!(
            e.contains("LAYERED_AO_FONT") && e.contains(&missing.display().to_string()),
            "{e}"
        );
    }
}
