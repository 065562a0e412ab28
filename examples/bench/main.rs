//! The benchmark: error against GPU time for every method, preset and layer
//! count on the built-in scenes.
//!
//! `cargo run --release --example bench` sweeps everything at 160x120 and writes, into
//! `out/bench/`: `results.csv`, `results.json`, `results.md` (a table per scene and the ratios),
//! `plot.png` (RMSE against GPU time over all scenes), `plot_<scene>.png` and
//! `sheet_<scene>.png` (reference, each method's AO and error heat map). References are cached
//! in `out/cache/`, so a second run only measures the GPU.

mod args;
mod gbuffer;
mod output;
mod pictures;
mod summary;
mod sweep;
mod tiles;

use std::process::ExitCode;

fn main() -> ExitCode {
    let args = match args::parse(std::env::args().skip(1)) {
        Ok(a) => a,
        Err(message) => {
            eprintln!("bench: {message}");
            return ExitCode::from(2);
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
