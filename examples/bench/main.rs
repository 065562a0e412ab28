//! The benchmark: error against GPU time for every method, preset, layer count and resolution,
//! on the built-in scenes or the generated corpus's tuning or held-out scenes.
//!
//! `cargo run --release --example bench` runs the main job (every method, low and high
//! presets, K = 1 and 4, full and dual resolution, every built-in scene, at 320x240) and
//! writes, into `out/bench/`: `results.csv`, `results.json`, `results.md` (per set: tables per
//! family, ratios, summary, a table per view), `plot_<set>.png`/`.svg` (RMSE against GPU time,
//! each configuration's mean over the set), `plot_<view>.png`/`.svg` and `sheet_<view>.png`
//! (reference, AO and error heat maps). `--corpus held-out` runs the held-out scenes, `--full`
//! the full sweep. References are cached in `out/cache/`, so a second run only measures the
//! GPU. `--help` lists the flags; `--config out/bench/results.json` runs a saved sweep again.

mod cli;
#[path = "../common/mod.rs"]
mod common;
mod corpus_targets;
mod directional;
mod font;
mod gbuffer;
mod output;
mod pictures;
mod plot;
mod progress;
mod scenes;
mod sheet;
mod summary;
mod sweep;
mod tables;
mod tiles;

use std::process::ExitCode;

fn main() -> ExitCode {
    let args = match cli::parse(std::env::args_os()) {
        Ok(a) => a,
        Err(e) => return common::usage_exit(e),
    };
    let outcome = if args.tiles {
        tiles::run(&args)
    } else {
        sweep::run(&args).and_then(|results| output::write_all(&args, &results))
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench: {e}");
            ExitCode::FAILURE
        }
    }
}
