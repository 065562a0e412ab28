//! Renders one configuration of DESIGN.md §8: loads a scene, peels it into a multi-layer
//! G-buffer on the GPU, and writes the layers, the frame plan and the metrics.
//!
//! `cargo run --release --example render -- [flags]` (`--help` lists them). Today it runs the
//! depth-peeling pass; the AO flags of the contract are accepted and checked, then refused as
//! not implemented yet (see [`ao_request`], the one place that will turn them into AO passes).

mod cli;
mod error;
mod json;
mod output;
mod setup;

use cli::{AoArgs, Command, Options};
use error::RenderError;
use layered_ao::peel::{DepthPeeler, GpuMesh, LayeredGBuffer, PeelSettings};
use layered_ao::vk::{Gpu, GpuOptions};
use std::process::ExitCode;

/// Peels run before timing starts, so pipeline compilation, first-touch allocation and cache
/// warm-up do not land in the measurement (DESIGN §10).
const WARMUP_FRAMES: usize = 3;
/// Peels timed; the median of these is reported (DESIGN §10 asks for at least 20).
const TIMED_FRAMES: usize = 20;

fn main() -> ExitCode {
    let command = match cli::parse(std::env::args_os().skip(1)) {
        Ok(c) => c,
        Err(e) => {
            let e = RenderError::from(e);
            warn(&e.to_string());
            return e.exit_code();
        }
    };
    match command {
        Command::Help => {
            say(cli::USAGE);
            ExitCode::SUCCESS
        }
        Command::Run(options) => match run(&options) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                warn(&e.to_string());
                e.exit_code()
            }
        },
    }
}

/// Writes to stdout. Errors (a closed pipe, as in `render | head -1`) are ignored: the files
/// are the results, and `print!` would panic instead.
fn say(text: &str) {
    use std::io::Write as _;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}

/// Writes one `render: ...` line to stderr, ignoring errors for the same reason as [`say`].
pub fn warn(message: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr().lock(), "render: {message}");
}

/// The AO configuration the command line asks for. Every AO flag is checked by the parser;
/// until the AO passes exist, asking for any of them is refused here, before any work is done.
/// `--reference 0` means "no ground truth" and is accepted.
fn ao_request(ao: &AoArgs) -> Result<(), RenderError> {
    let asked = [
        ("--method", ao.method.is_some()),
        ("--preset", ao.preset.is_some()),
        ("--resolution", ao.resolution.is_some()),
        ("--radius", ao.radius.is_some()),
        ("--reference", ao.reference_rays.is_some_and(|n| n > 0)),
    ];
    match asked.iter().find(|(_, given)| *given) {
        Some((flag, _)) => Err(RenderError::NotImplemented { flag }),
        None => Ok(()),
    }
}

/// Everything measured by one run, for the plan and metrics files.
pub struct Measured {
    pub device: String,
    /// Median GPU time of the whole peel over [`TIMED_FRAMES`] frames, milliseconds.
    pub gbuffer_ms: f64,
    pub frames_timed: usize,
}

fn run(options: &Options) -> Result<(), RenderError> {
    ao_request(&options.ao)?;
    let aspect = options.width_px as f32 / options.height_px as f32;
    let setup = setup::load(&options.scene, &options.camera, aspect)?;
    if let Some(path) = &options.export_gltf {
        output::export_geometry(&setup.flat, path)?;
    }
    std::fs::create_dir_all(&options.out_dir).map_err(|source| RenderError::Io {
        path: options.out_dir.clone(),
        source,
    })?;

    let gpu = Gpu::new(&GpuOptions {
        validation: options.validation,
        device: options.device.clone(),
    })?;
    // Kept past the context's drop: objects leaked at device destruction are reported then.
    let monitor = gpu.validation();
    let device = gpu.device_name().to_string();
    let settings = PeelSettings {
        max_layers: options.layers,
        min_separation: options.min_separation,
        // The normal of layer 0 is previewed; the AO methods that need none will turn this off.
        normals: true,
    };
    let (gbuffer, measured) = {
        let peeler = DepthPeeler::new(&gpu)?;
        let mesh = GpuMesh::upload(&gpu, &setup.flat)?;
        let (gbuffer, gbuffer_ms) = peel_timed(&gpu, &peeler, &mesh, &setup, options, &settings)?;
        let measured = Measured {
            device,
            gbuffer_ms,
            frames_timed: TIMED_FRAMES,
        };
        (gbuffer, measured)
    };
    let layers = output::write_layers(&gpu, &gbuffer, &options.out_dir)?;
    let plan = output::plan_json(&setup, options, &gbuffer);
    if options.print_plan {
        say(&output::plan_text(&setup, options, &gbuffer));
    }
    output::write_text(&options.out_dir.join("plan.json"), &plan.to_pretty())?;
    let summary = format!(
        "{}: {} x {}, {} of {} layers, G-buffer {:.3} ms (median of {} on {})",
        setup.scene_name,
        options.width_px,
        options.height_px,
        gbuffer.layers_used(),
        options.layers,
        measured.gbuffer_ms,
        measured.frames_timed,
        measured.device
    );
    let coverage_px = gbuffer.coverage_px.clone();
    let layers_used = gbuffer.layers_used();
    drop(gbuffer);
    drop(gpu);

    let validation = monitor.as_ref().map(|m| m.counts().total());
    let metrics = output::metrics_json(&setup, options, layers_used, &coverage_px, &measured, validation);
    output::write_text(&options.out_dir.join("metrics.json"), &metrics.to_pretty())?;
    say(&format!(
        "{summary}\nwrote {} files to {}\n",
        layers.files_written,
        options.out_dir.display()
    ));
    match (validation, &monitor) {
        (Some(count), Some(m)) if count > 0 => Err(RenderError::Validation {
            count,
            messages: m.messages(),
        }),
        _ => Ok(()),
    }
}

/// Warm-up peels, then [`TIMED_FRAMES`] timed ones; returns the last G-buffer and the median
/// GPU time. Every peel allocates its own layers, so earlier results are dropped as we go.
fn peel_timed(
    gpu: &Gpu,
    peeler: &DepthPeeler,
    mesh: &GpuMesh,
    setup: &setup::Setup,
    options: &Options,
    settings: &PeelSettings,
) -> Result<(LayeredGBuffer, f64), RenderError> {
    let peel = || {
        peeler.peel(
            gpu,
            mesh,
            &setup.camera,
            options.width_px,
            options.height_px,
            settings,
        )
    };
    for _ in 0..WARMUP_FRAMES {
        drop(peel()?);
    }
    let mut gbuffer = peel()?;
    let mut times_ms = vec![gbuffer.gbuffer_ms];
    for _ in 1..TIMED_FRAMES {
        // Free the previous frame's layers first, so only one G-buffer is alive at a time.
        drop(gbuffer);
        gbuffer = peel()?;
        times_ms.push(gbuffer.gbuffer_ms);
    }
    Ok((gbuffer, median(&mut times_ms)))
}

/// The median (mean of the two middle values for an even count); NaN for no values.
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    match values.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => values[n / 2],
        n => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(super::median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(super::median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(super::median(&mut []).is_nan());
    }
}
