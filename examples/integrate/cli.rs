//! The command line of the minimal engine.

use layered_ao::ao::AoMethod;
use layered_ao::pipeline::{Resolution, MAX_FRAMES_IN_FLIGHT};
use std::path::PathBuf;

pub struct Options {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub frames: u32,
    pub frames_in_flight: u32,
    pub method: AoMethod,
    pub engine_normals: bool,
    pub share_allocator: bool,
    pub peel: bool,
    pub layers: u32,
    pub resolution: Resolution,
    pub temporal: bool,
    pub print_plan: bool,
    pub validation: bool,
    pub out: PathBuf,
}

pub enum Command {
    Run(Options),
    Help,
}

pub const USAGE: &str = "\
usage: integrate [flags]

A minimal engine (its own instance, device, allocator, command buffers and depth pre-pass)
that records the crate's AO into its own command buffers while the camera orbits, and writes
the last frame's AO as ao.png.

  --scene NAME            built-in scene                                   [cornell]
  --width W --height H    image size in pixels                             [320 x 240]
  --frames N              frames rendered, 3 degrees of orbit each         [4]
  --frames-in-flight N    command buffers the engine records ahead, 1 to 8 [2]
  --method ssao|ssao-normal|hbao|gtao                                      [gtao]
  --peel                  the crate depth-peels the engine's vertex and index buffers
                          instead of reading the engine's depth pre-pass
  --layers K              layers peeled, 1 to 8 (with --peel)              [4]
  --engine-normals        hand the crate the engine's normals (without --peel; else they
                          are reconstructed from depth)
  --resolution full|dual  dual: large radius at half resolution, small at full  [full]
  --temporal              filter the AO across the orbiting frames
  --own-allocator         the crate makes its own allocator instead of sharing the engine's
  --print-plan            print the frame plan
  --validation            Khronos validation with synchronization validation (also
                          LAYERED_AO_VALIDATION=1); any message fails the run
  --out DIR               output directory                                 [out/integrate]
  -h, --help              this text
";

pub fn parse() -> Result<Command, String> {
    let mut o = Options {
        scene: "cornell".into(),
        // Small enough for a lavapipe frame in well under a second, big enough to see creases.
        width: 320,
        height: 240,
        // A few frames: enough to show the per-frame path reuses its resources.
        frames: 4,
        // Double buffering, the usual engine's.
        frames_in_flight: 2,
        method: AoMethod::Gtao,
        engine_normals: false,
        share_allocator: true,
        peel: false,
        layers: 4,
        resolution: Resolution::Full,
        temporal: false,
        print_plan: false,
        validation: layered_ao::vk::validation_requested_by_env(),
        out: PathBuf::from("out/integrate"),
    };
    let mut layers_given = false;
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().ok_or(format!("{flag} needs a value"));
        let number = |v: String| v.parse::<u32>().map_err(|e| format!("{flag} {v:?}: {e}"));
        match flag.as_str() {
            "-h" | "--help" => return Ok(Command::Help),
            "--scene" => o.scene = value()?,
            "--width" => o.width = number(value()?)?,
            "--height" => o.height = number(value()?)?,
            "--frames" => o.frames = number(value()?)?,
            "--frames-in-flight" => o.frames_in_flight = number(value()?)?,
            "--method" => o.method = AoMethod::parse(&value()?).map_err(|e| format!("--method: {e}"))?,
            "--engine-normals" => o.engine_normals = true,
            "--own-allocator" => o.share_allocator = false,
            "--peel" => o.peel = true,
            "--layers" => {
                o.layers = number(value()?)?;
                layers_given = true;
            }
            "--resolution" => {
                o.resolution = match value()?.as_str() {
                    "full" => Resolution::Full,
                    "dual" => Resolution::dual(),
                    other => return Err(format!("--resolution {other:?}: expected full or dual")),
                }
            }
            "--temporal" => o.temporal = true,
            "--print-plan" => o.print_plan = true,
            "--validation" => o.validation = true,
            "--out" => o.out = PathBuf::from(value()?),
            other => return Err(format!("unknown flag {other}")),
        }
    }
    if o.width == 0 || o.height == 0 || o.frames == 0 {
        return Err("--width, --height and --frames must be at least 1".into());
    }
    if !(1..=MAX_FRAMES_IN_FLIGHT).contains(&o.frames_in_flight) {
        return Err(format!(
            "--frames-in-flight {}: must be 1 to {MAX_FRAMES_IN_FLIGHT}",
            o.frames_in_flight
        ));
    }
    if !(1..=layered_ao::peel::MAX_LAYERS).contains(&o.layers) {
        return Err(format!(
            "--layers {}: must be 1 to {}",
            o.layers,
            layered_ao::peel::MAX_LAYERS
        ));
    }
    if layers_given && !o.peel {
        return Err("--layers needs --peel (the engine's depth buffer holds one layer)".into());
    }
    if o.engine_normals && o.peel {
        return Err("--engine-normals and --peel: the peel makes its own normals".into());
    }
    Ok(Command::Run(o))
}
