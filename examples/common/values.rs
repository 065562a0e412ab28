//! Value parsers for the flags the examples share. Each refuses with a message that clap puts
//! after the flag's name, so every mistake names its flag.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use glam::Vec3;
use layered_ao::ao::{AoMethod, Preset};
use layered_ao::scene::builtin::BUILTIN_NAMES;
use serde::{Deserialize, Serialize};

/// Largest accepted image side. Vulkan guarantees 4096; 16384 is what desktop GPUs and lavapipe
/// offer. The device's own limit is checked again when the images are created.
pub const MAX_SIDE_PX: u32 = 16384;

/// `--method`: the library's method names, listed in the help.
pub fn method() -> impl TypedValueParser<Value = AoMethod> {
    PossibleValuesParser::new(AoMethod::ALL.map(AoMethod::name))
        .try_map(|s| AoMethod::parse(&s).map_err(|e| e.to_string()))
}

/// `--preset`: the library's preset names.
pub fn preset() -> impl TypedValueParser<Value = Preset> {
    PossibleValuesParser::new(Preset::ALL.map(Preset::name))
        .try_map(|s| Preset::parse(&s).map_err(|e| e.to_string()))
}

/// `--gbuffer-method`: how the layers are made (`peel`, `fragments` or `auto`).
pub fn generator() -> impl TypedValueParser<Value = layered_ao::peel::LayerGenerator> {
    use layered_ao::peel::LayerGenerator;
    PossibleValuesParser::new(
        [
            LayerGenerator::Peel,
            LayerGenerator::Fragments,
            LayerGenerator::Auto,
        ]
        .map(LayerGenerator::name),
    )
    .try_map(|s| LayerGenerator::parse(&s).ok_or_else(|| format!("unknown layer generator {s}")))
}

/// Full or dual resolution (`--resolution`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ResolutionName {
    /// Every kernel at the output size.
    Full,
    /// Large radius on every layer at half resolution, small radius at full resolution,
    /// joined by a bilateral upsample.
    Dual,
    /// Dual where the image is large enough for it to pay, full below (the plan says which).
    Auto,
}

impl ResolutionName {
    pub fn name(self) -> &'static str {
        match self {
            ResolutionName::Full => "full",
            ResolutionName::Dual => "dual",
            ResolutionName::Auto => "auto",
        }
    }

    /// The pipeline's resolution: dual (or auto) with the crate's defaults.
    pub fn resolution(self) -> layered_ao::pipeline::Resolution {
        match self {
            ResolutionName::Full => layered_ao::pipeline::Resolution::Full,
            ResolutionName::Dual => layered_ao::pipeline::Resolution::dual(),
            ResolutionName::Auto => layered_ao::pipeline::Resolution::auto(),
        }
    }
}

/// An image side in pixels, 1..=[`MAX_SIDE_PX`].
/// `--outputs`: a list [`layered_ao::pipeline::Outputs::parse`] reads, kept as given (so a
/// saved configuration shows it so).
pub fn outputs_list(s: &str) -> Result<String, String> {
    layered_ao::pipeline::Outputs::parse(s).map_err(|e| e.to_string())?;
    Ok(s.to_string())
}

pub fn side_px(s: &str) -> Result<u32, String> {
    match s.trim().parse::<u32>() {
        Ok(n) if (1..=MAX_SIDE_PX).contains(&n) => Ok(n),
        _ => Err(format!("expected a whole number of pixels, 1 to {MAX_SIDE_PX}")),
    }
}

/// A layer count, 1..=MAX_LAYERS (the peel's own limit: kernels bind at most that many).
pub fn layers(s: &str) -> Result<u32, String> {
    let max = layered_ao::peel::MAX_LAYERS;
    match s.trim().parse::<u32>() {
        Ok(k) if (1..=max).contains(&k) => Ok(k),
        _ => Err(format!("expected a layer count, 1 to {max}")),
    }
}

/// A count of at least 1.
pub fn count(s: &str) -> Result<u32, String> {
    match s.trim().parse::<u32>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err("expected a whole number, at least 1".into()),
    }
}

/// A finite number.
pub fn finite(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err("expected a finite number".into()),
    }
}

/// A finite number above 0.
pub fn positive(s: &str) -> Result<f32, String> {
    match finite(s)? {
        x if x > 0.0 => Ok(x),
        _ => Err("must be greater than 0".into()),
    }
}

/// A finite number of at least 0.
pub fn non_negative(s: &str) -> Result<f32, String> {
    match finite(s)? {
        x if x >= 0.0 => Ok(x),
        _ => Err("must not be negative".into()),
    }
}

/// A point or direction `x,y,z`.
pub fn vec3(s: &str) -> Result<Vec3, String> {
    let parts: Vec<&str> = s.split(',').collect();
    let bad = || "expected three finite numbers x,y,z".to_string();
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut c = [0f32; 3];
    for (slot, p) in c.iter_mut().zip(&parts) {
        *slot = finite(p).map_err(|_| bad())?;
    }
    Ok(Vec3::from_array(c))
}

/// A path that is not empty.
pub fn path(s: &str) -> Result<std::path::PathBuf, String> {
    match s.is_empty() {
        true => Err("expected a path".into()),
        false => Ok(s.into()),
    }
}

/// A built-in scene's name.
pub fn builtin_scene(s: &str) -> Result<String, String> {
    match BUILTIN_NAMES.contains(&s) {
        true => Ok(s.to_string()),
        false => Err(format!(
            "not a built-in scene; built-in scenes: {}",
            BUILTIN_NAMES.join(", ")
        )),
    }
}

/// Directions x steps, `DxS` (e.g. `8x6`).
pub fn samples(s: &str) -> Result<(u32, u32), String> {
    let bad = || "expected DxS, directions x steps, e.g. 8x6".to_string();
    let (d, st) = s.split_once('x').ok_or_else(bad)?;
    Ok((count(d).map_err(|_| bad())?, count(st).map_err(|_| bad())?))
}

/// `--guard-band PX|auto|off`: the G-buffer's border beyond the frame, saved as it is written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GuardBandFlag(pub layered_ao::pipeline::GuardBand);

impl GuardBandFlag {
    pub fn band(self) -> layered_ao::pipeline::GuardBand {
        self.0
    }
}

impl std::fmt::Display for GuardBandFlag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use layered_ao::pipeline::GuardBand;
        match self.0 {
            GuardBand::Off => f.write_str("off"),
            GuardBand::Auto => f.write_str("auto"),
            GuardBand::Px(px) => write!(f, "{px}"),
        }
    }
}

impl Serialize for GuardBandFlag {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// Parses `--guard-band`: a pixel count (0 is off), `auto` or `off`.
pub fn guard_band(s: &str) -> Result<GuardBandFlag, String> {
    use layered_ao::pipeline::GuardBand;
    match s.trim() {
        "auto" => Ok(GuardBandFlag(GuardBand::Auto)),
        "off" | "0" => Ok(GuardBandFlag(GuardBand::Off)),
        px => match px.parse::<u32>() {
            Ok(n) if n <= MAX_SIDE_PX => Ok(GuardBandFlag(GuardBand::Px(n))),
            _ => Err(format!(
                "expected a border in pixels (0 to {MAX_SIDE_PX}), `auto` or `off`"
            )),
        },
    }
}
