//! The command line of DESIGN.md §8: parsing and checking every flag, without touching the
//! GPU or the file system. Anything wrong is a [`UsageError`] with a message that names the
//! flag; nothing here panics on user input.

use glam::Vec3;
use layered_ao::ao::{AoMethod, Preset};
use layered_ao::temporal::TemporalSettings;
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
/// Most frames one run renders: every frame's AO is kept on the host until the references are
/// computed (8 bytes per pixel per frame with --reference), and a longer run is a soak test,
/// not a configuration.
pub const MAX_FRAMES: u32 = 1024;
/// Default total orbit: 10 degrees over the run, a slow pan that keeps most pixels' history
/// valid (the temporal filter's case) while every pixel still moves.
pub const DEFAULT_ORBIT_DEG: f32 = 10.0;
/// Default dolly: a tenth of the eye-target distance over the run.
pub const DEFAULT_DOLLY_FRACTION: f32 = 0.1;
/// Largest accepted |--path-degrees|: more than a full turn revisits the same views.
pub const MAX_ORBIT_DEG: f32 = 360.0;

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

/// How the camera moves over a multi-frame run (`--path`); frame 0 is always the scene's camera
/// and the last frame is at the full amount.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraPath {
    /// Rotate the eye about the vertical axis through the target by `total_deg` degrees
    /// (`--path-degrees`); positive is counter-clockwise seen from above.
    Orbit { total_deg: f32 },
    /// Move the eye towards the target by `fraction` of their distance (`--path-fraction`),
    /// 0 <= fraction < 1.
    Dolly { fraction: f32 },
}

impl CameraPath {
    pub fn name(self) -> &'static str {
        match self {
            CameraPath::Orbit { .. } => "orbit",
            CameraPath::Dolly { .. } => "dolly",
        }
    }
}

impl Default for CameraPath {
    fn default() -> Self {
        CameraPath::Orbit {
            total_deg: DEFAULT_ORBIT_DEG,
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
    /// Frames rendered (`--frames`): 1 is a single, median-timed frame; more run along
    /// [`AoArgs::path`] with the noise rotated every frame.
    pub frames: u32,
    /// The camera path of a multi-frame run (`--path`).
    pub path: CameraPath,
    /// The temporal filter of a multi-frame run; `None` for one frame or `--no-temporal`.
    pub temporal: Option<TemporalSettings>,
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
            path: CameraPath::default(),
            temporal: None,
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
Peel and AO are each timed as the median GPU time of 20 frames after 3 warm-up frames;
with --frames N > 1 every frame is timed once and frames.csv lists them.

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
temporal filtering (with --frames N > 1)
  --frames N               frames to render, 1 to 1024; above 1 the camera moves along --path,
                           the kernels' noise rotates every frame and a temporal filter blends
                           the frames; each frame is timed once (no median)  [1]
  --path orbit|dolly       orbit: the eye turns about the vertical axis through the target;
                           dolly: the eye moves towards the target      [orbit]
  --path-degrees D         total orbit over the run, degrees, -360 to 360  [10]
  --path-fraction F        total dolly over the run, a fraction of the eye-target distance,
                           0 to below 1                                  [0.1]
  --temporal-weight W      history weight of the filter, 0 to 1          [0.9]
  --no-temporal            run the same frames unfiltered (for comparison)
ground truth
  --reference N            also ray-trace the reference with N rays per pixel on the CPU and
                           report the error against it (0 = none); with --frames N > 1,
                           one reference per frame, errors in frames.csv  [0]
  --cache DIR              reference cache directory                 [out/cache]
output and device
  --out DIR                output directory                          [out/render]
  --print-plan             print the frame plan (passes, images, memory, what is left out)
                           of the first and the next frame, and each layer's coverage
  --device NAME|INDEX      a device name substring or index           [best device]
  --export-gltf PATH       also write the scene's geometry as binary glTF (.glb)
  --validation             Khronos validation with synchronization validation (also
                           LAYERED_AO_VALIDATION=1); any message fails the run
  -h, --help               this text

exit status: 0 success, 1 failure while rendering, 2 bad command line
";

/// Parses the arguments after the program name. `--flag value` and `--flag=value` both work;
/// a repeated flag keeps its last value (so scripts can append overrides).
pub fn parse(args: impl IntoIterator<Item = OsString>) -> Result<Command, UsageError> {
    let mut o = Options::default();
    // The multi-frame flags are checked against each other once all are read, so that their
    // order does not matter.
    let mut sequence = SequenceFlags::default();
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
                if !(1..=MAX_FRAMES).contains(&n) {
                    return Err(UsageError(format!("--frames {n}: must be 1 to {MAX_FRAMES}")));
                }
                o.ao.frames = n;
            }
            "--path" => {
                sequence.path = Some(match value()?.as_str() {
                    "orbit" => PathKind::Orbit,
                    "dolly" => PathKind::Dolly,
                    other => return Err(UsageError(format!("--path {other:?}: expected orbit or dolly"))),
                })
            }
            "--path-degrees" => {
                let deg = finite(f, &value()?)?;
                if deg.abs() > MAX_ORBIT_DEG {
                    return Err(UsageError(format!(
                        "--path-degrees {deg}: must be -{MAX_ORBIT_DEG} to {MAX_ORBIT_DEG}"
                    )));
                }
                sequence.degrees = Some(deg);
            }
            "--path-fraction" => {
                let fraction = finite(f, &value()?)?;
                if !(0.0..1.0).contains(&fraction) {
                    return Err(UsageError(format!(
                        "--path-fraction {fraction}: must be at least 0 and below 1 (1 puts the eye on the target)"
                    )));
                }
                sequence.fraction = Some(fraction);
            }
            "--temporal-weight" => {
                let w = finite(f, &value()?)?;
                if !(0.0..=1.0).contains(&w) {
                    return Err(UsageError(format!("--temporal-weight {w}: must be 0 to 1")));
                }
                sequence.weight = Some(w);
            }
            "--no-temporal" => sequence.no_temporal = no_value(f, &inline)?,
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
    (o.ao.path, o.ao.temporal) = sequence.resolve(o.ao.frames)?;
    Ok(Command::Run(Box::new(o)))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum PathKind {
    Orbit,
    Dolly,
}

/// The multi-frame flags as given, before they are checked against each other.
#[derive(Default)]
struct SequenceFlags {
    path: Option<PathKind>,
    degrees: Option<f32>,
    fraction: Option<f32>,
    weight: Option<f32>,
    no_temporal: bool,
}

impl SequenceFlags {
    /// The path and the filter for `frames` frames. A flag that cannot take effect is an error
    /// rather than silently ignored: it says the run is not the one the user meant.
    fn resolve(&self, frames: u32) -> Result<(CameraPath, Option<TemporalSettings>), UsageError> {
        let given = [
            ("--path", self.path.is_some()),
            ("--path-degrees", self.degrees.is_some()),
            ("--path-fraction", self.fraction.is_some()),
            ("--temporal-weight", self.weight.is_some()),
            ("--no-temporal", self.no_temporal),
        ];
        if frames == 1 {
            if let Some((flag, _)) = given.iter().find(|(_, set)| *set) {
                return Err(UsageError(format!(
                    "{flag} needs --frames N with N > 1 (one frame has no camera path and no temporal filter)"
                )));
            }
        }
        let path = match self.path.unwrap_or(PathKind::Orbit) {
            PathKind::Orbit => {
                if self.fraction.is_some() {
                    return Err(UsageError(
                        "--path-fraction applies to --path dolly; an orbit takes --path-degrees".into(),
                    ));
                }
                CameraPath::Orbit {
                    total_deg: self.degrees.unwrap_or(DEFAULT_ORBIT_DEG),
                }
            }
            PathKind::Dolly => {
                if self.degrees.is_some() {
                    return Err(UsageError(
                        "--path-degrees applies to --path orbit; a dolly takes --path-fraction".into(),
                    ));
                }
                CameraPath::Dolly {
                    fraction: self.fraction.unwrap_or(DEFAULT_DOLLY_FRACTION),
                }
            }
        };
        if self.no_temporal && self.weight.is_some() {
            return Err(UsageError(
                "--temporal-weight and --no-temporal contradict each other".into(),
            ));
        }
        let temporal = (frames > 1 && !self.no_temporal).then(|| {
            let mut t = TemporalSettings::default();
            if let Some(w) = self.weight {
                t.history_weight = w;
            }
            t
        });
        Ok((path, temporal))
    }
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
            "cache/dir",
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
        assert_eq!(o.ao.cache_dir, PathBuf::from("cache/dir"));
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
        // More frames run along the default path (a 10-degree orbit) with the default filter.
        let o = run(&["--frames", "8"]).unwrap();
        assert_eq!(o.ao.frames, 8);
        assert_eq!(o.ao.path, CameraPath::Orbit { total_deg: 10.0 });
        assert_eq!(o.ao.temporal, Some(TemporalSettings::default()));
    }

    #[test]
    fn camera_path_and_temporal_flags_parse() {
        let o = run(&["--path", "orbit", "--path-degrees=-30", "--frames", "4"]).unwrap();
        assert_eq!(o.ao.path, CameraPath::Orbit { total_deg: -30.0 });
        // Order does not matter: --frames may come last.
        let o = run(&["--path=dolly", "--path-fraction", "0.25", "--frames=3"]).unwrap();
        assert_eq!(o.ao.path, CameraPath::Dolly { fraction: 0.25 });
        let o = run(&["--frames", "2", "--path", "dolly"]).unwrap();
        assert_eq!(o.ao.path, CameraPath::Dolly { fraction: 0.1 });
        let o = run(&["--frames", "2", "--temporal-weight", "0.5"]).unwrap();
        let t = o.ao.temporal.unwrap();
        assert_eq!(t.history_weight, 0.5);
        assert_eq!(t.depth_tolerance, TemporalSettings::default().depth_tolerance);
        let o = run(&["--frames", "2", "--no-temporal"]).unwrap();
        assert_eq!(o.ao.temporal, None);
        // A single frame has no filter.
        assert_eq!(run(&["--frames", "1"]).unwrap().ao.temporal, None);
    }

    #[test]
    fn bad_camera_path_and_temporal_values_are_usage_errors() {
        for (args, needle) in [
            (
                &["--frames", "4", "--path", "spiral"][..],
                "--path \"spiral\": expected orbit or dolly",
            ),
            (&["--frames", "4", "--path"], "--path needs a value"),
            (&["--frames", "4", "--path-degrees", "abc"], "--path-degrees"),
            (&["--frames", "4", "--path-degrees", "inf"], "--path-degrees"),
            (&["--frames", "4", "--path-degrees", "400"], "--path-degrees 400"),
            (
                &["--frames", "4", "--path", "dolly", "--path-fraction", "1"],
                "--path-fraction 1",
            ),
            (
                &["--frames", "4", "--path", "dolly", "--path-fraction", "-0.1"],
                "--path-fraction",
            ),
            (
                &["--frames", "4", "--path-fraction", "0.2"],
                "applies to --path dolly",
            ),
            (
                &["--frames", "4", "--path", "dolly", "--path-degrees", "5"],
                "applies to --path orbit",
            ),
            (
                &["--frames", "4", "--temporal-weight", "1.5"],
                "--temporal-weight 1.5",
            ),
            (
                &["--frames", "4", "--temporal-weight", "nan"],
                "--temporal-weight",
            ),
            (&["--frames", "4", "--no-temporal=yes"], "takes no value"),
            (
                &["--frames", "4", "--no-temporal", "--temporal-weight", "0.5"],
                "contradict",
            ),
            (&["--path", "orbit"], "--path needs --frames N with N > 1"),
            (
                &["--frames", "1", "--no-temporal"],
                "--no-temporal needs --frames",
            ),
            (&["--frames", "1025"], "--frames 1025"),
        ] {
            let e = run(args).unwrap_err();
            assert!(e.0.contains(needle), "{args:?}: {e}");
        }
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
            "--path",
            "--path-degrees",
            "--path-fraction",
            "--temporal-weight",
            "--no-temporal",
        ] {
            assert!(USAGE.contains(flag), "{flag} missing from --help");
        }
        assert!(!USAGE.contains("not implemented"), "stale help text");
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
