//! The benchmark's command line. Everything has a default, so `cargo run --release --example
//! bench` with no arguments runs the full sweep; `--quick` shrinks whatever was not given;
//! `--config results.json` runs a saved sweep again.

use crate::common::config;
use crate::common::values::{self, ResolutionName};
use clap::Parser;
use layered_ao::ao::{AoMethod, Preset};
use layered_ao::vk::DeviceChoice;
use serde::Serialize;
use std::ffi::OsString;
use std::path::PathBuf;

const ABOUT: &str = "Error against GPU time for every method, preset, layer count and resolution on the \
built-in scenes.";

const LONG_ABOUT: &str = "\
Error against GPU time for every method, preset, layer count and resolution on the built-in
scenes. Writes results.csv, results.json (with the flags under \"config\": --config
results.json runs the same sweep again), results.md (a table per scene, the ratios and the
targets), plot.png (RMSE against GPU time over all scenes), and per scene plot_<scene>.png
and sheet_<scene>.png (reference, AO and error heat maps). References are cached, so a second
run only measures the GPU.";

/// The flags as given (clap) and as saved under `"config"` in results.json (serde).
#[derive(Clone, Debug, PartialEq, Parser, Serialize)]
#[command(name = "bench", version, about = ABOUT, long_about = LONG_ABOUT)]
pub struct Flags {
    /// For tests: 48x36, halo and plane, low and high presets, 1 warm-up and 3 timed frames,
    /// 64 rays (what is given explicitly is kept); its timings are not medians of 20 and are
    /// marked as such
    #[arg(long)]
    pub quick: bool,
    /// Instead of the sweep, K = 4 against K = 1 AO time with and without tile lists on `plane`
    /// with a small floating box (writes tiles.md)
    #[arg(long)]
    pub tiles: bool,
    /// Built-in scenes, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "cornell,halo,nested,thin,stairs,spheres,plane,grazing", value_parser = values::builtin_scene)]
    pub scenes: Vec<String>,
    /// Methods, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "ssao,ssao-normal,hbao,gtao", value_parser = values::method())]
    pub methods: Vec<AoMethod>,
    /// Presets, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "low,medium,high,ultra", value_parser = values::preset())]
    pub presets: Vec<Preset>,
    /// Layer counts K, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "1,2,4", value_parser = values::layers)]
    pub layers: Vec<u32>,
    /// Resolutions, comma-separated
    #[arg(long, value_enum, value_delimiter = ',', default_value = "full,dual")]
    pub resolutions: Vec<ResolutionName>,
    /// Image width in pixels
    ///
    /// 160 x 120 by default: the full sweep (8 scenes x 4 methods x 4 presets x 3 layer counts
    /// x 2 resolutions) stays within a few minutes on two CPU cores under lavapipe, while
    /// creases, contacts and silhouettes still span several pixels.
    #[arg(long, value_name = "W", default_value_t = 160, value_parser = values::side_px, allow_negative_numbers = true)]
    pub width: u32,
    /// Image height in pixels
    #[arg(long, value_name = "H", default_value_t = 120, value_parser = values::side_px, allow_negative_numbers = true)]
    pub height: u32,
    /// Timed frames per configuration; the median is reported (20 is stable to a few percent
    /// on a two-core machine)
    #[arg(long, value_name = "N", default_value_t = layered_ao::timing::TIMED_FRAMES as u32, value_parser = values::count, allow_negative_numbers = true)]
    pub frames: u32,
    /// Untimed frames first (the first frames pay for compilation and cold caches)
    #[arg(long, value_name = "N", default_value_t = layered_ao::timing::WARMUP_FRAMES as u32, allow_negative_numbers = true)]
    pub warmup: u32,
    /// Rays per pixel of the ray-traced reference
    ///
    /// 512 by default: a mean standard error around 0.01 on the built-in scenes, below the
    /// error of every configuration, in seconds per scene (then cached).
    #[arg(long, value_name = "N", default_value_t = 512, value_parser = values::count, allow_negative_numbers = true)]
    pub reference: u32,
    /// Output directory
    #[arg(long, value_name = "DIR", default_value = "out/bench", value_parser = values::path)]
    pub out: PathBuf,
    /// Reference cache directory (shared with render)
    #[arg(long, value_name = "DIR", default_value = "out/cache", value_parser = values::path)]
    pub cache: PathBuf,
    /// A device name substring or index [default: the best device]
    #[arg(long, value_name = "NAME|INDEX")]
    pub device: Option<String>,
    /// Run the sweep saved in an earlier run's results.json; flags given beside it override it
    #[arg(long, value_name = "FILE")]
    #[serde(skip)]
    pub config: Option<PathBuf>,
}

/// The benchmark's configuration, resolved.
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
    pub tiles: bool,
    /// The flags after `--quick` and `--config`, for results.json's `"config"`.
    pub flags: Flags,
}

/// Parses the command line (the program name first), with `--config`'s saved flags where
/// given; `--quick` then shrinks what neither gave.
pub fn parse(args: impl IntoIterator<Item = OsString>) -> Result<BenchArgs, clap::Error> {
    let parsed = config::parse::<Flags>(args, |f| f.config.as_deref())?;
    let mut f = parsed.flags;
    if f.quick {
        let free = |id: &str| !parsed.given.contains(id);
        if free("width") {
            f.width = 48;
        }
        if free("height") {
            f.height = 36;
        }
        if free("scenes") {
            f.scenes = vec!["halo".into(), "plane".into()];
        }
        if free("presets") {
            f.presets = vec![Preset::Low, Preset::High];
        }
        if free("frames") {
            f.frames = 3;
        }
        if free("warmup") {
            f.warmup = 1;
        }
        if free("reference") {
            f.reference = 64;
        }
    }
    Ok(BenchArgs {
        scenes: f.scenes.clone(),
        methods: f.methods.clone(),
        presets: f.presets.clone(),
        layers: f.layers.clone(),
        resolutions: f.resolutions.iter().map(|r| r.name()).collect(),
        width: f.width,
        height: f.height,
        warmup: f.warmup as usize,
        frames: f.frames as usize,
        reference_rays: f.reference,
        out: f.out.clone(),
        cache: f.cache.clone(),
        device: f
            .device
            .as_deref()
            .map_or(DeviceChoice::Auto, DeviceChoice::parse),
        quick: f.quick,
        tiles: f.tiles,
        flags: f,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(args: &[&str]) -> Result<BenchArgs, clap::Error> {
        parse(
            std::iter::once("bench")
                .chain(args.iter().copied())
                .map(OsString::from),
        )
    }

    #[test]
    fn defaults_sweep_everything_and_quick_shrinks_what_was_not_given() {
        let a = run(&[]).unwrap();
        assert_eq!(
            (a.width, a.height, a.frames, a.warmup, a.reference_rays),
            (160, 120, 20, 3, 512)
        );
        assert_eq!(a.scenes.len(), layered_ao::scene::builtin::BUILTIN_NAMES.len());
        assert_eq!(
            (a.methods.len(), a.presets.len(), a.layers.clone()),
            (4, 4, vec![1, 2, 4])
        );
        assert_eq!(a.resolutions, ["full", "dual"]);
        let q = run(&["--quick", "--width", "64", "--methods", "hbao,gtao"]).unwrap();
        assert_eq!(
            (q.width, q.height, q.frames, q.warmup, q.reference_rays),
            (64, 36, 3, 1, 64)
        );
        assert_eq!(q.scenes, ["halo", "plane"]);
        assert_eq!(q.methods, [AoMethod::Hbao, AoMethod::Gtao]);
        assert_eq!(q.presets, [Preset::Low, Preset::High]);
    }

    #[test]
    fn mistakes_name_the_flag() {
        for (args, flag) in [
            (&["--width", "0"][..], "--width"),
            (&["--scenes", "cornell,nowhere"], "--scenes"),
            (&["--methods", "ssao,xyz"], "--methods"),
            (&["--layers", "1,9"], "--layers"),
            (&["--resolutions", "half"], "--resolutions"),
            (&["--frames", "0"], "--frames"),
            (&["--size", "48x36"], "--size"),
        ] {
            let e = run(args).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{args:?}");
            assert!(e.to_string().contains(flag), "{args:?}: {e}");
        }
        assert_eq!(run(&["--help"]).unwrap_err().exit_code(), 0);
    }

    #[test]
    fn a_saved_sweep_runs_again_with_the_flags_beside_it_overriding_it() {
        let first = run(&["--quick", "--scenes", "cornell", "--layers", "1,4"]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("results.json");
        std::fs::write(
            &file,
            serde_json::json!({ "rows": [], "config": first.flags }).to_string(),
        )
        .unwrap();
        let config = file.to_str().unwrap();
        let again = run(&["--config", config]).unwrap();
        assert_eq!(
            Flags {
                config: None,
                ..again.flags.clone()
            },
            first.flags
        );
        let changed = run(&["--config", config, "--frames", "5"]).unwrap();
        assert_eq!(
            (changed.frames, changed.width, changed.layers.clone()),
            (5, 48, vec![1, 4])
        );
        assert_eq!(changed.scenes, ["cornell"]);
    }
}
