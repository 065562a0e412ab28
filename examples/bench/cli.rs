//! The benchmark's command line. Everything has a default: `cargo run --release --example
//! bench` with no arguments runs the main job (what tells a user most, in minutes on two CPU
//! cores); `--full` sweeps every preset and layer count; `--quick` shrinks whatever was not
//! given for tests; `--config results.json` runs a saved sweep again.

use crate::common::config;
use crate::common::values::{self, GuardBandFlag, ResolutionName};
use crate::scenes;
use clap::{CommandFactory, Parser};
use layered_ao::ao::{AoMethod, Preset};
use layered_ao::pipeline::{GuardBand, Outputs};
use layered_ao::scene::corpus::Corpus;
use layered_ao::vk::DeviceChoice;
use serde::{Deserialize, Serialize};
use std::ffi::OsString;
use std::path::PathBuf;

const ABOUT: &str = "Error against GPU time for every method, preset, layer count and resolution, on the \
built-in scenes or the scene corpus.";

const LONG_ABOUT: &str = "\
Error against GPU time for every method, preset, layer count and resolution, on the built-in
scenes (default) or the generated corpus's tuning or held-out scenes. Writes results.csv,
results.json (with the flags under \"config\": --config results.json runs the same sweep
again), results.md (per set: a table per family, geometric means per family, the ratios and
the targets), plot_<set>.png/.svg (RMSE against GPU time, each configuration's mean over the
set's views), and per view plot_<view>.png and sheet_<view>.png (reference, AO and error heat
maps). References are cached, so a second run only measures the GPU.";

/// Which scenes run (`--corpus`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CorpusName {
    /// The eight built-in scenes (where the crate's parameters were chosen).
    Builtin,
    /// The generated corpus's tuning scenes, every camera.
    Tuning,
    /// The generated corpus's held-out scenes, every camera (measured on, never tuned on).
    HeldOut,
    /// The built-in scenes and the whole corpus, each set reported apart.
    All,
}

impl CorpusName {
    pub fn corpus(self) -> Corpus {
        match self {
            CorpusName::Builtin => Corpus::Builtin,
            CorpusName::Tuning => Corpus::Tuning,
            CorpusName::HeldOut => Corpus::HeldOut,
            CorpusName::All => Corpus::All,
        }
    }
}

/// The flags as given (clap) and as saved under `"config"` in results.json (serde).
#[derive(Clone, Debug, PartialEq, Parser, Serialize)]
#[command(name = "bench", version, about = ABOUT, long_about = LONG_ABOUT)]
pub struct Flags {
    /// For tests: 48x36, halo and plane (or the set's first two scenes), 1 warm-up and 3 timed
    /// frames, 64 rays (what is given explicitly is kept); its timings are not medians of 20
    /// and are marked as such
    #[arg(long, conflicts_with = "full")]
    pub quick: bool,
    /// The full sweep: every preset, K = 1, 2 and 4, 160x120, 20 timed frames (what is given
    /// explicitly is kept); it prints its estimated time before it starts
    #[arg(long)]
    pub full: bool,
    /// Instead of the sweep, K = 4 against K = 1 AO time with and without tile lists on `plane`
    /// with a small floating box (writes tiles.md)
    #[arg(long)]
    pub tiles: bool,
    /// The scene set: the built-in scenes, the corpus's tuning or held-out scenes, or all
    #[arg(long, value_enum, default_value = "builtin")]
    pub corpus: CorpusName,
    /// Scenes of the set, comma-separated [default: every scene of the set]
    #[arg(long, value_delimiter = ',', value_parser = known_scene)]
    pub scenes: Option<Vec<String>>,
    /// Methods, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "ssao,ssao-normal,hbao,gtao", value_parser = values::method())]
    pub methods: Vec<AoMethod>,
    /// Presets, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "low,high", value_parser = values::preset())]
    pub presets: Vec<Preset>,
    /// Layer counts K, comma-separated
    #[arg(long, value_delimiter = ',', default_value = "1,4", value_parser = values::layers)]
    pub layers: Vec<u32>,
    /// How the layers are made: peel, fragments or auto (see render --help)
    #[arg(long, default_value = "peel", value_parser = values::generator())]
    pub gbuffer_method: layered_ao::peel::LayerGenerator,
    /// Resolutions, comma-separated
    #[arg(long, value_enum, value_delimiter = ',', default_value = "full,dual")]
    pub resolutions: Vec<ResolutionName>,
    /// What each configuration computes besides its timing and k_A error: a comma-separated list
    /// of ao, bent-normals, ssdo
    ///
    /// With bent normals or SSDO, each configuration of gtao, hbao and ssao-normal also runs one
    /// frame of a peel pipeline with those outputs and reports their error against the
    /// directional reference (bent-normal mean and p95 angle, SSDO RMSE and PSNR, the AO-only
    /// baseline's RMSE) and that frame's AO time; ssao reads no normals and has neither. Each
    /// view then also gets ssdo_<view>.png.
    #[arg(long, value_name = "LIST", default_value = "ao", value_parser = values::outputs_list)]
    pub outputs: String,
    /// Image width in pixels
    ///
    /// 320 x 240 by default: the half-resolution grid of dual resolution still resolves the
    /// scenes' small occluders there (at 160 x 120 it does not), and the main job stays within
    /// five minutes on two CPU cores under lavapipe.
    #[arg(long, value_name = "W", default_value_t = DEFAULT_SIZE_PX.0, value_parser = values::side_px, allow_negative_numbers = true)]
    pub width: u32,
    /// Image height in pixels
    #[arg(long, value_name = "H", default_value_t = DEFAULT_SIZE_PX.1, value_parser = values::side_px, allow_negative_numbers = true)]
    pub height: u32,
    /// The G-buffer's border beyond the frame, so that occluders just off screen count: pixels,
    /// `auto` (a fifth of the smaller side, at most the kernels' radius) or `off`
    #[arg(long, value_name = "PX|auto|off", default_value = "auto", value_parser = values::guard_band)]
    pub guard_band: GuardBandFlag,
    /// Timed frames per configuration; the median is reported
    ///
    /// 5 by default (after 1 warm-up), so the main job fits its five minutes on two CPU cores;
    /// `--full` takes 20 after 3.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_FRAMES, value_parser = values::count, allow_negative_numbers = true)]
    pub frames: u32,
    /// Untimed frames first (the first frames pay for compilation and cold caches)
    #[arg(long, value_name = "N", default_value_t = DEFAULT_WARMUP, allow_negative_numbers = true)]
    pub warmup: u32,
    /// Rays per pixel of the ray-traced reference (its standard error falls as 1/sqrt(N); the
    /// report states it per view)
    ///
    /// 256 by default: a mean standard error of about 0.0125 on the built-in scenes at 320 x
    /// 240, below the error of every configuration; `--full` takes 512.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_REFERENCE_RAYS, value_parser = values::count, allow_negative_numbers = true)]
    pub reference: u32,
    /// Output directory
    #[arg(long, value_name = "DIR", default_value = "out/bench", value_parser = values::path)]
    pub out: PathBuf,
    /// Reference cache directory (shared with render)
    #[arg(long, visible_alias = "cache-dir", value_name = "DIR", default_value = "out/cache", value_parser = values::path)]
    pub cache: PathBuf,
    /// A device name substring or index [default: the best device]
    #[arg(long, value_name = "NAME|INDEX")]
    pub device: Option<String>,
    /// Run the sweep saved in an earlier run's results.json; flags given beside it override it
    #[arg(long, value_name = "FILE")]
    #[serde(skip)]
    pub config: Option<PathBuf>,
}

/// The main job's image size, frames and reference rays (see `--width`).
pub const DEFAULT_SIZE_PX: (u32, u32) = (320, 240);
pub const DEFAULT_FRAMES: u32 = 5;
pub const DEFAULT_WARMUP: u32 = 1;
pub const DEFAULT_REFERENCE_RAYS: u32 = 256;

fn known_scene(s: &str) -> Result<String, String> {
    match scenes::is_known(s) {
        true => Ok(s.to_string()),
        false => Err(format!(
            "not a scene; built-in scenes: {} (corpus scenes: see --corpus)",
            scenes::builtin_list()
        )),
    }
}

/// The benchmark's configuration, resolved.
#[derive(Clone, Debug)]
pub struct BenchArgs {
    pub corpus: Corpus,
    /// Scenes of the set to keep; `None`: all of them.
    pub scenes: Option<Vec<String>>,
    pub methods: Vec<AoMethod>,
    pub presets: Vec<Preset>,
    pub layers: Vec<u32>,
    pub gbuffer_method: layered_ao::peel::LayerGenerator,
    /// "full" and/or "dual".
    pub resolutions: Vec<&'static str>,
    pub width: u32,
    pub height: u32,
    pub guard_band: GuardBand,
    pub warmup: usize,
    pub frames: usize,
    pub reference_rays: u32,
    pub out: PathBuf,
    pub cache: PathBuf,
    pub device: DeviceChoice,
    pub quick: bool,
    pub tiles: bool,
    /// Bent normals and SSDO where `--outputs` asks for them.
    pub outputs: Outputs,
    /// The flags after `--quick`/`--full` and `--config`, for results.json's `"config"`.
    pub flags: Flags,
}

/// Parses the command line (the program name first), with `--config`'s saved flags where
/// given; `--quick` or `--full` then set what neither gave.
pub fn parse(args: impl IntoIterator<Item = OsString>) -> Result<BenchArgs, clap::Error> {
    let parsed = config::parse::<Flags>(args, |f| f.config.as_deref())?;
    let mut f = parsed.flags;
    let free = |id: &str| !parsed.given.contains(id);
    let corpus = f.corpus.corpus();
    if f.quick {
        if free("width") {
            f.width = 48;
        }
        if free("height") {
            f.height = 36;
        }
        if free("scenes") {
            f.scenes = Some(match corpus {
                Corpus::Builtin => vec!["halo".into(), "plane".into()],
                _ => scenes::names(corpus)
                    .iter()
                    .take(2)
                    .map(|s| s.to_string())
                    .collect(),
            });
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
    if f.full {
        if free("presets") {
            f.presets = Preset::ALL.to_vec();
        }
        if free("layers") {
            f.layers = vec![1, 2, 4];
        }
        if free("width") {
            f.width = 160;
        }
        if free("height") {
            f.height = 120;
        }
        if free("frames") {
            f.frames = layered_ao::timing::TIMED_FRAMES as u32;
        }
        if free("warmup") {
            f.warmup = layered_ao::timing::WARMUP_FRAMES as u32;
        }
        if free("reference") {
            f.reference = 512;
        }
    }
    if let Some(names) = &f.scenes {
        let members = scenes::names(corpus);
        if let Some(bad) = names.iter().find(|n| !members.contains(&n.as_str())) {
            return Err(Flags::command().error(
                clap::error::ErrorKind::ValueValidation,
                format!(
                    "--scenes: `{bad}` is not in the set `{}` (its scenes: {})",
                    corpus.name(),
                    members.join(", ")
                ),
            ));
        }
    }
    Ok(BenchArgs {
        corpus,
        scenes: f.scenes.clone(),
        methods: f.methods.clone(),
        presets: f.presets.clone(),
        layers: f.layers.clone(),
        gbuffer_method: f.gbuffer_method,
        resolutions: f.resolutions.iter().map(|r| r.name()).collect(),
        width: f.width,
        height: f.height,
        guard_band: f.guard_band.band(),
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
        // Checked by the flag's parser.
        outputs: Outputs::parse(&f.outputs).unwrap_or_default(),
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
    fn defaults_are_the_main_job_and_quick_and_full_set_what_was_not_given() {
        let a = run(&[]).unwrap();
        // The main job computes k_A alone.
        assert!(!a.outputs.any());
        let o = run(&["--outputs", "ao,bent-normals,ssdo"]).unwrap().outputs;
        assert!(o.bent_normals && o.ssdo);
        assert_eq!(
            (
                a.width,
                a.height,
                a.frames as u32,
                a.warmup as u32,
                a.reference_rays
            ),
            (
                DEFAULT_SIZE_PX.0,
                DEFAULT_SIZE_PX.1,
                DEFAULT_FRAMES,
                DEFAULT_WARMUP,
                DEFAULT_REFERENCE_RAYS
            )
        );
        assert_eq!((a.corpus, a.scenes.clone()), (Corpus::Builtin, None));
        assert_eq!(a.guard_band, GuardBand::Auto);
        assert_eq!(
            (a.methods.len(), a.presets.clone(), a.layers.clone()),
            (4, vec![Preset::Low, Preset::High], vec![1, 4])
        );
        assert_eq!(a.resolutions, ["full", "dual"]);
        let q = run(&["--quick", "--width", "64", "--methods", "hbao,gtao"]).unwrap();
        assert_eq!(
            (q.width, q.height, q.frames, q.warmup, q.reference_rays),
            (64, 36, 3, 1, 64)
        );
        assert_eq!(q.scenes, Some(vec!["halo".to_string(), "plane".to_string()]));
        assert_eq!(q.methods, [AoMethod::Hbao, AoMethod::Gtao]);
        let f = run(&["--full", "--frames", "7"]).unwrap();
        assert_eq!(
            (f.width, f.height, f.frames, f.reference_rays),
            (160, 120, 7, 512)
        );
        assert_eq!((f.presets.len(), f.layers.clone()), (4, vec![1, 2, 4]));
    }

    #[test]
    fn corpus_and_guard_band_parse() {
        let h = run(&["--corpus", "held-out", "--guard-band", "12"]).unwrap();
        assert_eq!((h.corpus, h.guard_band), (Corpus::HeldOut, GuardBand::Px(12)));
        assert_eq!(run(&["--guard-band", "off"]).unwrap().guard_band, GuardBand::Off);
        let q = run(&["--corpus", "tuning", "--quick"]).unwrap();
        let names = q.scenes.unwrap();
        assert_eq!(names.len(), 2);
        assert!(names.iter().all(|n| layered_ao::scene::corpus::spec(n)
            .is_some_and(|s| s.split() == layered_ao::scene::corpus::Split::Tuning)));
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
            (&["--corpus", "heldout"], "--corpus"),
            (&["--guard-band", "wide"], "--guard-band"),
            // A built-in scene is not in the held-out set.
            (&["--corpus", "held-out", "--scenes", "cornell"], "--scenes"),
            (&["--quick", "--full"], "--full"),
            (&["--outputs", "ao,shadows"], "--outputs"),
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
        assert_eq!(changed.scenes, Some(vec!["cornell".to_string()]));
    }
}
