//! The command line of the minimal engine.

use crate::common::values::{self, ResolutionName};
use clap::error::ErrorKind;
use clap::{CommandFactory, Parser};
use layered_ao::ao::AoMethod;
use layered_ao::pipeline::{Outputs, MAX_FRAMES_IN_FLIGHT};
use std::path::PathBuf;

const ABOUT: &str = "A minimal engine (its own instance, device, allocator, command buffers and depth \
pre-pass) that records the crate's AO into its own command buffers while the camera orbits, and writes \
the last frame's AO as ao.png; with --outputs bent-normals,ssdo also the bent normals and SSDO the crate \
wrote into the engine's images, as bent_normal.png and ssdo.png.";

#[derive(Debug, Parser)]
#[command(name = "integrate", version, about = ABOUT)]
pub struct Options {
    /// Built-in scene
    #[arg(long, default_value = "cornell", value_parser = values::builtin_scene)]
    pub scene: String,
    /// Image width in pixels (320 x 240: a lavapipe frame in well under a second, creases
    /// still visible)
    #[arg(long, value_name = "W", default_value_t = 320, value_parser = values::side_px, allow_negative_numbers = true)]
    pub width: u32,
    /// Image height in pixels
    #[arg(long, value_name = "H", default_value_t = 240, value_parser = values::side_px, allow_negative_numbers = true)]
    pub height: u32,
    /// Frames rendered, 3 degrees of orbit each (a few show that the frames reuse their
    /// resources)
    #[arg(long, value_name = "N", default_value_t = 4, value_parser = values::count, allow_negative_numbers = true)]
    pub frames: u32,
    /// Command buffers the engine records ahead of the GPU (2: double buffering, the usual
    /// engine's)
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=MAX_FRAMES_IN_FLIGHT as i64), allow_negative_numbers = true)]
    pub frames_in_flight: u32,
    /// AO method
    #[arg(long, default_value = "gtao", value_parser = values::method())]
    pub method: AoMethod,
    /// What the crate writes into the engine's images, a comma-separated list of ao,
    /// bent-normals, ssdo (the AO always): bent normals stored into an RGBA16F image, SSDO added
    /// into the engine's RGBA16F lit image (over its depth input, from the albedo its depth
    /// pre-pass writes)
    #[arg(long, value_name = "LIST", default_value = "ao", value_parser = outputs_list)]
    pub outputs: Outputs,
    /// The crate depth-peels the engine's vertex and index buffers instead of reading the
    /// engine's depth pre-pass
    #[arg(long)]
    pub peel: bool,
    /// Layers peeled (with --peel) [default: 4, the entry and exit of two nested objects]
    #[arg(long, value_name = "K", value_parser = values::layers, allow_negative_numbers = true)]
    pub layers: Option<u32>,
    /// Hand the crate the engine's normals (without --peel; else they are reconstructed from
    /// depth)
    #[arg(long)]
    pub engine_normals: bool,
    /// full, or dual: large radius at half resolution, small at full
    #[arg(long, value_enum, default_value_t = ResolutionName::Full)]
    pub resolution: ResolutionName,
    /// Filter the AO across the orbiting frames
    #[arg(long)]
    pub temporal: bool,
    /// The crate makes its own allocator instead of sharing the engine's
    #[arg(long)]
    pub own_allocator: bool,
    /// Print the frame plan
    #[arg(long)]
    pub print_plan: bool,
    /// Khronos validation with synchronization validation (also LAYERED_AO_VALIDATION=1); any
    /// message fails the run
    #[arg(long)]
    pub validation: bool,
    /// Output directory
    #[arg(long, value_name = "DIR", default_value = "out/integrate", value_parser = values::path)]
    pub out: PathBuf,
}

/// Layers when `--layers` is not given: the peel's default.
const DEFAULT_LAYERS: u32 = 4;

impl Options {
    pub fn layers(&self) -> u32 {
        self.layers.unwrap_or(DEFAULT_LAYERS)
    }
}

/// The flags, checked against each other.
pub fn parse() -> Result<Options, clap::Error> {
    let o = Options::try_parse()?;
    let conflict = |m: &str| Err(Options::command().error(ErrorKind::ArgumentConflict, m));
    if o.layers.is_some() && !o.peel {
        return conflict("--layers needs --peel (the engine's depth buffer holds one layer)");
    }
    if o.engine_normals && o.peel {
        return conflict("--engine-normals with --peel: the peel makes its own normals");
    }
    if o.outputs.any() && !o.method.has_directional() {
        return conflict(&format!(
            "--outputs {}: {} reads no normals, so it has no directions for bent normals or SSDO",
            o.outputs.names().join(","),
            o.method.name()
        ));
    }
    Ok(o)
}

fn outputs_list(s: &str) -> Result<Outputs, String> {
    Outputs::parse(s).map_err(|e| e.to_string())
}
