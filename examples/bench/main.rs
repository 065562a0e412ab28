//! The benchmark: error against GPU time for every method, preset and layer
//! count on the built-in scenes.
//!
//! `cargo run --release --example bench` sweeps everything at 160x120 and writes, into
//! `out/bench/`: `results.csv`, `results.json`, `results.md` (a table per scene and the ratios),
//! `plot.png` (RMSE against GPU time over all scenes), `plot_<scene>.png` and
//! `sheet_<scene>.png` (reference, each method's AO and error heat map). References are cached
//! in `out/cache/`, so a second run only measures the GPU. `--help` lists the flags;
//! `--config out/bench/results.json` runs a saved sweep again.

mod cli;
#[path = "../common/mod.rs"]
mod common;
mod gbuffer;
mod output;
mod pictures;
mod summary;
mod sweep;
mod tiles;

use std::process::ExitCode;

fn main() -> ExitCode {
    let args = match cli::parse(std::env::args_os()) {
        Ok(a) => a,
        Err(e) => {
            // Help and version on stdout with status 0, mistakes on stderr with status 2.
            let _ = e.print();
            return ExitCode::from(e.exit_code().clamp(0, 255) as u8);
        }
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
