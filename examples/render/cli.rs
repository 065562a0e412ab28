//! The command line of DESIGN.md §8: parsing and checking every flag, without touching the
//! GPU or the file system. Anything wrong is a [`UsageError`] with a message that names the
//! flag; nothing here panics on user input.

use glam::Vec3;
use layered_ao::ao::{AoMethod, Preset};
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
/// GTAO by default: its cosine-weighted slice integral estimates k_A itself, the quantity the
/// reference computes, so its error is the most meaningful single number.
pub const DEFAULT_METHOD: AoMethod = AoMethod::Gtao;
/// High by default: the quality a desktop title ships with; ultra is for convergence studies.
pub const DEFAULT_PRESET: Preset = Preset::High;
/// Shared with the benchmark's default, so a reference computed by one is a cache hit for the
/// other.
pub const DEFAULT_CACHE_DIR: &str = "out/cache";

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

/// Full or dual resolution (`--resolution`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Resolution {
    /// Every kernel at the output size.
    Full,
    /// Large radius on every layer at half resolution, small radius at full resolution, joined
    /// by a bilateral upsample (`layered_ao::dual`).
    Dual,
}

impl Resolution {
    pub const ALL: [Resolution; 2] = [Resolution::Full, Resolution::Dual];

    pub fn name(self) -> &'static str {
        match self {
            Resolution::Full => "full",
            Resolution::Dual => "dual",
        }
    }
}

/// The AO flags of DESIGN §8, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct AoArgs {
    pub method: AoMethod,
    pub preset: Preset,
    /// Full resolution by default: dual is an optimisation, and its error is judged against
    /// the full-resolution result.
    pub resolution: Resolution,
    /// Near-field radius R, world units; `None` takes the scene's default (see
    /// `setup::ao_radius`).
    pub radius: Option<f32>,
    /// Rays per pixel of the ground truth; 0 (the default, since the reference costs seconds
    /// to minutes of CPU time) means none.
    pub reference_rays: u32,
    /// Where computed references are cached (`--cache`).
    pub cache_dir: PathBuf,
    /// Frames rendered with temporal filtering (`--frames`); render runs only 1 so far.
    pub frames: u32,
}

impl Default for AoArgs {
    fn default() -> Self {
        Self {
            method: DEFAULT_METHOD,
            preset: DEFAULT_PRESET,
            resolution: Resolution::Full,
            radius: None,
            reference_rays: 0,
            cache_dir: PathBuf::from(DEFAULT_CACHE_DIR),
            // One frame: no temporal filter, so the result is a single frame's AO.
            frames: 1,
        }
    }
}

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

Renders one configuration: peels the scene into a multi-layer G-buffer, computes ambient
occlusion k_A (1 = fully visible) from it, and writes into the output directory ao.exr
(32-bit float, one channel), ao.png, depth_layer{k}.exr/.png for every layer used,
normal_layer0.png (methods that use normals), plan.json and metrics.json; with --reference
also reference.exr and error.png (red: too dark, blue: too bright, saturated at 0.25).
Peel and AO are each timed as the median GPU time of 20 frames after 3 warm-up frames.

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
ambient occlusion
  --method ssao|ssao-normal|hbao|gtao                                [gtao]
                           ssao (Crytek) uses no normals, so none are peeled
  --preset low|medium|high|ultra                                     [high]
  --radius R               near-field radius, world units  [built-in scene: its own radius;
                           .gltf/.glb: 5% of the bounding-box diagonal]
  --resolution full|dual   dual: large radius on all layers at half resolution plus a
                           quarter radius at full resolution, bilateral upsample  [full]
  --frames N               frames of temporal filtering; only 1 is implemented  [1]
ground truth
  --reference N            also ray-trace the reference with N rays per pixel on the CPU and
                           report the error against it (0 = none)    [0]
  --cache DIR              reference cache directory                 [out/cache]
output and device
  --out DIR                output directory                          [out/render]
  --print-plan             print the frame plan: layers, coverage, passes, memory
  --device NAME|INDEX      a device name substring or index           [best device]
  --export-gltf PATH       also write the scene's geometry as binary glTF (.glb)
  --validation             Khronos validation with synchronization validation (also
                           LAYERED_AO_VALIDATION=1); any message fails the run
  -h, --help               this text

exit status: 0 success, 1 failure while rendering, 2 bad command line, 3 not implemented yet
(--frames other than 1)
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
            "--method" => o.ao.method = named(f, &value()?, &AoMethod::ALL, AoMethod::name)?,
            "--preset" => o.ao.preset = named(f, &value()?, &Preset::ALL, Preset::name)?,
            "--resolution" => o.ao.resolution = named(f, &value()?, &Resolution::ALL, Resolution::name)?,
            "--radius" => o.ao.radius = Some(positive(f, &value()?)?),
            "--reference" => o.ao.reference_rays = uint(f, &value()?)?,
            "--cache" => o.ao.cache_dir = non_empty_path(f, value()?)?,
            "--frames" => {
                let n = uint(f, &value()?)?;
                if n == 0 {
                    return Err(UsageError("--frames 0: must be at least 1".into()));
                }
                // Counts above 1 are valid requests that render cannot run yet; main
                // refuses them as not implemented (exit 3), not as a usage mistake.
                o.ao.frames = n;
            }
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

/// The value of `all` whose `name` is `v`; the error lists the accepted names.
fn named<T: Copy>(flag: &str, v: &str, all: &[T], name: fn(T) -> &'static str) -> Result<T, UsageError> {
    all.iter().copied().find(|&t| name(t) == v).ok_or_else(|| {
        let names: Vec<&str> = all.iter().map(|&t| name(t)).collect();
        UsageError(format!("{flag} {v:?}: expected one of {}", names.join(", ")))
    })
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
    fn ao_defaults() {
        let o = run(&[]).unwrap();
        assert_eq!(o.ao.method, AoMethod::Gtao);
        assert_eq!(o.ao.preset, Preset::High);
        assert_eq!(o.ao.resolution, Resolution::Full);
        assert_eq!(o.ao.radius, None);
        assert_eq!(o.ao.reference_rays, 0);
        assert_eq!(o.ao.cache_dir, PathBuf::from("out/cache"));
        assert_eq!(o.ao.frames, 1);
        assert_eq!(o.layers, 4);
    }

    #[test]
    fn ao_flags_parse_in_both_forms() {
        let o = run(&[
            "--method",
            "ssao-normal",
            "--preset=ultra",
            "--resolution",
            "dual",
            "--radius=0.25",
            "--reference",
            "1024",
            "--cache",
            "/tmp/c",
            "--frames=1",
            "--layers",
            "1",
        ])
        .unwrap();
        assert_eq!(o.ao.method, AoMethod::SsaoNormal);
        assert_eq!(o.ao.preset, Preset::Ultra);
        assert_eq!(o.ao.resolution, Resolution::Dual);
        assert_eq!(o.ao.radius, Some(0.25));
        assert_eq!(o.ao.reference_rays, 1024);
        assert_eq!(o.ao.cache_dir, PathBuf::from("/tmp/c"));
        assert_eq!(o.layers, 1);
        // Every method and preset name of the library is accepted by its own name.
        for m in AoMethod::ALL {
            assert_eq!(run(&["--method", m.name()]).unwrap().ao.method, m);
        }
        for p in Preset::ALL {
            assert_eq!(run(&["--preset", p.name()]).unwrap().ao.preset, p);
        }
        // `--reference 0` is "none"; a later repetition overrides an earlier one.
        assert_eq!(run(&["--reference", "0"]).unwrap().ao.reference_rays, 0);
        let o = run(&[
            "--method",
            "hbao",
            "--method",
            "ssao",
            "--resolution=dual",
            "--resolution=full",
        ])
        .unwrap();
        assert_eq!((o.ao.method, o.ao.resolution), (AoMethod::Ssao, Resolution::Full));
        // More frames parse (main refuses them as not implemented, exit 3).
        assert_eq!(run(&["--frames", "8"]).unwrap().ao.frames, 8);
    }

    #[test]
    fn help_wins_and_documents_every_ao_flag() {
        assert_eq!(
            parse(["--method", "gtao", "--help"].iter().map(OsString::from)),
            Ok(Command::Help)
        );
        for flag in [
            "--method",
            "--preset",
            "--radius",
            "--resolution",
            "--reference",
            "--cache",
            "--frames",
            "--layers",
        ] {
            assert!(USAGE.contains(flag), "{flag} missing from --help");
        }
        assert!(
            !USAGE.contains("not implemented yet (accepted"),
            "stale help text"
        );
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
            (
                &["--method", "xyz"],
                "--method \"xyz\": expected one of ssao, ssao-normal, hbao, gtao",
            ),
            (&["--method", "SSAO"], "--method"),
            (
                &["--preset", "extreme"],
                "expected one of low, medium, high, ultra",
            ),
            (&["--resolution", "half"], "expected one of full, dual"),
            (&["--radius", "0"], "--radius 0: must be greater than 0"),
            (&["--radius", "-1"], "--radius"),
            (&["--radius", "inf"], "--radius"),
            (&["--reference", "-1"], "--reference"),
            (&["--reference", "many"], "--reference"),
            (&["--reference"], "--reference needs a value"),
            (&["--cache", ""], "--cache needs a path"),
            (&["--frames", "0"], "--frames 0"),
            (&["--print-plan=yes"], "takes no value"),
            (&["stray"], "unexpected argument"),
        ] {
            let e = run(args).unwrap_err();
            assert!(e.0.contains(needle), "{args:?}: {e}");
        }
    }
}
