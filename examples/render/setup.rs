//! Turning the command line into geometry, a camera and an AO radius: the scene (built-in or
//! glTF file), its default camera and radius, and the overrides applied on top.

use crate::cli::{CameraArgs, ProjectionKind};
use crate::error::RenderError;
use glam::Vec3;
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::scene::builtin::{builtin, BUILTIN_NAMES};
use layered_ao::scene::{gltf_io, ClipPlanes, FlatMesh, Scene};
use std::path::Path;

/// Vertical field of view of the camera made up for a glTF file without one: a moderate lens,
/// the same as most built-in scenes use.
const FILE_CAMERA_FOV_Y_DEG: f32 = 50.0;
/// Direction (from the scene's centre) of that camera: in front, a little above, so floors
/// and fronts are both visible.
const FILE_CAMERA_DIRECTION: Vec3 = Vec3::new(0.35, 0.45, 1.0);
/// `up` must be at least this far from parallel to the view direction (sine of the angle);
/// closer, the roll is decided by rounding.
const MIN_UP_SINE: f32 = 1e-4;
/// Default AO radius of a glTF file, as a fraction of its bounding-box diagonal: files carry
/// no radius, and a fraction of the scene's size works whatever the file's units are. 5% is
/// where the built-in scenes' own radii lie (4% to 11% of their diagonals; grazing, whose
/// ground runs to the horizon, aside): a near field that darkens creases and contacts while
/// leaving open surfaces lit.
pub const FILE_RADIUS_FRACTION_OF_DIAGONAL: f32 = 0.05;

/// Where the AO radius came from (reported in metrics.json).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RadiusSource {
    /// `--radius`.
    Flag,
    /// The built-in scene's own radius.
    Scene,
    /// [`FILE_RADIUS_FRACTION_OF_DIAGONAL`] of the file's bounding-box diagonal.
    BoundingBox,
}

impl RadiusSource {
    pub fn name(self) -> &'static str {
        match self {
            RadiusSource::Flag => "--radius",
            RadiusSource::Scene => "scene",
            RadiusSource::BoundingBox => "5% of the bounding-box diagonal",
        }
    }
}

/// The scene to render, flattened, with the camera it is seen through.
pub struct Setup {
    /// The built-in name, or the file name as given.
    pub scene_name: String,
    pub flat: FlatMesh,
    pub camera: Camera,
    /// The point the camera looks at: `--target`, else the point of the view axis nearest the
    /// scene's centre. A multi-frame path orbits about it or dollies towards it.
    pub target: Vec3,
    /// World up, unit length: `--up`, else +Y (the built-in scenes' and glTF's up). An orbit
    /// turns about this axis through the target.
    pub vertical: Vec3,
    /// The AO radius without `--radius`, world units, and where it comes from.
    pub default_radius_world: f32,
    pub default_radius_source: RadiusSource,
}

/// The AO radius, world units: `--radius` when given, else the scene's default. Checked here
/// rather than at load, because `--radius` makes a file's size irrelevant.
pub fn ao_radius(setup: &Setup, flag: Option<f32>) -> Result<(f32, RadiusSource), RenderError> {
    let (radius, source) = match flag {
        Some(r) => (r, RadiusSource::Flag),
        None => (setup.default_radius_world, setup.default_radius_source),
    };
    if !(radius > 0.0 && radius.is_finite()) {
        // Only a default can get here (the parser checks --radius): a file whose bounding box
        // has no size, or one so large its diagonal overflows.
        return Err(RenderError::Scene(format!(
            "scene {}: the default AO radius {radius} ({}) is not usable; give --radius",
            setup.scene_name,
            source.name()
        )));
    }
    Ok((radius, source))
}

pub fn load(scene_arg: &str, camera_args: &CameraArgs, aspect: f32) -> Result<Setup, RenderError> {
    let (scene_name, scene, default_camera, scene_radius) = if let Some(b) = builtin(scene_arg) {
        (b.name.to_string(), b.scene, Some(b.camera), Some(b.radius))
    } else {
        let path = Path::new(scene_arg);
        let is_gltf = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"));
        if !is_gltf && !path.exists() {
            return Err(RenderError::usage(
                "--scene",
                format!(
                    "{scene_arg:?}: neither a built-in scene ({}) nor a .gltf/.glb file",
                    BUILTIN_NAMES.join(", ")
                ),
            ));
        }
        let loaded = gltf_io::load_gltf(path)?;
        for w in &loaded.warnings {
            crate::warn(&format!("{}: {w}", path.display()));
        }
        (scene_arg.to_string(), loaded.scene, None, None)
    };
    let flat = flatten_checked(&scene, &scene_name)?;
    let (default_radius_world, default_radius_source) = match scene_radius {
        Some(r) => (r, RadiusSource::Scene),
        None => (
            FILE_RADIUS_FRACTION_OF_DIAGONAL * flat.bounds().diagonal(),
            RadiusSource::BoundingBox,
        ),
    };

    let own_camera = default_camera.is_some();
    let base = match default_camera {
        Some(c) => c,
        None => camera_for_bounds(&flat, aspect)?,
    };
    let Placed { camera, target } = apply_overrides(&base, own_camera, camera_args, &flat)?;
    // `--up` was checked to be non-zero by `apply_overrides`.
    let vertical = camera_args.up.map_or(Vec3::Y, Vec3::normalize);
    Ok(Setup {
        scene_name,
        flat,
        camera,
        target,
        vertical,
        default_radius_world,
        default_radius_source,
    })
}

fn flatten_checked(scene: &Scene, name: &str) -> Result<FlatMesh, RenderError> {
    scene
        .validate()
        .map_err(|e| RenderError::Scene(format!("scene {name}: {e}")))?;
    let flat = scene.flatten();
    if flat.triangle_count() == 0 || flat.bounds().is_empty() {
        return Err(RenderError::Scene(format!("scene {name} has no triangles")));
    }
    Ok(flat)
}

/// A camera that frames the bounding sphere of `flat`, for files that bring no camera.
fn camera_for_bounds(flat: &FlatMesh, aspect: f32) -> Result<Camera, RenderError> {
    let b = flat.bounds();
    let centre = 0.5 * (b.min + b.max);
    let radius = 0.5 * b.diagonal();
    if !(radius > 0.0 && radius.is_finite()) {
        return Err(RenderError::Scene(
            "the scene's bounds are degenerate (a point) or not finite; give --eye and --target".into(),
        ));
    }
    let fov_y = FILE_CAMERA_FOV_Y_DEG.to_radians();
    // The narrower of the two fields of view decides what fits; 10% margin.
    let half_fov = (0.5 * fov_y).min((aspect * (0.5 * fov_y).tan()).atan());
    let distance = 1.1 * radius / half_fov.sin();
    let eye = centre + FILE_CAMERA_DIRECTION.normalize() * distance;
    // Placeholder planes: `apply_overrides` fits them to the eye finally used.
    Ok(Camera::look_at(
        eye,
        centre,
        Vec3::Y,
        Projection::Perspective {
            fov_y_rad: fov_y,
            near: 1e-3 * distance,
            far: distance + 2.0 * radius,
            depth: DepthMode::Standard,
        },
    ))
}

/// A camera and the point it looks at.
pub struct Placed {
    pub camera: Camera,
    pub target: Vec3,
}

/// The base camera with every given override applied. Nothing given to a scene's own camera
/// (`own_camera`): that camera exactly. Clip planes not given by `--near`/`--far` follow the
/// camera actually used ([`ClipPlanes::fit`]) unless it is the scene's own camera with its own
/// kind of projection, whose planes were chosen for that view.
pub fn apply_overrides(
    base: &Camera,
    own_camera: bool,
    args: &CameraArgs,
    flat: &FlatMesh,
) -> Result<Placed, RenderError> {
    let world_from_view = base.view_from_world.inverse();
    let eye0 = base.eye();
    let forward0 = (-world_from_view.z_axis.truncate()).normalize();
    let up0 = world_from_view.y_axis.truncate().normalize();
    // Cameras do not store their target: the point on the view axis nearest the scene's centre
    // stands in for it (the look direction is what matters; the distance sets the ortho default).
    let b = flat.bounds();
    let centre = 0.5 * (b.min + b.max);
    let target0 = eye0 + forward0 * (centre - eye0).dot(forward0).max(base.near());

    let view_from_world = if args.eye.is_none() && args.target.is_none() && args.up.is_none() {
        base.view_from_world
    } else {
        let eye = args.eye.unwrap_or(eye0);
        let target = args.target.unwrap_or(target0);
        let up = args.up.unwrap_or(up0);
        let dir = target - eye;
        if dir.length() <= 1e-6 * eye.length().max(1.0) {
            return Err(RenderError::usage(
                "--eye",
                format!("{eye} and the target {target} coincide"),
            ));
        }
        if up.length() == 0.0 || dir.normalize().cross(up.normalize()).length() < MIN_UP_SINE {
            return Err(RenderError::usage(
                "--up",
                format!(
                    "{up} is zero or parallel to the view direction {}",
                    dir.normalize()
                ),
            ));
        }
        layered_ao::camera::look_at(eye, target, up)
    };
    let eye = view_from_world.inverse().w_axis.truncate();
    let target = args.target.unwrap_or(target0);
    let target_distance = (target - eye).length();

    let (fov0, near0, far0, kind0) = match base.projection {
        Projection::Perspective {
            fov_y_rad,
            near,
            far,
            depth,
        } => {
            let kind = match depth {
                DepthMode::Standard => ProjectionKind::Standard,
                DepthMode::Reversed => ProjectionKind::Reversed,
                DepthMode::ReversedInfinite => ProjectionKind::Infinite,
            };
            (fov_y_rad, near, far, kind)
        }
        Projection::Orthographic { near, far, .. } => (
            FILE_CAMERA_FOV_Y_DEG.to_radians(),
            near,
            far,
            ProjectionKind::Ortho,
        ),
    };
    let fov_y_rad = args.fov_y_deg.map_or(fov0, f32::to_radians);
    let kind = args.projection.unwrap_or(kind0);
    let moved = args.eye.is_some() || args.target.is_some() || args.up.is_some();
    let is_ortho = |k: ProjectionKind| k == ProjectionKind::Ortho;
    let keep_own_planes = own_camera && !moved && is_ortho(kind) == is_ortho(kind0);
    let (near_default, far_default) = if keep_own_planes && far0.is_finite() {
        (near0, far0)
    } else {
        // Only the view and the kind (ortho or not) matter to the fit; the rest is a stand-in.
        let projection = if is_ortho(kind) {
            Projection::Orthographic {
                height: 1.0,
                near: 0.0,
                far: 1.0,
            }
        } else {
            Projection::Perspective {
                fov_y_rad,
                near: 1.0,
                far: 2.0,
                depth: DepthMode::Standard,
            }
        };
        let probe = Camera {
            view_from_world,
            projection,
        };
        // No geometry in front of the eye: an empty picture whatever the planes.
        let fitted = ClipPlanes::fit(flat, &probe).unwrap_or(ClipPlanes {
            near: near0,
            far: 2.0 * ((centre - eye).length() + 0.5 * b.diagonal()),
        });
        let near = if keep_own_planes { near0 } else { fitted.near };
        (near, fitted.far)
    };
    let near = args.near.unwrap_or(near_default);
    // A --near beyond the fitted far (a user's choice) still gets a usable far default.
    let far = args.far.unwrap_or(far_default.max(2.0 * near));
    if kind == ProjectionKind::Infinite && args.far.is_some() {
        crate::warn("--far is ignored by --projection infinite");
    }
    if kind != ProjectionKind::Ortho && args.ortho_height.is_some() {
        crate::warn(&format!(
            "--ortho-height is ignored by --projection {}",
            kind.name()
        ));
    }
    let depth_mode = match kind {
        ProjectionKind::Standard => Some(DepthMode::Standard),
        ProjectionKind::Reversed => Some(DepthMode::Reversed),
        ProjectionKind::Infinite => Some(DepthMode::ReversedInfinite),
        ProjectionKind::Ortho => None,
    };
    let projection = match depth_mode {
        Some(depth) => {
            if near <= 0.0 {
                return Err(RenderError::usage(
                    "--near",
                    format!("{near}: a perspective projection needs near > 0"),
                ));
            }
            if depth != DepthMode::ReversedInfinite && far <= near {
                return Err(RenderError::usage(
                    "--far",
                    format!("{far} must be greater than --near {near}"),
                ));
            }
            Projection::Perspective {
                fov_y_rad,
                near,
                far,
                depth,
            }
        }
        None => {
            if far <= near {
                return Err(RenderError::usage(
                    "--far",
                    format!("{far} must be greater than --near {near}"),
                ));
            }
            // The default frames what the perspective view shows at the target distance, so
            // switching projection keeps the subject the same size.
            let height = args
                .ortho_height
                .unwrap_or(2.0 * target_distance * (0.5 * fov_y_rad).tan());
            if !(height > 0.0 && height.is_finite()) {
                return Err(RenderError::usage(
                    "--ortho-height",
                    format!("not given, and the derived height {height} is not usable"),
                ));
            }
            Projection::Orthographic { height, near, far }
        }
    };
    Ok(Placed {
        camera: Camera {
            view_from_world,
            projection,
        },
        target,
    })
}

/// The projection as the plan and metrics files report it; `None` where a value does not
/// apply (no field of view for ortho, no far plane for infinite, no height for perspective).
pub struct ProjectionInfo {
    pub kind: ProjectionKind,
    pub fov_y_deg: Option<f32>,
    pub near: f32,
    pub far: Option<f32>,
    pub ortho_height: Option<f32>,
}

pub fn projection_info(camera: &Camera) -> ProjectionInfo {
    match camera.projection {
        Projection::Perspective {
            fov_y_rad,
            near,
            far,
            depth,
        } => {
            let kind = match depth {
                DepthMode::Standard => ProjectionKind::Standard,
                DepthMode::Reversed => ProjectionKind::Reversed,
                DepthMode::ReversedInfinite => ProjectionKind::Infinite,
            };
            ProjectionInfo {
                kind,
                fov_y_deg: Some(fov_y_rad.to_degrees()),
                near,
                far: (kind != ProjectionKind::Infinite).then_some(far),
                ortho_height: None,
            }
        }
        Projection::Orthographic { height, near, far } => ProjectionInfo {
            kind: ProjectionKind::Ortho,
            fov_y_deg: None,
            near,
            far: Some(far),
            ortho_height: Some(height),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_planes_are_the_scenes_own_only_for_its_own_view() {
        let aspect = 4.0 / 3.0;
        let planes = |args: CameraArgs| {
            let c = load("cornell", &args, aspect).unwrap().camera;
            (c.near(), c.far())
        };
        // cornell's own camera keeps its chosen planes, also with another depth mapping.
        assert_eq!(planes(CameraArgs::default()), (2.0, 10.0));
        let reversed = CameraArgs {
            projection: Some(ProjectionKind::Reversed),
            ..CameraArgs::default()
        };
        assert_eq!(planes(reversed), (2.0, 10.0));
        // An eye inside the room (1.2 from the back wall): fitted, nothing in front clipped.
        let inside = CameraArgs {
            eye: Some(Vec3::new(0.0, 2.0, -0.8)),
            target: Some(Vec3::new(0.0, 2.0, -2.0)),
            ..CameraArgs::default()
        };
        let (near, far) = planes(inside.clone());
        assert!(near > 0.0 && near < 0.2 && far > 1.2, "{near} {far}");
        // Orthographic from a perspective camera starts at the view plane; flags still win.
        let ortho = CameraArgs {
            projection: Some(ProjectionKind::Ortho),
            ..CameraArgs::default()
        };
        assert_eq!(planes(ortho).0, 0.0);
        let given = CameraArgs {
            near: Some(0.5),
            far: Some(7.0),
            ..inside
        };
        assert_eq!(planes(given), (0.5, 7.0));
    }

    #[test]
    fn radius_defaults_to_the_scene_or_the_bounds() {
        let aspect = 4.0 / 3.0;
        let cornell = load("cornell", &CameraArgs::default(), aspect).unwrap();
        let own = builtin("cornell").unwrap().radius;
        assert_eq!(ao_radius(&cornell, None).unwrap(), (own, RadiusSource::Scene));
        assert_eq!(ao_radius(&cornell, Some(0.2)).unwrap(), (0.2, RadiusSource::Flag));

        // The same geometry as a file: no radius of its own, so 5% of the diagonal.
        let path = std::env::temp_dir().join(format!("render-radius-{}.glb", std::process::id()));
        gltf_io::export_glb(&cornell.flat, &path).unwrap();
        let file = load(path.to_str().unwrap(), &CameraArgs::default(), aspect);
        let _ = std::fs::remove_file(&path);
        let file = file.unwrap();
        let (r, source) = ao_radius(&file, None).unwrap();
        assert_eq!(source, RadiusSource::BoundingBox);
        let expected = FILE_RADIUS_FRACTION_OF_DIAGONAL * cornell.flat.bounds().diagonal();
        assert!((r - expected).abs() <= 1e-5 * expected, "{r} vs {expected}");
        assert_eq!(ao_radius(&file, Some(3.0)).unwrap(), (3.0, RadiusSource::Flag));
    }
}
