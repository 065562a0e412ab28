//! The command line: clap parses and range-checks every flag ([`Flags`]), `--config FILE`
//! fills in the flags not given from a saved run, and [`resolve`] checks what depends on more
//! than one flag, without touching the GPU or the file system. Every refusal names its flag and
//! exits with status 2.

use crate::common::config;
use crate::common::values::{self, ResolutionName};
use clap::error::ErrorKind;
use clap::{CommandFactory, Parser};
use glam::Vec3;
use layered_ao::ao::{AoMethod, Preset};
use layered_ao::pipeline::Outputs;
use layered_ao::temporal::TemporalSettings;
use layered_ao::vk::DeviceChoice;
use serde::Serialize;
use std::ffi::OsString;
use std::path::PathBuf;

/// Most frames one run renders: every frame's AO is kept on the host until the references are
/// computed (8 bytes per pixel per frame with --reference), and a longer run is a soak test,
/// not a configuration.
pub const MAX_FRAMES: u32 = 1024;
/// Largest accepted |--path-degrees|: more than a full turn revisits the same views.
pub const MAX_ORBIT_DEG: f32 = 360.0;

const ABOUT: &str = "Renders one configuration: peels the scene into a multi-layer G-buffer and computes \
ambient occlusion k_A (1 = fully visible) from it.";

const LONG_ABOUT: &str = "\
Renders one configuration: peels the scene into a multi-layer G-buffer, computes ambient
occlusion k_A (1 = fully visible) from it, and writes into the output directory ao.exr
(32-bit float, one channel), ao.png, depth_layer{k}.exr/.png for every layer used,
normal_layer0.png (methods that use normals), plan.json and metrics.json; with --reference
also reference.exr and error.png (red: too dark, blue: too bright, saturated at 0.25).
--outputs bent-normals,ssdo adds bent_normal.exr, ssdo.exr and direct.exr (RGB float; with
--reference also bent_normal_reference.exr, ssdo_reference.exr, ssdo_baseline.exr and the
errors under error.bent_normal and error.ssdo in metrics.json).
Peel and AO are each timed as the median GPU time of 20 frames after 3 warm-up frames;
with --frames N > 1 every frame is timed once and frames.csv lists them. metrics.json
records the flags under \"config\": --config metrics.json runs the same configuration again.";

/// How depth is projected (`--projection`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProjectionKind {
    /// Near maps to depth 0, far to 1.
    Standard,
    /// Near maps to 1, far to 0.
    Reversed,
    /// Reversed with the far plane at infinity.
    Infinite,
    /// Orthographic.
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

/// How the camera moves over a multi-frame run (`--path`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PathKind {
    /// The eye turns about the vertical axis through the target.
    Orbit,
    /// The eye moves towards the target.
    Dolly,
}

/// The flags as given (clap) and as saved under `"config"` in metrics.json (serde): the field
/// names are the argument ids and the saved keys.
#[derive(Clone, Debug, PartialEq, Parser, Serialize)]
#[command(name = "render", version, about = ABOUT, long_about = LONG_ABOUT)]
#[command(after_help = "Exit status: 0 success, 1 failure while rendering, 2 bad command line.")]
pub struct Flags {
    /// A built-in scene (cornell halo nested thin stairs spheres plane grazing), a corpus scene
    /// (NAME or NAME/CAMERA, e.g. interior-s3/detail) or a .gltf/.glb file
    #[arg(long, value_name = "NAME|PATH", default_value = "cornell", value_parser = clap::builder::NonEmptyStringValueParser::new(), help_heading = "Scene and image")]
    pub scene: String,
    /// Image width in pixels
    ///
    /// 640 x 480 by default: small enough for lavapipe to peel several layers in well under a
    /// second, large enough that silhouettes and creases show in the previews.
    #[arg(long, value_name = "W", default_value_t = 640, value_parser = values::side_px, allow_negative_numbers = true, help_heading = "Scene and image")]
    pub width: u32,
    /// Image height in pixels
    #[arg(long, value_name = "H", default_value_t = 480, value_parser = values::side_px, allow_negative_numbers = true, help_heading = "Scene and image")]
    pub height: u32,

    /// Eye position [default: the scene's camera]
    #[arg(long, value_name = "X,Y,Z", value_parser = values::vec3, help_heading = "Camera (defaults: the scene's own camera)")]
    pub eye: Option<Vec3>,
    /// The point looked at [default: the scene's camera]
    #[arg(long, value_name = "X,Y,Z", value_parser = values::vec3, help_heading = "Camera (defaults: the scene's own camera)")]
    pub target: Option<Vec3>,
    /// Up direction [default: the scene's camera, else +Y]
    #[arg(long, value_name = "X,Y,Z", value_parser = values::vec3, help_heading = "Camera (defaults: the scene's own camera)")]
    pub up: Option<Vec3>,
    /// Vertical field of view, degrees (0 to 180 exclusive)
    #[arg(long, value_name = "DEG", value_parser = fov_deg, allow_negative_numbers = true, help_heading = "Camera (defaults: the scene's own camera)")]
    pub fov_y: Option<f32>,
    /// Depth mapping [default: the scene's, standard]
    #[arg(long, value_enum, help_heading = "Camera (defaults: the scene's own camera)")]
    pub projection: Option<ProjectionKind>,
    /// Near clip distance, world units [default: fitted to the eye used]
    ///
    /// Without --near/--far the planes follow the camera actually used, so nothing in front of
    /// the eye is clipped; a scene's own camera keeps its own planes.
    #[arg(long, value_name = "N", value_parser = values::finite, allow_negative_numbers = true, help_heading = "Camera (defaults: the scene's own camera)")]
    pub near: Option<f32>,
    /// Far clip distance, world units (ignored by infinite) [default: fitted to the eye used]
    #[arg(long, value_name = "F", value_parser = values::finite, allow_negative_numbers = true, help_heading = "Camera (defaults: the scene's own camera)")]
    pub far: Option<f32>,
    /// Visible height of the ortho view, world units [default: the perspective view's height
    /// at the target]
    #[arg(long, value_name = "H", value_parser = values::positive, allow_negative_numbers = true, help_heading = "Camera (defaults: the scene's own camera)")]
    pub ortho_height: Option<f32>,

    /// Layers requested; peeling stops at the first empty one
    ///
    /// 4 by default: enough for the entry and exit of a closed occluder in front of a closed
    /// receiver.
    #[arg(long, value_name = "K", default_value_t = 4, value_parser = values::layers, allow_negative_numbers = true, help_heading = "Depth peeling")]
    pub layers: u32,
    /// Minimum distance between layers, world units (0 = classic peeling)
    #[arg(long, value_name = "S", default_value_t = 0.0, value_parser = values::non_negative, allow_negative_numbers = true, help_heading = "Depth peeling")]
    pub min_separation: f32,
    /// How the layers are made: peel (one rasterisation per layer, the reference), fragments
    /// (every fragment stored in two rasterisations, then resolved into the peel's layers), or
    /// auto (the one measured faster for K and the scene's depth complexity)
    ///
    /// A frame whose fragments exceed the store's budget peels instead; the plan says so.
    #[arg(long, default_value = "peel", value_parser = values::generator(), help_heading = "Depth peeling")]
    pub gbuffer_method: layered_ao::peel::LayerGenerator,
    /// The G-buffer's border beyond the frame, so that occluders just off screen count: pixels,
    /// `auto` (a fifth of the smaller side, at most the kernels' radius) or `off`; the files
    /// written keep the visible size
    #[arg(long, value_name = "PX|auto|off", default_value = "auto", value_parser = values::guard_band, help_heading = "Depth peeling")]
    pub guard_band: values::GuardBandFlag,

    /// AO method; ssao (Crytek) uses no normals, so none are peeled
    ///
    /// gtao by default: its cosine-weighted slice integral estimates k_A itself, the quantity
    /// the reference computes, so its error is the most meaningful single number.
    #[arg(long, default_value = "gtao", value_parser = values::method(), help_heading = "Ambient occlusion")]
    pub method: AoMethod,
    /// Quality preset
    ///
    /// high by default: the quality a desktop title ships with; ultra is for convergence
    /// studies.
    #[arg(long, default_value = "high", value_parser = values::preset(), help_heading = "Ambient occlusion")]
    pub preset: Preset,
    /// Near-field radius R, world units [default: a built-in scene's own radius; .gltf/.glb:
    /// 5% of the bounding-box diagonal]
    #[arg(long, value_name = "R", value_parser = values::positive, allow_negative_numbers = true, help_heading = "Ambient occlusion")]
    pub radius: Option<f32>,
    /// full, or dual: large radius on all layers at half resolution plus a quarter radius at
    /// full resolution, joined by a bilateral upsample
    ///
    /// full by default: dual is an optimisation, and its error is judged against full
    /// resolution.
    #[arg(long, value_enum, default_value_t = ResolutionName::Full, help_heading = "Ambient occlusion")]
    pub resolution: ResolutionName,
    /// What to compute and write: a comma-separated list of ao, bent-normals, ssdo (ao is
    /// always written)
    ///
    /// bent-normals writes bent_normal.exr (world-space unit vectors); ssdo writes ssdo.exr
    /// (indirect radiance under the default sky and sun) and direct.exr (layer 0's unshadowed
    /// sunlight); with --reference also their references and the AO-only baseline.
    #[arg(long, value_name = "LIST", default_value = "ao", value_parser = values::outputs_list, help_heading = "Ambient occlusion")]
    pub outputs: String,

    /// Frames to render; above 1 the camera moves along --path, the kernels' noise rotates
    /// every frame and a temporal filter blends the frames (each frame timed once)
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = frames, allow_negative_numbers = true, help_heading = "Temporal filtering (with --frames N > 1)")]
    pub frames: u32,
    /// Camera path of a multi-frame run [default: orbit]
    #[arg(long, value_enum, help_heading = "Temporal filtering (with --frames N > 1)")]
    pub path: Option<PathKind>,
    /// Total orbit over the run, degrees, -360 to 360 [default: 10]
    ///
    /// 10 degrees: a slow pan that keeps most pixels' history valid (the temporal filter's
    /// case) while every pixel still moves.
    #[arg(long, value_name = "D", value_parser = orbit_deg, allow_negative_numbers = true, help_heading = "Temporal filtering (with --frames N > 1)")]
    pub path_degrees: Option<f32>,
    /// Total dolly over the run, a fraction of the eye-target distance, 0 to below 1
    /// [default: 0.1]
    #[arg(long, value_name = "F", value_parser = dolly_fraction, allow_negative_numbers = true, help_heading = "Temporal filtering (with --frames N > 1)")]
    pub path_fraction: Option<f32>,
    /// History weight of the filter, 0 to 1 [default: 0.9, about ten frames]
    #[arg(long, value_name = "W", value_parser = unit_interval, allow_negative_numbers = true, help_heading = "Temporal filtering (with --frames N > 1)")]
    pub temporal_weight: Option<f32>,
    /// Run the same frames unfiltered (for comparison)
    #[arg(long, help_heading = "Temporal filtering (with --frames N > 1)")]
    pub no_temporal: bool,

    /// Also ray-trace the reference with N rays per pixel on the CPU and report the error
    /// against it (0 = none; with --frames N > 1 one reference per frame)
    ///
    /// 0 by default: the reference costs seconds to minutes of CPU time.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 0,
        allow_negative_numbers = true,
        help_heading = "Ground truth"
    )]
    pub reference: u32,
    /// Reference cache directory (shared with the benchmark, so one's reference is the
    /// other's cache hit)
    #[arg(long, value_name = "DIR", default_value = "out/cache", value_parser = values::path, help_heading = "Ground truth")]
    pub cache: PathBuf,

    /// Output directory
    #[arg(long, value_name = "DIR", default_value = "out/render", value_parser = values::path, help_heading = "Output and device")]
    pub out: PathBuf,
    /// Print the frame plan (passes, images, memory, what is left out) of the first and the
    /// next frame, and each layer's coverage
    #[arg(long, help_heading = "Output and device")]
    pub print_plan: bool,
    /// A device name substring or index [default: the best device]
    #[arg(long, value_name = "NAME|INDEX", help_heading = "Output and device")]
    pub device: Option<String>,
    /// Also write the scene's geometry as binary glTF (.glb)
    #[arg(long, value_name = "PATH", value_parser = values::path, help_heading = "Output and device")]
    pub export_gltf: Option<PathBuf>,
    /// Khronos validation with synchronization validation (also LAYERED_AO_VALIDATION=1); any
    /// message fails the run
    #[arg(long, help_heading = "Output and device")]
    pub validation: bool,
    /// Run the configuration saved in an earlier run's metrics.json; flags given beside it
    /// override it
    #[arg(long, value_name = "FILE", help_heading = "Output and device")]
    #[serde(skip)]
    pub config: Option<PathBuf>,
}

fn fov_deg(s: &str) -> Result<f32, String> {
    match values::finite(s)? {
        d if d > 0.0 && d < 180.0 => Ok(d),
        _ => Err("must be between 0 and 180 degrees (exclusive)".into()),
    }
}

fn frames(s: &str) -> Result<u32, String> {
    match s.trim().parse::<u32>() {
        Ok(n) if (1..=MAX_FRAMES).contains(&n) => Ok(n),
        _ => Err(format!("expected 1 to {MAX_FRAMES} frames")),
    }
}

fn orbit_deg(s: &str) -> Result<f32, String> {
    match values::finite(s)? {
        d if d.abs() <= MAX_ORBIT_DEG => Ok(d),
        _ => Err(format!("must be -{MAX_ORBIT_DEG} to {MAX_ORBIT_DEG} degrees")),
    }
}

fn dolly_fraction(s: &str) -> Result<f32, String> {
    match values::finite(s)? {
        f if (0.0..1.0).contains(&f) => Ok(f),
        _ => Err("must be at least 0 and below 1 (1 puts the eye on the target)".into()),
    }
}

fn unit_interval(s: &str) -> Result<f32, String> {
    match values::finite(s)? {
        w if (0.0..=1.0).contains(&w) => Ok(w),
        _ => Err("must be 0 to 1".into()),
    }
}

/// Default orbit: 10 degrees over the run (see `--path-degrees`).
pub const DEFAULT_ORBIT_DEG: f32 = 10.0;
/// Default dolly: a tenth of the eye-target distance over the run.
pub const DEFAULT_DOLLY_FRACTION: f32 = 0.1;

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

/// How the camera moves over a multi-frame run; frame 0 is always the scene's camera and the
/// last frame is at the full amount.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraPath {
    /// Rotate the eye about the vertical axis through the target by `total_deg` degrees;
    /// positive is counter-clockwise seen from above.
    Orbit { total_deg: f32 },
    /// Move the eye towards the target by `fraction` of their distance, 0 <= fraction < 1.
    Dolly { fraction: f32 },
}

/// The AO flags, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct AoArgs {
    pub method: AoMethod,
    pub preset: Preset,
    pub resolution: ResolutionName,
    /// Near-field radius R, world units; `None` takes the scene's default (see
    /// `setup::ao_radius`).
    pub radius: Option<f32>,
    /// Rays per pixel of the ground truth; 0 means none.
    pub reference_rays: u32,
    pub cache_dir: PathBuf,
    /// 1 is a single, median-timed frame; more run along [`AoArgs::path`] with the noise
    /// rotated every frame.
    pub frames: u32,
    pub path: CameraPath,
    /// The temporal filter of a multi-frame run; `None` for one frame or `--no-temporal`.
    pub temporal: Option<TemporalSettings>,
    /// Bent normals and SSDO besides k_A.
    pub outputs: Outputs,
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
    pub gbuffer_method: layered_ao::peel::LayerGenerator,
    pub guard_band: layered_ao::pipeline::GuardBand,
    pub out_dir: PathBuf,
    pub print_plan: bool,
    pub device: DeviceChoice,
    pub export_gltf: Option<PathBuf>,
    /// `--validation`; the environment variable is honoured by the crate itself.
    pub validation: bool,
    pub ao: AoArgs,
    /// The flags this run was made from, for metrics.json's `"config"`.
    pub flags: Flags,
}

/// Parses the command line (the program name first), with `--config`'s saved flags where
/// given, and checks it.
pub fn parse(args: impl IntoIterator<Item = OsString>) -> Result<Options, clap::Error> {
    let parsed = config::parse::<Flags>(args, |f| f.config.as_deref())?;
    resolve(parsed.flags).map_err(|e| Flags::command().error(ErrorKind::ArgumentConflict, e))
}

/// The flags, checked against each other. A flag that cannot take effect is an error rather
/// than silently ignored: it says the run is not the one the user meant.
pub fn resolve(flags: Flags) -> Result<Options, String> {
    let sequence = [
        ("--path", flags.path.is_some()),
        ("--path-degrees", flags.path_degrees.is_some()),
        ("--path-fraction", flags.path_fraction.is_some()),
        ("--temporal-weight", flags.temporal_weight.is_some()),
        ("--no-temporal", flags.no_temporal),
    ];
    if flags.frames == 1 {
        if let Some((flag, _)) = sequence.iter().find(|(_, set)| *set) {
            return Err(format!(
                "{flag} needs --frames N with N > 1 (one frame has no camera path and no temporal filter)"
            ));
        }
    }
    let path = match flags.path.unwrap_or(PathKind::Orbit) {
        PathKind::Orbit => {
            if flags.path_fraction.is_some() {
                return Err("--path-fraction applies to --path dolly; an orbit takes --path-degrees".into());
            }
            CameraPath::Orbit {
                total_deg: flags.path_degrees.unwrap_or(DEFAULT_ORBIT_DEG),
            }
        }
        PathKind::Dolly => {
            if flags.path_degrees.is_some() {
                return Err("--path-degrees applies to --path orbit; a dolly takes --path-fraction".into());
            }
            CameraPath::Dolly {
                fraction: flags.path_fraction.unwrap_or(DEFAULT_DOLLY_FRACTION),
            }
        }
    };
    if flags.no_temporal && flags.temporal_weight.is_some() {
        return Err("--temporal-weight and --no-temporal contradict each other".into());
    }
    let outputs = Outputs::parse(&flags.outputs).map_err(|e| e.to_string())?;
    if outputs.any() && !flags.method.has_directional() {
        return Err(format!(
            "--outputs {}: {} reads no normals, so it has no directions for bent normals or SSDO",
            flags.outputs,
            flags.method.name()
        ));
    }
    if outputs.any() && flags.frames > 1 {
        return Err("--outputs bent-normals/ssdo are written for one frame; drop --frames".into());
    }
    let temporal = (flags.frames > 1 && !flags.no_temporal).then(|| TemporalSettings {
        history_weight: flags
            .temporal_weight
            .unwrap_or(TemporalSettings::default().history_weight),
        ..TemporalSettings::default()
    });
    Ok(Options {
        scene: flags.scene.clone(),
        width_px: flags.width,
        height_px: flags.height,
        camera: CameraArgs {
            eye: flags.eye,
            target: flags.target,
            up: flags.up,
            fov_y_deg: flags.fov_y,
            projection: flags.projection,
            near: flags.near,
            far: flags.far,
            ortho_height: flags.ortho_height,
        },
        layers: flags.layers,
        min_separation: flags.min_separation,
        gbuffer_method: flags.gbuffer_method,
        guard_band: flags.guard_band.band(),
        out_dir: flags.out.clone(),
        print_plan: flags.print_plan,
        device: flags
            .device
            .as_deref()
            .map_or(DeviceChoice::Auto, DeviceChoice::parse),
        export_gltf: flags.export_gltf.clone(),
        validation: flags.validation,
        ao: AoArgs {
            method: flags.method,
            preset: flags.preset,
            resolution: flags.resolution,
            radius: flags.radius,
            reference_rays: flags.reference,
            cache_dir: flags.cache.clone(),
            frames: flags.frames,
            path,
            temporal,
            outputs,
        },
        flags,
    })
}

#[cfg(test)]
impl Default for Options {
    fn default() -> Self {
        parse([OsString::from("render")]).expect("no flags parse")
    }
}

#[cfg(test)]
mod tests;
