//! The directional references (bent normals, SSDO, the AO-only baseline, layer 0's direct
//! light), checked against closed forms, and their cache, determinism and metrics.
//!
//! Tolerances: every estimate is a mean over N cosine-weighted rays, so it is compared with
//! the analytic value within 4 of the standard errors the reference reports for it (the
//! sample standard deviation over sqrt(N), as if the rays were independent; the stratified
//! rays scatter far less, so the checks are conservative). A reported standard error is
//! itself checked against an analytic upper bound, so that an inflated one cannot make a
//! check vacuous. Values that are exact (k_A = 1 on an open plane, a zero bounce) must be
//! exact up to f32 rounding.
#![cfg(feature = "reference")]

use glam::Vec3;
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{
    ao_baseline, bent_normal_metrics, compute_directional_reference,
    compute_directional_reference_with_threads, compute_reference, ssdo_metrics, view_to_world_directions,
    CacheOutcome, DirectionalImage, DirectionalKey, DirectionalSettings, InvalidReason, Lighting,
    LightingField, MetricsError, ReferenceCache, ReferenceError,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::scene::FlatMesh;
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------------
// Scene helpers (world up is +Y: the sky's gradient is defined by it)

type Tri = [Vec3; 3];

/// A mesh of separate triangles; `albedo` per triangle (empty: the default everywhere).
fn mesh_of(tris: &[Tri], albedo: &[Vec3]) -> FlatMesh {
    FlatMesh {
        positions: tris.iter().flatten().copied().collect(),
        normals: Vec::new(),
        indices: (0..3 * tris.len() as u32).collect(),
        albedo: albedo.iter().flat_map(|&a| [a; 3]).collect(),
    }
}

/// Two triangles a-b-c, a-c-d.
fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> [Tri; 2] {
    [[a, b, c], [a, c, d]]
}

fn perspective(fov_deg: f32, near: f32, far: f32) -> Projection {
    Projection::Perspective {
        fov_y_rad: fov_deg.to_radians(),
        near,
        far,
        depth: DepthMode::Reversed,
    }
}

fn directional(
    mesh: &FlatMesh,
    camera: &Camera,
    w: u32,
    h: u32,
    s: &DirectionalSettings,
) -> DirectionalImage {
    let caster = RayCaster::new(mesh);
    compute_directional_reference(mesh, &caster, camera, w, h, s).expect("valid settings")
}

fn settings(radius: f32, rays: u32) -> DirectionalSettings {
    DirectionalSettings {
        seed: 1,
        ..DirectionalSettings::new(radius, rays)
    }
}

fn rgb(v: Vec3) -> [f64; 3] {
    v.as_dvec3().to_array()
}

// ---------------------------------------------------------------------------------------------
// A floor point beside an infinite wall

const FLOOR_ALBEDO: Vec3 = Vec3::new(0.6, 0.5, 0.4);
const WALL_ALBEDO: Vec3 = Vec3::new(0.3, 0.7, 0.5);

/// A floor (y = 0, normal +Y) and a wall in the plane x = -d facing +X, both 50 R in half
/// extent and the wall 50 R tall: every ray that reaches the wall's plane within R hits it,
/// so within the near field the wall is infinite.
fn floor_beside_wall(d: f32, radius: f32) -> FlatMesh {
    let l = 50.0 * radius;
    let floor = quad(
        Vec3::new(-d, 0.0, -l),
        Vec3::new(-d, 0.0, l),
        Vec3::new(l, 0.0, l),
        Vec3::new(l, 0.0, -l),
    );
    let wall = quad(
        Vec3::new(-d, 0.0, -l),
        Vec3::new(-d, l, -l),
        Vec3::new(-d, l, l),
        Vec3::new(-d, 0.0, l),
    );
    let tris = [floor, wall].concat();
    mesh_of(&tris, &[FLOOR_ALBEDO, FLOOR_ALBEDO, WALL_ALBEDO, WALL_ALBEDO])
}

/// The closed forms at a floor point at distance d from the wall, a = d / R < 1.
///
/// With the floor normal +Y, a direction w = (x, y, z) is blocked when it reaches the wall's
/// plane x = -d within R, i.e. when x <= -a. The cosine-weighted measure cos(theta) dw is the
/// area measure of the unit disk (x, z) in the floor's plane (Malley), on which
/// y = sqrt(1 - x^2 - z^2). The open part is the disk minus the segment x <= -a, of area
/// A = acos(a) - a sqrt(1 - a^2), so:
///
/// - k_A = 1 - A / pi;
/// - B = Integral of v w cos(theta) dw: B_x = -Integral over the segment of x = (2/3)(1 - a^2)^(3/2),
///   B_z = 0 by symmetry, and B_y = 2 pi / 3 - Integral over the segment of y, where the inner
///   integral over z of sqrt(c^2 - z^2) is pi c^2 / 2 with c^2 = 1 - x^2, giving
///   B_y = 2 pi / 3 - (pi / 6)(1 - a)^2 (2 + a);
///   the bent normal tilts away from the wall by atan(B_x / B_y) from the vertical, in the
///   plane perpendicular to the wall;
/// - E_sky = L_h pi k_A + (L_z - L_h) B_y (w_y >= 0 on the floor's hemisphere);
/// - E_bounce = pi (1 - k_A) L_direct(wall): the wall is uniform, lit at n . l with n = +X.
struct WallClosedForm {
    k_a: f64,
    b: [f64; 3],
    tilt_rad: f64,
    sky: [f64; 3],
    bounce: [f64; 3],
}

fn wall_closed_form(a: f64, lighting: &Lighting) -> WallClosedForm {
    let a = a.min(1.0);
    let segment = a.acos() - a * (1.0 - a * a).sqrt();
    let k_a = 1.0 - segment / PI;
    let b = [
        (2.0 / 3.0) * (1.0 - a * a).powf(1.5),
        2.0 * PI / 3.0 - (PI / 6.0) * (1.0 - a).powi(2) * (2.0 + a),
        0.0,
    ];
    let (lh, lz) = (
        rgb(lighting.sky_horizon_radiance),
        rgb(lighting.sky_zenith_radiance),
    );
    let wall_direct = rgb(lighting.direct_radiance(WALL_ALBEDO, Vec3::X));
    WallClosedForm {
        k_a,
        b,
        tilt_rad: b[0].atan2(b[1]),
        sky: [0, 1, 2].map(|c| lh[c] * PI * k_a + (lz[c] - lh[c]) * b[1]),
        bounce: [0, 1, 2].map(|c| PI * (1.0 - k_a) * wall_direct[c]),
    }
}

/// The same integrals by a midpoint rule over (theta, phi), to check the closed forms.
#[test]
fn wall_closed_forms_match_numerical_integration() {
    let lighting = Lighting::default();
    for a in [0.0, 0.1, 0.5, 0.9, 1.5] {
        let n = 2000;
        let (dt, dp) = (0.5 * PI / n as f64, 2.0 * PI / n as f64);
        let (mut k, mut b) = (0.0, [0.0f64; 3]);
        for i in 0..n {
            let theta = (i as f64 + 0.5) * dt;
            let (s, c) = theta.sin_cos();
            for j in 0..n {
                let phi = (j as f64 + 0.5) * dp;
                let w = [s * phi.cos(), c, s * phi.sin()];
                if w[0] > -a {
                    let measure = c * s * dt * dp;
                    k += measure / PI;
                    (0..3).for_each(|m| b[m] += w[m] * measure);
                }
            }
        }
        let f = wall_closed_form(a, &lighting);
        // Midpoint error on an indicator integrand is O(1/n) at the boundary: 1e-3 at n = 2000.
        assert!((k - f.k_a).abs() < 1e-3, "k_A({a}): {k} vs {}", f.k_a);
        for (m, (numeric, closed)) in b.iter().zip(f.b).enumerate() {
            assert!(
                (numeric - closed).abs() < 1e-3,
                "B[{m}]({a}): {numeric} vs {closed}"
            );
        }
    }
}

/// A one-pixel camera straight above the origin looking down: its centre ray hits the origin.
fn camera_above_origin(height: f32) -> Camera {
    Camera::look_at(
        Vec3::Y * height,
        Vec3::ZERO,
        Vec3::NEG_Z,
        perspective(10.0, 0.01 * height, 1e3 * height),
    )
}

#[test]
fn floor_beside_a_wall_matches_the_closed_forms() {
    let radius = 1.0;
    let rays = 1 << 16;
    let n = rays as f64;
    let lighting = Lighting::default();
    for a in [0.1f32, 0.3, 0.6, 0.9, 1.5] {
        let d = a * radius;
        let mesh = floor_beside_wall(d, radius);
        let camera = camera_above_origin(0.5 * d);
        let img = directional(&mesh, &camera, 1, 1, &settings(radius, rays));
        let f = wall_closed_form(a as f64, &lighting);
        assert!(!img.sky()[0]);
        assert_eq!(img.unresolved_bounce_rays, 0);
        assert!((img.normal[0] - Vec3::Y).length() < 1e-6);
        assert_eq!(img.albedo[0], FLOOR_ALBEDO);

        let (k, k_se) = (img.ao.ao[0] as f64, img.ao.stderr[0] as f64);
        assert!(
            (k - f.k_a).abs() <= 4.0 * k_se + 1e-9,
            "a = {a}: k_A {k} vs {}",
            f.k_a
        );

        // The bent normal: its tilt in the plane perpendicular to the wall, and its component
        // along the wall, each within 4 of the root-mean-square angular error (which bounds
        // the standard error of either component of the angle).
        let b = img.bent_normal[0].as_dvec3();
        let se = img.bent_normal_stderr_rad[0] as f64;
        let tilt = b.x.atan2(b.y);
        assert!(
            (tilt - f.tilt_rad).abs() <= 4.0 * se,
            "a = {a}: tilt {:.4} deg vs {:.4} deg (stderr {:.4} deg)",
            tilt.to_degrees(),
            f.tilt_rad.to_degrees(),
            se.to_degrees()
        );
        assert!(b.z.abs() <= 4.0 * se, "a = {a}: along the wall {}", b.z);
        // The variance across b is at most k (|w| = 1), and |mean v w| = |B| / pi.
        let mean_length = (f.b[0].powi(2) + f.b[1].powi(2)).sqrt() / PI;
        assert!(
            se <= 1.01 * (f.k_a / n).sqrt() / mean_length,
            "a = {a}: stderr {se}"
        );

        // E_sky and E_bounce per channel. A per-ray sample lies in [0, pi max L], so its
        // standard deviation is at most pi max L / 2.
        let (sky, sky_se) = (rgb(img.sky_irradiance[0]), rgb(img.sky_irradiance_stderr[0]));
        let (bounce, bounce_se) = (
            rgb(img.bounce_irradiance[0]),
            rgb(img.bounce_irradiance_stderr[0]),
        );
        let lz = rgb(lighting.sky_zenith_radiance);
        let wall_direct = rgb(lighting.direct_radiance(WALL_ALBEDO, Vec3::X));
        for c in 0..3 {
            assert!(
                (sky[c] - f.sky[c]).abs() <= 4.0 * sky_se[c] + 1e-6,
                "a = {a}, channel {c}: E_sky {} vs {}",
                sky[c],
                f.sky[c]
            );
            assert!(sky_se[c] <= PI * lz[c] / 2.0 / n.sqrt());
            assert!(
                (bounce[c] - f.bounce[c]).abs() <= 4.0 * bounce_se[c] + 1e-6,
                "a = {a}, channel {c}: E_bounce {} vs {}",
                bounce[c],
                f.bounce[c]
            );
            assert!(bounce_se[c] <= PI * wall_direct[c] / 2.0 / n.sqrt() + 1e-9);
        }
        // L_ssdo = rho / pi (E_sky + E_bounce) of the estimates themselves.
        let expected =
            FLOOR_ALBEDO / std::f32::consts::PI * (img.sky_irradiance[0] + img.bounce_irradiance[0]);
        assert!((img.ssdo[0] - expected).abs().max_element() < 1e-5);
    }
}

// ---------------------------------------------------------------------------------------------
// A single plane

/// On an open plane k_A = 1 exactly and the bent normal is the normal. For the angle to stay
/// under 0.5 degrees everywhere: with independent rays the error across n is Gaussian with
/// a per-axis standard deviation of sqrt(1/4 / N) / (2/3) = 0.75 / sqrt(N) radians (variance
/// of each tangent component 1/4, mean cosine 2/3), so the angle is Rayleigh distributed and
/// exceeds t with probability exp(-t^2 / (2 sigma^2)). Below 1e-4 for all of up to 24 pixels
/// needs sigma <= 0.5 deg / 4.9, so N >= 1.9e5: N = 2^18. (The stratified rays do far better;
/// the bound holds without relying on that.)
#[test]
fn an_open_plane_has_the_normal_as_bent_normal_and_the_analytic_sky() {
    let scene = builtin("plane").expect("built-in");
    let mesh = scene.scene.flatten();
    let rays = 1 << 18;
    let lighting = Lighting::default();
    let img = directional(&mesh, &scene.camera, 6, 4, &settings(scene.radius, rays));
    let surfaces: Vec<usize> = (0..24).filter(|&i| !img.sky()[i]).collect();
    assert!(surfaces.len() >= 8, "{} pixels see the plane", surfaces.len());
    let open_sky = lighting.open_sky_irradiance(Vec3::Y);
    for &i in &surfaces {
        assert_eq!(img.ao.ao[i], 1.0);
        assert!((img.normal[i] - Vec3::Y).length() < 1e-6);
        let angle = img.bent_normal[i].angle_between(Vec3::Y).to_degrees();
        assert!(angle < 0.5, "pixel {i}: {angle} deg");
        assert!(
            angle.to_radians() <= 4.0 * img.bent_normal_stderr_rad[i],
            "pixel {i}"
        );
        assert_eq!(img.bounce_irradiance[i], Vec3::ZERO);
        assert_eq!(img.bounce_irradiance_stderr[i], Vec3::ZERO);
        // L_ssdo = rho / pi E_open(+Y), within its standard error; the baseline is that
        // exactly (k_A = 1), up to f32 rounding.
        let rho = img.albedo[i];
        let analytic = rgb(rho / std::f32::consts::PI * open_sky);
        let (ssdo, se) = (rgb(img.ssdo[i]), rgb(img.ssdo_stderr[i]));
        let baseline = rgb(img.baseline[i]);
        for c in 0..3 {
            assert!(
                (ssdo[c] - analytic[c]).abs() <= 4.0 * se[c] + 1e-6,
                "pixel {i}, channel {c}: {} vs {}",
                ssdo[c],
                analytic[c]
            );
            assert!((baseline[c] - analytic[c]).abs() <= 1e-6 * analytic[c]);
        }
        // Sunlit from 27 degrees off the zenith.
        let direct = lighting.direct_radiance(rho, Vec3::Y);
        assert!((img.direct[i] - direct).abs().max_element() < 1e-6);
    }
}

// ---------------------------------------------------------------------------------------------
// Every output well formed, determinism, k_A shared

#[test]
fn outputs_are_finite_unit_non_negative_and_zero_on_sky() {
    let scene = builtin("spheres").expect("built-in");
    let mesh = scene.scene.flatten();
    let img = directional(&mesh, &scene.camera, 16, 12, &settings(scene.radius, 64));
    let sky = img.sky().iter().filter(|&&s| s).count();
    assert!(
        sky > 0 && sky < 16 * 12,
        "{sky} sky pixels: the view should show both"
    );
    assert_eq!(img.unresolved_bounce_rays, 0);
    let radiometric = [
        &img.albedo,
        &img.sky_irradiance,
        &img.sky_irradiance_stderr,
        &img.bounce_irradiance,
        &img.bounce_irradiance_stderr,
        &img.ssdo,
        &img.ssdo_stderr,
        &img.baseline,
        &img.direct,
    ];
    for i in 0..16 * 12 {
        for v in radiometric {
            assert!(
                v[i].is_finite() && v[i].min_element() >= 0.0,
                "pixel {i}: {}",
                v[i]
            );
        }
        let se = img.bent_normal_stderr_rad[i];
        assert!(se.is_finite() && se >= 0.0);
        if img.sky()[i] {
            for v in radiometric.iter().chain([&&img.normal, &&img.bent_normal]) {
                assert_eq!(v[i], Vec3::ZERO, "sky pixel {i}");
            }
            assert_eq!(se, 0.0);
            assert_eq!(img.ao.ao[i], 1.0, "sky keeps the k_A convention");
        } else {
            assert!((img.bent_normal[i].length() - 1.0).abs() < 1e-5);
            assert!((img.normal[i].length() - 1.0).abs() < 1e-5);
            // The bent normal lies in the normal's hemisphere (a mean of such directions).
            assert!(img.bent_normal[i].dot(img.normal[i]) > 0.0);
        }
    }
    assert!(img.mean_bent_normal_stderr_deg > 0.0 && img.mean_ssdo_stderr > 0.0);
    // View space: a rotation of the same vectors, and back.
    let view = img.bent_normals_view(&scene.camera);
    let back = view_to_world_directions(&view, &scene.camera);
    for ((v, b), w) in view.iter().zip(&back).zip(&img.bent_normal) {
        assert!((v.length() - w.length()).abs() < 1e-5 && (*b - *w).length() < 1e-5);
    }
}

#[test]
fn the_reference_is_deterministic_and_its_k_a_is_the_k_a_reference() {
    let scene = builtin("cornell").expect("built-in");
    let mesh = scene.scene.flatten();
    let caster = RayCaster::new(&mesh);
    let s = settings(scene.radius, 32);
    let (w, h) = (12, 10);
    let one = compute_directional_reference_with_threads(&mesh, &caster, &scene.camera, w, h, &s, 1).unwrap();
    let two = compute_directional_reference_with_threads(&mesh, &caster, &scene.camera, w, h, &s, 2).unwrap();
    let timeless = |mut img: DirectionalImage| {
        img.ao.seconds = 0.0;
        img.ao.rays_per_second = 0.0;
        img
    };
    // PartialEq on f32 would let -0.0 == 0.0 through; compare the bits of the main outputs too.
    let bits = |v: &[Vec3]| {
        v.iter()
            .flat_map(|c| c.to_array().map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&one.bent_normal), bits(&two.bent_normal));
    assert_eq!(bits(&one.ssdo), bits(&two.ssdo));
    assert_eq!(timeless(one.clone()), timeless(two));

    let ao = compute_reference(&mesh, &caster, &scene.camera, w, h, &s.ao_settings()).unwrap();
    let f32_bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(f32_bits(&one.ao.ao), f32_bits(&ao.ao));
    assert_eq!(f32_bits(&one.ao.stderr), f32_bits(&ao.stderr));
    assert_eq!(f32_bits(&one.ao.view_depth), f32_bits(&ao.view_depth));
    assert_eq!((&one.ao.sky, one.ao.rays_cast), (&ao.sky, ao.rays_cast));
    assert_eq!(one.ao.mean_stderr.to_bits(), ao.mean_stderr.to_bits());

    let other_seed = DirectionalSettings { seed: 2, ..s };
    let three = compute_directional_reference(&mesh, &caster, &scene.camera, w, h, &other_seed).unwrap();
    assert_ne!(
        bits(&one.bent_normal),
        bits(&three.bent_normal),
        "the seed must matter"
    );
}

#[test]
fn invalid_inputs_are_typed_errors() {
    let scene = builtin("cornell").expect("built-in");
    let mesh = scene.scene.flatten();
    let caster = RayCaster::new(&mesh);
    let run = |s: DirectionalSettings, m: &FlatMesh| {
        compute_directional_reference(m, &caster, &scene.camera, 2, 2, &s).err()
    };
    let ok = settings(scene.radius, 4);
    assert_eq!(run(ok, &mesh), None);
    assert_eq!(
        run(
            DirectionalSettings {
                rays_per_pixel: 0,
                ..ok
            },
            &mesh
        ),
        Some(ReferenceError::ZeroRaysPerPixel)
    );
    let mut dark_sun = ok;
    dark_sun.lighting.sun_irradiance = Vec3::new(1.0, -1.0, 1.0);
    assert_eq!(
        run(dark_sun, &mesh),
        Some(ReferenceError::InvalidLighting {
            field: LightingField::SunIrradiance
        })
    );
    let mut glowing = mesh.clone();
    glowing.albedo[7] = Vec3::new(0.5, 1.5, 0.5);
    assert_eq!(
        run(ok, &glowing),
        Some(ReferenceError::InvalidAlbedo { vertex: 7 })
    );
    let mut other = mesh.clone();
    other.positions[0].x += 0.25;
    assert_eq!(run(ok, &other), Some(ReferenceError::CasterMeshMismatch));
}

// ---------------------------------------------------------------------------------------------
// Cache

#[test]
fn the_cache_round_trips_and_provides_k_a_too() {
    let dir = tempfile::tempdir().expect("a scratch folder");
    let cache = ReferenceCache::new(dir.path());
    let scene = builtin("cornell").expect("built-in");
    let mesh = scene.scene.flatten();
    let caster = RayCaster::new(&mesh);
    let s = settings(scene.radius, 16);
    let key = DirectionalKey::new(&mesh, &scene.camera, 8, 6, &s);
    let compute = || compute_directional_reference(&mesh, &caster, &scene.camera, 8, 6, &s);
    let (img, outcome) = cache.get_or_compute_directional(&key, compute).unwrap();
    assert_eq!(outcome, CacheOutcome::Miss { store_error: None });
    let never = || Err::<DirectionalImage, _>("must not recompute");
    let (again, outcome) = cache.get_or_compute_directional(&key, never).unwrap();
    assert_eq!(outcome, CacheOutcome::Hit);
    assert_eq!(again, img);
    // The k_A entry of the same rays was stored too, under the k_A reference's own key.
    assert_eq!(cache.load(key.ao_key()), Ok(Some(img.ao.clone())));

    // A damaged entry is recomputed.
    let path = cache.directional_path_for(&key);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
    let (fresh, outcome) = cache.get_or_compute_directional(&key, compute).unwrap();
    assert_eq!(
        outcome,
        CacheOutcome::Recomputed {
            reason: InvalidReason::Truncated,
            store_error: None
        }
    );
    assert_eq!(fresh.ssdo, img.ssdo);
}

#[test]
fn keys_differ_when_albedo_or_lighting_change_and_k_a_keys_do_not() {
    let scene = builtin("cornell").expect("built-in");
    let mesh = scene.scene.flatten();
    let s = settings(scene.radius, 16);
    let base = DirectionalKey::new(&mesh, &scene.camera, 8, 6, &s);
    let mut recoloured = mesh.clone();
    recoloured.albedo[0].x *= 0.5;
    let mut sunset = s;
    sunset.lighting.sun_direction = Vec3::new(1.0, 0.1, 0.0);
    let mut hazy = s;
    hazy.lighting.sky_horizon_radiance *= 2.0;
    let mut moved = mesh.clone();
    moved.positions[0].y += 0.01;
    let colour_only = [
        DirectionalKey::new(&recoloured, &scene.camera, 8, 6, &s),
        DirectionalKey::new(&mesh, &scene.camera, 8, 6, &sunset),
        DirectionalKey::new(&mesh, &scene.camera, 8, 6, &hazy),
    ];
    for k in &colour_only {
        assert_ne!(k.file_name(), base.file_name());
        assert_eq!(k.ao_key(), base.ao_key(), "AO does not depend on colour");
    }
    let geometry_or_rays = [
        DirectionalKey::new(&moved, &scene.camera, 8, 6, &s),
        DirectionalKey::new(&mesh, &scene.camera, 8, 7, &s),
        DirectionalKey::new(&mesh, &scene.camera, 8, 6, &DirectionalSettings { seed: 3, ..s }),
        DirectionalKey::new(
            &mesh,
            &scene.camera,
            8,
            6,
            &DirectionalSettings { radius: 0.5, ..s },
        ),
        DirectionalKey::new(
            &mesh,
            &scene.camera,
            8,
            6,
            &DirectionalSettings {
                rays_per_pixel: 17,
                ..s
            },
        ),
    ];
    for k in &geometry_or_rays {
        assert_ne!(k.file_name(), base.file_name());
        assert_ne!(k.ao_key(), base.ao_key());
    }
    // The k_A key is the k_A reference's own, so its existing cache entries are found.
    assert_eq!(
        base.ao_key(),
        &layered_ao::reference::CacheKey::new(&mesh, &scene.camera, 8, 6, &s.ao_settings())
    );
}

// ---------------------------------------------------------------------------------------------
// Colour bleeding in the Cornell box

/// Red share of `E_bounce` summed over the white surfaces (floor, back wall, ceiling, blocks)
/// within `reach` of the plane x = `wall_x`.
fn bounce_share_near(
    img: &DirectionalImage,
    camera: &Camera,
    wall_x: f32,
    reach: f32,
    channel: usize,
) -> f64 {
    let (w, h) = (img.width(), img.height());
    let (mut part, mut total) = (0.0f64, 0.0f64);
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let albedo = img.albedo[i];
            // The side walls are saturated (one channel above twice another); the rest is white.
            if img.sky()[i] || albedo.max_element() > 2.0 * albedo.min_element() {
                continue;
            }
            let ray = camera.primary_ray_world(x, y, w, h);
            let depth_per_t = -camera.primary_ray_view(x, y, w, h).dir.z;
            let p = ray.origin + ray.dir * (img.ao.view_depth[i] / depth_per_t);
            if (p.x - wall_x).abs() < reach {
                let e = img.bounce_irradiance[i].as_dvec3();
                part += e[channel];
                total += e.element_sum();
            }
        }
    }
    assert!(total > 0.0, "surfaces near x = {wall_x} receive bounced light");
    part / total
}

/// The default sun (from +X) lights the red wall (x = -2, facing +X) and leaves the green
/// one in shadow; a sun mirrored to come from -X does the opposite. The white surfaces next
/// to the lit coloured wall must then get bounced light of that wall's colour: the share of
/// sunlit white (the floor's bounce) is (0.37, 0.34, 0.29) in red, green, blue, the red
/// wall's (0.86, 0.08, 0.06), the green wall's (0.22, 0.66, 0.12), so a mix leans clearly
/// to the lit wall's channel (by more than 0.05, which N = 128 rays resolve: the shares are
/// sums over hundreds of pixels).
#[test]
fn cornell_bounce_bleeds_the_lit_wall_colour() {
    let scene = builtin("cornell").expect("built-in");
    let mesh = scene.scene.flatten();
    let caster = RayCaster::new(&mesh);
    let (w, h) = (32, 32);
    let reach = scene.radius;
    let s = settings(scene.radius, 128);
    let img = compute_directional_reference(&mesh, &caster, &scene.camera, w, h, &s).unwrap();
    assert_eq!(img.unresolved_bounce_rays, 0);
    let bounce_pixels = img
        .bounce_irradiance
        .iter()
        .filter(|e| e.max_element() > 0.0)
        .count();
    // Everything within R = 0.75 of a lit surface: the creases, the blocks and the floor
    // around them, a third of the frame (the wide middle of the back wall sees nothing).
    assert!(
        bounce_pixels > (w * h / 4) as usize,
        "{bounce_pixels} pixels get bounced light"
    );
    let red_left = bounce_share_near(&img, &scene.camera, -2.0, reach, 0);
    let red_right = bounce_share_near(&img, &scene.camera, 2.0, reach, 0);
    assert!(
        red_left > red_right + 0.05,
        "red share {red_left} by the red wall, {red_right} by the green"
    );

    let mut mirrored = s;
    let l = s.lighting.sun_direction;
    mirrored.lighting.sun_direction = Vec3::new(-l.x, l.y, l.z);
    let img = compute_directional_reference(&mesh, &caster, &scene.camera, w, h, &mirrored).unwrap();
    let green_left = bounce_share_near(&img, &scene.camera, -2.0, reach, 1);
    let green_right = bounce_share_near(&img, &scene.camera, 2.0, reach, 1);
    assert!(
        green_right > green_left + 0.05,
        "green share {green_right} by the green wall, {green_left} by the red"
    );
    // Directional occlusion sees what AO alone cannot: the two differ.
    let m = ssdo_metrics(&img.ssdo, &img.baseline, &img).unwrap();
    assert_eq!(m.rmse, 0.0);
    assert!(m.rmse_baseline > 0.0 && m.psnr_baseline.is_finite());
}

// ---------------------------------------------------------------------------------------------
// Metrics

/// A 4 x 2 reference built by hand: pixel 0 sky, pixel 1 almost fully occluded (k_A 0.01,
/// below the bent normals' 0.02),
/// the rest open with bent normal +Y and radiance 0.5 in every channel (pixel 7 peaks at 2).
fn metrics_reference() -> DirectionalImage {
    let scene = builtin("plane").expect("built-in");
    let mesh = scene.scene.flatten();
    let mut img = directional(&mesh, &scene.camera, 4, 2, &settings(1.0, 1));
    for i in 0..8 {
        let sky = i == 0;
        img.ao.sky[i] = sky;
        img.ao.ao[i] = if sky {
            1.0
        } else if i == 1 {
            0.01
        } else {
            0.5
        };
        img.bent_normal[i] = if sky { Vec3::ZERO } else { Vec3::Y };
        img.normal[i] = if sky { Vec3::ZERO } else { Vec3::Y };
        img.albedo[i] = if sky { Vec3::ZERO } else { Vec3::splat(0.5) };
        img.ssdo[i] = if sky { Vec3::ZERO } else { Vec3::splat(0.5) };
    }
    img.ssdo[7] = Vec3::new(0.5, 2.0, 0.5);
    img
}

#[test]
fn bent_normal_metrics_are_angles_in_degrees_over_the_compared_pixels() {
    let r = metrics_reference();
    let tilt = |deg: f32| {
        let t = deg.to_radians();
        Vec3::new(t.sin(), t.cos(), 0.0) * 3.0 // length must not matter
    };
    // Pixels 2..8 compared (6): angles 0, 1, 2, 3, 4, 10 degrees; pixel 1 (k_A < 0.02) is
    // skipped even though its estimate is far off, pixel 0 is sky.
    let mut est = vec![
        Vec3::ZERO,
        Vec3::NEG_Y,
        Vec3::ZERO,
        Vec3::ZERO,
        Vec3::ZERO,
        Vec3::ZERO,
        Vec3::ZERO,
        Vec3::ZERO,
    ];
    for (i, deg) in [(2, 0.0), (3, 1.0), (4, 2.0), (5, 3.0), (6, 4.0), (7, 10.0)] {
        est[i] = tilt(deg);
    }
    let m = bent_normal_metrics(&est, &r).unwrap();
    assert_eq!(m.pixels, 6);
    assert!((m.mean_deg - 20.0 / 6.0).abs() < 1e-4, "{}", m.mean_deg);
    // Nearest rank: the ceil(0.95 * 6) = 6th smallest.
    assert!((m.p95_deg - 10.0).abs() < 1e-4, "{}", m.p95_deg);
    let exact = bent_normal_metrics(&r.bent_normal, &r).unwrap();
    assert_eq!((exact.mean_deg, exact.p95_deg), (0.0, 0.0));

    est[3] = Vec3::ZERO;
    assert_eq!(
        bent_normal_metrics(&est, &r),
        Err(MetricsError::ZeroDirection { pixel: 3 })
    );
    est[3] = Vec3::new(f32::NAN, 1.0, 0.0);
    assert_eq!(
        bent_normal_metrics(&est, &r),
        Err(MetricsError::NonFiniteEstimate { pixel: 3 })
    );
    assert!(matches!(
        bent_normal_metrics(&est[..5], &r),
        Err(MetricsError::EstimateSizeMismatch { .. })
    ));
}

#[test]
fn ssdo_metrics_use_the_reference_peak_and_the_non_sky_pixels() {
    let r = metrics_reference();
    // Off by 0.1 in every channel of every non-sky pixel; the sky pixel's error is ignored.
    let mut est: Vec<Vec3> = r.ssdo.iter().map(|&l| l + Vec3::splat(0.1)).collect();
    est[0] = Vec3::splat(100.0);
    let baseline: Vec<Vec3> = r.ssdo.iter().map(|&l| l * 0.5).collect();
    let m = ssdo_metrics(&est, &baseline, &r).unwrap();
    assert_eq!((m.pixels, m.peak), (7, 2.0));
    assert!((m.rmse - 0.1).abs() < 1e-6);
    assert!((m.psnr - 10.0 * (4.0 / 0.01f64).log10()).abs() < 1e-4);
    // Baseline: half of each channel, so a squared error of 0.0625 in 20 channels and of 1 in
    // pixel 7's green, over 21 channels.
    let mse = (20.0 * 0.0625 + 1.0) / 21.0;
    assert!((m.rmse_baseline - f64::sqrt(mse)).abs() < 1e-6);
    assert!((m.psnr_baseline - 10.0 * (4.0 / mse).log10()).abs() < 1e-4);
    let same = ssdo_metrics(&r.ssdo, &r.ssdo, &r).unwrap();
    assert_eq!((same.rmse, same.psnr), (0.0, f64::INFINITY));

    // The baseline from an AO image: the reference's own k_A gives the reference's baseline.
    let from_ao = ao_baseline(&r.ao.ao, &r).unwrap();
    assert_eq!(from_ao[0], Vec3::ZERO);
    let open = Lighting::default().open_sky_irradiance(Vec3::Y);
    let expected = Vec3::splat(0.5) / std::f32::consts::PI * 0.5 * open;
    assert!((from_ao[4] - expected).abs().max_element() < 1e-6);
    assert!(matches!(
        ssdo_metrics(&est[..3], &baseline, &r),
        Err(MetricsError::EstimateSizeMismatch { .. })
    ));
    est[5].y = f32::INFINITY;
    assert_eq!(
        ssdo_metrics(&est, &baseline, &r),
        Err(MetricsError::NonFiniteEstimate { pixel: 5 })
    );
}

// ---------------------------------------------------------------------------------------------
// Throughput (release only):
//   cargo test --release --test directional_reference -- --ignored --nocapture

/// The directional reference against the k_A reference on the same rays: `cornell` at its
/// own radius and at a radius of most of the room (most rays occluded, so most also ask for
/// their nearest hit), and two tuning scenes of the corpus. Interleaved, best of three: the
/// machines are shared.
#[test]
#[ignore = "throughput measurement; run in release with --ignored --nocapture"]
fn throughput_against_k_a() {
    let cornell = builtin("cornell").expect("built-in");
    let mut cases = vec![
        ("cornell", cornell.scene.flatten(), cornell.camera, cornell.radius),
        ("cornell, R = 3", cornell.scene.flatten(), cornell.camera, 3.0),
    ];
    for name in ["corridor-narrow-s2", "thin-foliage-s4"] {
        let scene = layered_ao::scene::corpus::by_name(name).expect("a corpus scene");
        cases.push((
            name,
            scene.scene.flatten(),
            scene.cameras[0].camera,
            scene.radius_world,
        ));
    }
    let (w, h, rays) = (128, 128, 256);
    for (name, mesh, camera, radius) in cases {
        let caster = RayCaster::new(&mesh);
        let s = settings(radius, rays);
        // Best of three of wall-clock and of CPU time (robust to other jobs on the machine).
        let (mut ao_s, mut dir_s) = ([f64::INFINITY; 2], [f64::INFINITY; 2]);
        let mut last = None;
        let timed = |best: &mut [f64; 2], wall: f64, cpu_before: Option<f64>| {
            best[0] = best[0].min(wall);
            if let (Some(before), Some(after)) = (cpu_before, process_cpu_seconds()) {
                best[1] = best[1].min(after - before);
            }
        };
        for _ in 0..3 {
            let cpu = process_cpu_seconds();
            let ao = compute_reference(&mesh, &caster, &camera, w, h, &s.ao_settings()).unwrap();
            timed(&mut ao_s, ao.seconds, cpu);
            let cpu = process_cpu_seconds();
            let d = compute_directional_reference(&mesh, &caster, &camera, w, h, &s).unwrap();
            timed(&mut dir_s, d.ao.seconds, cpu);
            last = Some(d);
        }
        let d = last.expect("three runs");
        let occluded = 1.0
            - d.ao
                .ao
                .iter()
                .zip(&d.ao.sky)
                .filter(|(_, &s)| !s)
                .map(|(&k, _)| k as f64)
                .sum::<f64>()
                / d.ao.sky.iter().filter(|&&s| !s).count().max(1) as f64;
        let m = |seconds: f64| d.ao.rays_cast as f64 / seconds / 1e6;
        println!(
            "{name}, {w}x{h} x {rays} rays, {:.0}% of them occluded: wall clock on {} threads k_A {:.2} M rays/s, \
             directional {:.2} M rays/s ({:.2}x the time); per CPU second k_A {:.2} M rays, directional \
             {:.2} M rays ({:.2}x)",
            100.0 * occluded,
            rayon::current_num_threads(),
            m(ao_s[0]),
            m(dir_s[0]),
            dir_s[0] / ao_s[0],
            m(ao_s[1]),
            m(dir_s[1]),
            dir_s[1] / ao_s[1],
        );
    }
}

/// CPU time of every thread of this process so far, seconds (Linux: the run time each task's
/// `schedstat` reports, in nanoseconds); `None` where that cannot be read.
fn process_cpu_seconds() -> Option<f64> {
    let mut nanos = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        nanos += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(nanos as f64 * 1e-9)
}
