//! A floor point beside an infinite wall: k_A, the bent normal's tilt, E_sky and E_bounce
//! against closed forms.

use super::*;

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
