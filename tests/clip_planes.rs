//! Clip planes that follow the camera actually used: the library rule ([`ClipPlanes::fit`]) on
//! the CPU, and `render` end to end on a glTF file seen from an eye well inside the automatic
//! camera's near distance (needs Vulkan; lavapipe in CI).

use glam::Vec3;
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::raycast::RayCaster;
use layered_ao::scene::builtin::{box_mesh_open_bottom, quad_mesh};
use layered_ao::scene::clip::{ClipPlanes, MIN_NEAR_FRACTION_OF_FAR};
use layered_ao::scene::{FlatMesh, Node, Scene};

/// A floor 8 m wide with a table (1.2 x 0.75 x 0.8 m) in its middle: the scene where a near
/// plane fitted to a far automatic camera clipped the whole foreground.
fn floor_and_table() -> FlatMesh {
    let meshes = vec![
        // Z x X = +Y: the floor faces up.
        quad_mesh(Vec3::ZERO, Vec3::Z * 4.0, Vec3::X * 4.0),
        box_mesh_open_bottom(Vec3::new(-0.6, 0.0, -0.4), Vec3::new(0.6, 0.75, 0.4)),
    ];
    let nodes = (0..meshes.len())
        .map(|mesh| Node {
            mesh,
            world_from_object: glam::DMat4::IDENTITY,
        })
        .collect();
    Scene { meshes, nodes }.flatten()
}

/// Standing 4.6 m from the table at eye height, looking at it.
const EYE: Vec3 = Vec3::new(0.0, 1.6, 4.6);
const TARGET: Vec3 = Vec3::new(0.0, 0.5, 0.0);
const FOV_Y_DEG: f32 = 50.0;

fn perspective(eye: Vec3, target: Vec3, fov_y_deg: f32) -> Camera {
    Camera::look_at(
        eye,
        target,
        Vec3::Y,
        Projection::Perspective {
            fov_y_rad: fov_y_deg.to_radians(),
            // Deliberately wrong planes: the fit must not depend on them.
            near: 4.6,
            far: 5.0,
            depth: DepthMode::Standard,
        },
    )
}

/// View depth of the first surface each pixel's primary ray meets (no clipping), row-major;
/// `None` where the ray meets nothing.
fn visible_depths(flat: &FlatMesh, camera: &Camera, w: u32, h: u32) -> Vec<Option<f32>> {
    let caster = RayCaster::new(flat);
    let mut out = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let ray = camera.primary_ray_world(x, y, w, h);
            out.push(
                caster
                    .nearest(ray.origin, ray.dir, f32::INFINITY)
                    .map(|hit| -camera.view_from_world.transform_point3(hit.position).z),
            );
        }
    }
    out
}

#[test]
fn fitted_planes_keep_every_visible_surface_between_them() {
    let flat = floor_and_table();
    // The problem view, a wide lens on a wide frame, and a view from far away.
    for (eye, fov_y_deg, (w, h)) in [
        (EYE, FOV_Y_DEG, (64, 48)),
        (EYE, 120.0, (96, 32)),
        (Vec3::new(3.0, 0.3, 1.0), 90.0, (64, 48)),
        (Vec3::new(0.0, 6.0, 14.0), 40.0, (64, 48)),
    ] {
        let camera = perspective(eye, TARGET, fov_y_deg);
        let planes = ClipPlanes::fit(&flat, &camera).expect("geometry in front");
        assert!(planes.near > 0.0 && planes.far > planes.near, "{planes:?}");
        let depths = visible_depths(&flat, &camera, w, h);
        let seen: Vec<f32> = depths.iter().flatten().copied().collect();
        assert!(
            seen.len() > depths.len() / 10,
            "eye {eye}: {} of {} pixels see the scene",
            seen.len(),
            depths.len()
        );
        for d in seen {
            assert!(
                d > planes.near && d < planes.far,
                "eye {eye}: depth {d} outside {planes:?}"
            );
        }
    }
}

#[test]
fn near_is_small_against_the_nearest_geometry_and_far_is_beyond_the_farthest() {
    let flat = floor_and_table();
    let camera = perspective(EYE, TARGET, FOV_Y_DEG);
    let planes = ClipPlanes::fit(&flat, &camera).expect("geometry in front");
    // The floor's front edge (z = 4), 1.6 below and 0.6 ahead of the eye, is the nearest
    // geometry.
    let nearest = Vec3::new(0.0, 1.6, 0.6).length();
    assert!((planes.near - 0.1 * nearest).abs() < 1e-5, "{planes:?}");
    let deepest = flat
        .positions
        .iter()
        .map(|&p| -camera.view_from_world.transform_point3(p).z)
        .fold(0.0, f32::max);
    assert!(planes.far > deepest, "{planes:?} vs {deepest}");

    // The planes go into a projection unchanged, keeping its other parameters.
    let Projection::Perspective {
        fov_y_rad,
        near,
        far,
        depth,
    } = planes.apply(camera.projection)
    else {
        panic!("still perspective");
    };
    assert_eq!((near, far, depth), (planes.near, planes.far, DepthMode::Standard));
    assert_eq!(fov_y_rad, FOV_Y_DEG.to_radians());
}

#[test]
fn ortho_starts_at_the_view_plane_and_an_eye_on_a_surface_keeps_a_positive_near() {
    let flat = floor_and_table();
    let ortho = Camera {
        projection: Projection::Orthographic {
            height: 3.0,
            near: 4.0,
            far: 5.0,
        },
        ..perspective(EYE, TARGET, FOV_Y_DEG)
    };
    let planes = ClipPlanes::fit(&flat, &ortho).expect("geometry in front");
    assert_eq!(planes.near, 0.0);
    assert!(planes.far > 8.0);

    // An eye exactly on the floor: distance 0 to it, yet a usable perspective near.
    let on_floor = perspective(Vec3::new(1.0, 0.0, 2.0), TARGET, FOV_Y_DEG);
    let planes = ClipPlanes::fit(&flat, &on_floor).expect("geometry in front");
    assert_eq!(planes.near, MIN_NEAR_FRACTION_OF_FAR * planes.far);
    assert!(planes.near > 0.0);
}

#[test]
fn nothing_in_front_of_the_eye_gives_no_planes() {
    let flat = floor_and_table();
    // Below the floor, looking down: everything is behind the eye.
    let camera = perspective(Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.0, -2.0, 0.0), FOV_Y_DEG);
    let camera = Camera::look_at(
        camera.eye(),
        Vec3::new(0.0, -2.0, 0.0),
        Vec3::Z,
        camera.projection,
    );
    assert_eq!(ClipPlanes::fit(&flat, &camera), None);
    assert_eq!(
        ClipPlanes::fit(&FlatMesh::default(), &perspective(EYE, TARGET, 50.0)),
        None
    );
}

/// `render --scene FILE.glb --eye ... --target ...` with no `--near`/`--far`: every pixel whose
/// CPU primary ray meets a surface has that surface in layer 0 of the G-buffer, and
/// `metrics.json` states the planes used.
#[cfg(all(feature = "gltf", feature = "images"))]
#[test]
fn render_with_a_near_user_eye_clips_nothing_in_front_of_it() {
    use layered_ao::image_io::read_exr_gray_f32;
    use layered_ao::scene::gltf_io::export_glb;
    use std::process::Command;

    let dir = tempfile::tempdir().expect("temp dir");
    let glb = dir.path().join("floor_and_table.glb");
    let flat = floor_and_table();
    export_glb(&flat, &glb).expect("export");
    let out = dir.path().join("out");
    let (w, h) = (64u32, 48u32);
    let vec3 = |v: Vec3| format!("{},{},{}", v.x, v.y, v.z);
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // The same profile and features as the tests, so the library build is reused.
    let status = Command::new(cargo)
        .args(["run", "--quiet", "--all-features", "--example", "render", "--"])
        .arg("--scene")
        .arg(&glb)
        .args(["--eye", &vec3(EYE), "--target", &vec3(TARGET), "--up", "0,1,0"])
        .args(["--fov-y", &FOV_Y_DEG.to_string()])
        .args(["--width", &w.to_string(), "--height", &h.to_string()])
        .args(["--layers", "1", "--method", "ssao", "--preset", "low"])
        .arg("--out")
        .arg(&out)
        .status()
        .expect("cargo runs");
    assert!(status.success(), "render failed: {status}");

    let camera = perspective(EYE, TARGET, FOV_Y_DEG);
    let depths = visible_depths(&flat, &camera, w, h);
    // The view reaches in front of where the automatic camera put its near plane (half the gap
    // between its eye and the bounding sphere, 4.5 here), so the old rule would clip it.
    let nearest_seen = depths.iter().flatten().copied().fold(f32::INFINITY, f32::min);
    assert!(nearest_seen < 3.0, "nearest visible depth {nearest_seen}");

    let (rw, rh, layer0) = read_exr_gray_f32(&out.join("depth_layer0.exr")).expect("depth_layer0.exr");
    assert_eq!((rw, rh), (w, h));
    let mut covered = 0;
    for (i, (truth, gbuffer)) in depths.iter().zip(&layer0).enumerate() {
        let (x, y) = (i as u32 % w, i as u32 / w);
        if let Some(d) = truth {
            assert!(
                gbuffer.is_finite(),
                "pixel ({x}, {y}): surface at depth {d} missing"
            );
            // Layer 0 is that surface: the same depth to rasterisation precision.
            assert!(
                (gbuffer - d).abs() <= 1e-3 * d,
                "pixel ({x}, {y}): {gbuffer} vs {d}"
            );
            covered += 1;
        }
    }
    assert!(covered > 0);

    let metrics = std::fs::read_to_string(out.join("metrics.json")).expect("metrics.json");
    let metrics: gltf::json::Value = gltf::json::deserialize::from_str(&metrics).expect("JSON");
    let number = |key: &str| metrics.get(key).and_then(|v| v.as_f64()).map(|v| v as f32);
    let fitted = ClipPlanes::fit(&flat, &camera).expect("planes");
    assert_eq!(number("near"), Some(fitted.near));
    assert_eq!(number("far"), Some(fitted.far));
}
