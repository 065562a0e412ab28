//! Command line of the benchmark. Everything has a default, so `cargo run --release --example
//! bench` with no arguments runs the full sweep.

use layered_ao::ao::{AoMethod, Preset};
use layered_ao::scene::builtin::BUILTIN_NAMES;
use layered_ao::vk::DeviceChoice;
use std::path::PathBuf;

/// Default size: 160x120 keeps the full sweep (8 scenes x 4 methods x 4 presets x 3 layer
/// counts, 23 frames each) to a few minutes on two CPU cores under lavapipe, while creases,
/// contacts and silhouettes still span several pixels.
pub const DEFAULT_SIZE_PX: (u32, u32) = (160, 120);
/// Reference rays per pixel: 512 gives a mean standard error around 0.01 on the built-in
/// scenes, below the error of every configuration, and takes seconds per scene (then cached).
pub const DEFAULT_REFERENCE_RAYS: u32 = 512;

#[derive(Clone, Debug)]
pub struct BenchArgs {
    pub scenes: Vec<String>,
    pub methods: Vec<AoMethod>,
    pub presets: Vec<Preset>,
    pub layers: Vec<u32>,
    /// "full" and/or "dual".
    pub resolutions: Vec<&'static str>,
    pub width: u32,
    pub height: u32,
    pub warmup: usize,
    pub frames: usize,
    pub reference_rays: u32,
    pub out: PathBuf,
    pub cache: PathBuf,
    pub device: DeviceChoice,
    pub quick: bool,
    /// Only the tile-list measurement (K = 4 against K = 1 with and without tile lists on a
    /// scene whose second layer covers little; `tiles.md`), no sweep.
    pub tiles: bool,
}

impl Default for BenchArgs {
    fn default() -> Self {
        Self {
            scenes: BUILTIN_NAMES.iter().map(|s| s.to_string()).collect(),
            methods: AoMethod::ALL.to_vec(),
            presets: Preset::ALL.to_vec(),
            layers: vec![1, 2, 4],
            resolutions: vec!["full", "dual"],
            width: DEFAULT_SIZE_PX.0,
            height: DEFAULT_SIZE_PX.1,
            warmup: layered_ao::timing::WARMUP_FRAMES,
            frames: layered_ao::timing::TIMED_FRAMES,
            reference_rays: DEFAULT_REFERENCE_RAYS,
            out: PathBuf::from("out/bench"),
            cache: PathBuf::from("out/cache"),
            device: DeviceChoice::Auto,
            quick: false,
            tiles: false,
        }
    }
}

pub const USAGE: &str = "\
usage: bench [--quick] [--scenes a,b] [--methods ssao,ssao-normal,hbao,gtao]
             [--presets low,medium,high,ultra] [--layers 1,2,4] [--resolutions full,dual] [--size WxH]
             [--frames N] [--warmup N] [--reference N] [--out DIR] [--cache DIR]
             [--device NAME|INDEX] [--tiles]
--quick: 48x36, two scenes, low and high presets, 1 warm-up and 3 timed frames, 64 rays
         (for tests; timings from it are not medians of 20 and are marked as such)
--tiles: instead of the sweep, K = 4 against K = 1 AO time with and without tile lists on
         `plane` with a small floating box (writes tiles.md)";

pub fn parse(mut args: impl Iterator<Item = String>) -> Result<BenchArgs, String> {
    let mut a = BenchArgs::default();
    let mut explicit_size = false;
    let mut explicit = Vec::new();
    while let Some(flag) = args.next() {
        let mut value = || {
            args.next()
                .ok_or_else(|| format!("{flag} needs a value\n{USAGE}"))
        };
        match flag.as_str() {
            "--quick" => a.quick = true,
            "--tiles" => a.tiles = true,
            "--scenes" => {
                let v = value()?;
                a.scenes = list(&v);
                if let Some(bad) = a.scenes.iter().find(|s| !BUILTIN_NAMES.contains(&s.as_str())) {
                    return Err(format!(
                        "unknown scene {bad:?}; built-in scenes: {}",
                        BUILTIN_NAMES.join(", ")
                    ));
                }
                explicit.push("scenes");
            }
            "--methods" => {
                a.methods = list(&value()?)
                    .iter()
                    .map(|m| AoMethod::parse(m))
                    .collect::<Result<_, _>>()
                    .map_err(|e| e.to_string())?;
                explicit.push("methods");
            }
            "--presets" => {
                a.presets = list(&value()?)
                    .iter()
                    .map(|p| Preset::parse(p))
                    .collect::<Result<_, _>>()
                    .map_err(|e| e.to_string())?;
                explicit.push("presets");
            }
            "--layers" => {
                a.layers = list(&value()?)
                    .iter()
                    .map(|k| match k.parse::<u32>() {
                        Ok(k) if (1..=layered_ao::peel::MAX_LAYERS).contains(&k) => Ok(k),
                        _ => Err(format!(
                            "--layers: {k:?} is not in 1..={}",
                            layered_ao::peel::MAX_LAYERS
                        )),
                    })
                    .collect::<Result<_, _>>()?;
                explicit.push("layers");
            }
            "--resolutions" => {
                a.resolutions = list(&value()?)
                    .iter()
                    .map(|r| match r.as_str() {
                        "full" => Ok("full"),
                        "dual" => Ok("dual"),
                        other => Err(format!("--resolutions: {other:?} is neither full nor dual")),
                    })
                    .collect::<Result<_, _>>()?;
            }
            "--size" => {
                let v = value()?;
                let (w, h) = v
                    .split_once('x')
                    .ok_or_else(|| format!("--size {v:?}: expected WxH"))?;
                a.width = positive(&flag, w)?;
                a.height = positive(&flag, h)?;
                explicit_size = true;
            }
            "--frames" => {
                a.frames = positive(&flag, &value()?)? as usize;
                explicit.push("frames");
            }
            "--warmup" => {
                a.warmup = value()?.parse().map_err(|_| format!("{flag}: not a count"))?;
                explicit.push("warmup");
            }
            "--reference" => {
                a.reference_rays = positive(&flag, &value()?)?;
                explicit.push("reference");
            }
            "--out" => a.out = PathBuf::from(value()?),
            "--cache" => a.cache = PathBuf::from(value()?),
            "--device" => a.device = DeviceChoice::parse(&value()?),
            "--help" | "-h" => return Err(USAGE.to_string()),
            other => return Err(format!("unknown flag {other:?}\n{USAGE}")),
        }
    }
    if a.quick {
        // Quick mode shrinks whatever was not set explicitly.
        if !explicit_size {
            (a.width, a.height) = (48, 36);
        }
        if !explicit.contains(&"scenes") {
            a.scenes = vec!["halo".into(), "plane".into()];
        }
        if !explicit.contains(&"presets") {
            a.presets = vec![Preset::Low, Preset::High];
        }
        if !explicit.contains(&"frames") {
            a.frames = 3;
        }
        if !explicit.contains(&"warmup") {
            a.warmup = 1;
        }
        if !explicit.contains(&"reference") {
            a.reference_rays = 64;
        }
    }
    Ok(a)
}

fn list(v: &str) -> Vec<String> {
    v.split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

fn positive(flag: &str, v: &str) -> Result<u32, String> {
    match v.parse::<u32>() {
        Ok(n) if n > 0 && n <= 16384 => Ok(n),
        _ => Err(format!("{flag}: {v:?} is not a whole number in 1..=16384")),
    }
}
