//! The command line of DESIGN.md §8: parsing and checking every flag, without touching the
//! GPU or the file system. Anything wrong is a [`UsageError`] with a message that names the
//! flag; nothing here panics on user input.

use glam::Vec3;
use layered_ao::vk::DeviceChoice;
use std::ffi::OsString;
use std::fmt;
use std::path::PathBuf;

/// Default output size: VGA, small enough for lavapipe to peel several layers in well under a
/// second, large enough that silhouettes and creases are visible in the previews.
pub const DEFAULT_WIDTH_PX: u32 = 640;
pub const DEFAULT_HEIGHT_PX: u32 = 480;
/// Default layer request: enough for the entry and exit of a closed occluder in front of a
/// closed receiver; peeling stops earlier where the scene has fewer layers.
pub const DEFAULT_LAYERS: u32 = 4;
/// Largest accepted image side. Vulkan guarantees 4096; 16384 is what desktop GPUs and lavapipe
/// offer. The device's own limit is checked again when the images are created.
pub const MAX_SIDE_PX: u32 = 16384;
/// Largest accepted layer request: the peeling pass's own limit (kernels bind at most that
/// many layers).
pub const MAX_LAYERS: u32 = layered_ao::peel::MAX_LAYERS;
/// The built-in scene rendered when `--scene` is not given: the first one the benchmark sweeps.
pub const DEFAULT_SCENE: &str = "cornell";
pub const DEFAULT_OUT_DIR: &str = "out/render";

/// How depth is projected (`--projection`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProjectionKind {
    Standard,
    Reversed,
    Infinite,
    Ortho,
}

impl ProjectionKind {
    pub fn name(self) -> &'static str {
        match self {
            ProjectionKind::Standard => "standard",
            ProjectionKind::Reversed => "reversed",
            ProjectionKind::Infinite => "infinite",
            ProjectionKind::Ortho => "ortho",
        }
    }
}

/// Camera overrides; `None` keeps the scene's own camera's value.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CameraArgs {
    pub eye: Option<Vec3>,
    pub target: Option<Vec3>,
    pub up: Option<Vec3>,
    pub fov_y_deg: Option<f32>,
    pub projection: Option<ProjectionKind>,
    pub near: Option<f32>,
    pub far: Option<f32>,
    pub ortho_height: Option<f32>,
}

/// The AO flags of DESIGN §8. They are parsed and checked now so that scripts written against
/// the full contract fail with a clear message instead of "unknown flag"; the AO passes that
/// use them come later (see `ao_request` in main.rs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AoArgs {
    pub method: Option<String>,
    pub preset: Option<String>,
    pub resolution: Option<String>,
    pub radius: Option<f32>,
    /// Rays per pixel of the ground truth; 0 means none.
    pub reference_rays: Option<u32>,
}

const METHODS: &[&str] = &["ssao", "ssao-normal", "hbao", "gtao"];
const PRESETS: &[&str] = &["low", "medium", "high", "ultra"];
const RESOLUTIONS: &[&str] = &["full", "dual"];

/// Everything one run needs, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// A built-in scene name or a `.gltf`/`.glb` path.
    pub scene: String,
    pub width_px: u32,
    pub height_px: u32,
    pub camera: CameraArgs,
    pub layers: u32,
    /// Deep-G-buffer minimum separation between layers, world units (0 = classic peeling).
    pub min_separation: f32,
    pub out_dir: PathBuf,
    pub print_plan: bool,
    pub device: DeviceChoice,
    pub export_gltf: Option<PathBuf>,
    /// `--validation`; the environment variable is honoured by the crate itself.
    pub validation: bool,
    pub ao: AoArgs,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            scene: DEFAULT_SCENE.to_string(),
            width_px: DEFAULT_WIDTH_PX,
            height_px: DEFAULT_HEIGHT_PX,
            camera: CameraArgs::default(),
            layers: DEFAULT_LAYERS,
            min_separation: 0.0,
            out_dir: PathBuf::from(DEFAULT_OUT_DIR),
            print_plan: false,
            device: DeviceChoice::Auto,
            export_gltf: None,
            validation: false,
            ao: AoArgs::default(),
        }
    }
}

/// What the command line asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    Run(Box<Options>),
    Help,
}

/// A command-line mistake; the message names the flag and what was expected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

pub const USAGE: &str = "\
usage: render [flags]

Renders one configuration: peels the scene into a multi-layer G-buffer and writes, into the
output directory, depth_layer{k}.exr/.png for every layer used, normal_layer0.png, plan.json
and metrics.json.

scene and image
  --scene NAME|PATH        built-in scene (cornell halo nested thin stairs spheres plane grazing)
                           or a .gltf/.glb file                      [cornell]
  --width W --height H     image size in pixels                      [640 x 480]
camera (defaults: the scene's own camera)
  --eye x,y,z --target x,y,z --up x,y,z
  --fov-y DEG              vertical field of view, degrees
  --projection standard|reversed|infinite|ortho                      [standard]
  --near N --far F         clip distances, world units (--far is ignored by infinite)
  --ortho-height H         visible height of the ortho view, world units
                           [the perspective view's height at the target]
depth peeling
  --layers K               layers requested; peeling stops at the first empty one  [4]
  --min-separation S       minimum distance between layers, world units (0 = classic) [0]
output and device
  --out DIR                output directory                          [out/render]
  --print-plan             print the layers peeled and their coverage
  --device NAME|INDEX      a device name substring or index           [best device]
  --export-gltf PATH       also write the scene's geometry as binary glTF (.glb)
  --validation             Khronos validation with synchronization validation (also
                           LAYERED_AO_VALIDATION=1); any message fails the run
not implemented yet (accepted and checked, then refused)
  --method ssao|ssao-normal|hbao|gtao  --preset low|medium|high|ultra
  --resolution full|dual  --radius R  --reference N (0 = none, accepted)
  -h, --help               this text

exit status: 0 success, 1 failure while rendering, 2 bad command line, 3 not implemented yet
";

/// Parses the arguments after the program name. `--flag value` and `--flag=value` both work;
/// a repeated flag keeps its last value (so scripts can append overrides).
pub fn parse(args: impl IntoIterator<Item = OsString>) -> Result<Command, UsageError> {
    let mut o = Options::default();
    let mut args = args.into_iter();
    while let Some(raw) = args.next() {
        let arg = raw
            .into_string()
            .map_err(|a| UsageError(format!("argument {a:?} is not valid UTF-8")))?;
        let (flag, inline) = match arg.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f.to_string(), Some(v.to_string())),
            _ => (arg.clone(), None),
        };
        // The value of a flag that takes one: inline after `=`, else the next argument.
        let mut value = || -> Result<String, UsageError> {
            match inline.clone() {
                Some(v) => Ok(v),
                None => args
                    .next()
                    .ok_or_else(|| UsageError(format!("{flag} needs a value")))?
                    .into_string()
                    .map_err(|a| UsageError(format!("the value {a:?} of {flag} is not valid UTF-8"))),
            }
        };
        let f = flag.as_str();
        match f {
            "-h" | "--help" => return Ok(Command::Help),
            "--scene" => {
                o.scene = value()?;
                if o.scene.is_empty() {
                    return Err(UsageError("--scene needs a name or a path".into()));
                }
            }
            "--width" => o.width_px = side_px(f, &value()?)?,
            "--height" => o.height_px = side_px(f, &value()?)?,
            "--eye" => o.camera.eye = Some(vec3(f, &value()?)?),
            "--target" => o.camera.target = Some(vec3(f, &value()?)?),
            "--up" => o.camera.up = Some(vec3(f, &value()?)?),
            "--fov-y" => {
                let deg = finite(f, &value()?)?;
                if !(deg > 0.0 && deg < 180.0) {
                    return Err(UsageError(format!(
                        "--fov-y {deg}: must be between 0 and 180 degrees (exclusive)"
                    )));
                }
                o.camera.fov_y_deg = Some(deg);
            }
            "--projection" => {
                o.camera.projection = Some(match value()?.as_str() {
                    "standard" => ProjectionKind::Standard,
                    "reversed" => ProjectionKind::Reversed,
                    "infinite" => ProjectionKind::Infinite,
                    "ortho" => ProjectionKind::Ortho,
                    other => {
                        return Err(UsageError(format!(
                            "--projection {other:?}: expected standard, reversed, infinite or ortho"
                        )))
                    }
                })
            }
            // Signs are checked against the projection later (an ortho near may be negative).
            "--near" => o.camera.near = Some(finite(f, &value()?)?),
            "--far" => o.camera.far = Some(finite(f, &value()?)?),
            "--ortho-height" => o.camera.ortho_height = Some(positive(f, &value()?)?),
            "--layers" => {
                let v = value()?;
                let k = uint(f, &v)?;
                if !(1..=MAX_LAYERS).contains(&k) {
                    return Err(UsageError(format!("--layers {k}: must be 1 to {MAX_LAYERS}")));
                }
                o.layers = k;
            }
            "--min-separation" => {
                let s = finite(f, &value()?)?;
                if s < 0.0 {
                    return Err(UsageError(format!("--min-separation {s}: must not be negative")));
                }
                o.min_separation = s;
            }
            "--out" => o.out_dir = non_empty_path(f, value()?)?,
            "--print-plan" => o.print_plan = no_value(f, &inline)?,
            "--device" => o.device = DeviceChoice::parse(&value()?),
            "--export-gltf" => o.export_gltf = Some(non_empty_path(f, value()?)?),
            "--validation" => o.validation = no_value(f, &inline)?,
            "--method" => o.ao.method = Some(one_of(f, value()?, METHODS)?),
            "--preset" => o.ao.preset = Some(one_of(f, value()?, PRESETS)?),
            "--resolution" => o.ao.resolution = Some(one_of(f, value()?, RESOLUTIONS)?),
            "--radius" => o.ao.radius = Some(positive(f, &value()?)?),
            "--reference" => o.ao.reference_rays = Some(uint(f, &value()?)?),
            other if other.starts_with('-') => {
                return Err(UsageError(format!("unknown flag {other}")));
            }
            other => {
                return Err(UsageError(format!(
                    "unexpected argument {other:?} (flags start with --)"
                )))
            }
        }
    }
    Ok(Command::Run(Box::new(o)))
}

fn no_value(flag: &str, inline: &Option<String>) -> Result<bool, UsageError> {
    match inline {
        None => Ok(true),
        Some(v) => Err(UsageError(format!("{flag} takes no value (got {v:?})"))),
    }
}

fn uint(flag: &str, v: &str) -> Result<u32, UsageError> {
    v.trim()
        .parse::<u32>()
        .map_err(|_| UsageError(format!("{flag} {v:?}: expected a whole number")))
}

fn side_px(flag: &str, v: &str) -> Result<u32, UsageError> {
    let n = uint(flag, v)?;
    if !(1..=MAX_SIDE_PX).contains(&n) {
        return Err(UsageError(format!(
            "{flag} {n}: must be 1 to {MAX_SIDE_PX} pixels"
        )));
    }
    Ok(n)
}

fn finite(flag: &str, v: &str) -> Result<f32, UsageError> {
    match v.trim().parse::<f32>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(UsageError(format!("{flag} {v:?}: expected a finite number"))),
    }
}

fn positive(flag: &str, v: &str) -> Result<f32, UsageError> {
    let x = finite(flag, v)?;
    if x <= 0.0 {
        return Err(UsageError(format!("{flag} {x}: must be greater than 0")));
    }
    Ok(x)
}

fn vec3(flag: &str, v: &str) -> Result<Vec3, UsageError> {
    let parts: Vec<&str> = v.split(',').collect();
    let bad = || UsageError(format!("{flag} {v:?}: expected three finite numbers x,y,z"));
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut c = [0f32; 3];
    for (slot, p) in c.iter_mut().zip(&parts) {
        *slot = finite(flag, p).map_err(|_| bad())?;
    }
    Ok(Vec3::from_array(c))
}

fn one_of(flag: &str, v: String, allowed: &[&str]) -> Result<String, UsageError> {
    if allowed.contains(&v.as_str()) {
        Ok(v)
    } else {
        Err(UsageError(format!(
            "{flag} {v:?}: expected one of {}",
            allowed.join(", ")
        )))
    }
}

fn non_empty_path(flag: &str, v: String) -> Result<PathBuf, UsageError> {
    if v.is_empty() {
        return Err(UsageError(format!("{flag} needs a path")));
    }
    Ok(PathBuf::from(v))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(args: &[&str]) -> Result<Options, UsageError> {
        match parse(args.iter().map(OsString::from))? {
            Command::Run(o) => Ok(*o),
            Command::Help => Err(UsageError("help".into())),
        }
    }

    #[test]
    fn defaults_and_both_value_forms() {
        assert_eq!(run(&[]).unwrap(), Options::default());
        let o = run(&["--width=37", "--height", "23", "--eye", "1,2,3", "--layers=8"]).unwrap();
        assert_eq!((o.width_px, o.height_px, o.layers), (37, 23, 8));
        assert_eq!(o.camera.eye, Some(Vec3::new(1.0, 2.0, 3.0)));
    }

    #[test]
    fn mistakes_are_errors_naming_the_flag() {
        for (args, needle) in [
            (&["--bogus"][..], "unknown flag --bogus"),
            (&["--width"], "--width needs a value"),
            (&["--width", "0"], "--width 0"),
            (&["--width", "-3"], "--width"),
            (&["--eye", "1,2"], "--eye"),
            (&["--eye", "1,nan,2"], "--eye"),
            (&["--fov-y", "180"], "--fov-y"),
            (&["--projection", "fisheye"], "--projection"),
            (&["--layers", "0"], "--layers 0"),
            (&["--min-separation", "-1"], "--min-separation"),
            (&["--method", "xyz"], "--method"),
            (&["--print-plan=yes"], "takes no value"),
            (&["stray"], "unexpected argument"),
        ] {
            let e = run(args).unwrap_err();
            assert!(e.0.contains(needle), "{args:?}: {e}");
        }
    }
}
