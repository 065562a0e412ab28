//! The CPU ray caster, the ray-traced ground truth and the error metrics, checked against
//! analytic values.
//!
//! Tolerances: a reference value is a fraction of N rays, so it is compared with the analytic
//! value within 4 of its binomial standard errors sqrt(k (1 - k) / N) (false-failure rate
//! below 1e-4 per check for independent samples; our stratified samples scatter far less).
//! Where the analytic value is exactly 0 or 1 the estimate must be exact.
#![cfg(feature = "reference")]

use glam::{Mat3, Vec3};
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{
    compute_reference, compute_reference_with_threads, error_metrics, noise_floor_warning, pixel_ao_rays,
    rmse_below_noise_floor, AoVariant, MetricsError, ReferenceError, ReferenceImage, ReferenceSettings,
};
use layered_ao::scene::FlatMesh;
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------------
// Scene helpers

type Tri = [Vec3; 3];

fn mesh_of(tris: &[Tri]) -> FlatMesh {
    FlatMesh {
        positions: tris.iter().flatten().copied().collect(),
        normals: Vec::new(),
        indices: (0..3 * tris.len() as u32).collect(),
        albedo: Vec::new(),
    }
}

/// Two triangles a-b-c, a-c-d.
fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> [Tri; 2] {
    [[a, b, c], [a, c, d]]
}

/// The 12 triangles of an axis-aligned box, wound outwards.
fn box_tris(min: Vec3, max: Vec3) -> Vec<Tri> {
    let p = |x: usize, y: usize, z: usize| Vec3::new([min.x, max.x][x], [min.y, max.y][y], [min.z, max.z][z]);
    [
        quad(p(0, 0, 0), p(0, 1, 0), p(1, 1, 0), p(1, 0, 0)), // -z
        quad(p(0, 0, 1), p(1, 0, 1), p(1, 1, 1), p(0, 1, 1)), // +z
        quad(p(0, 0, 0), p(1, 0, 0), p(1, 0, 1), p(0, 0, 1)), // -y
        quad(p(0, 1, 0), p(0, 1, 1), p(1, 1, 1), p(1, 1, 0)), // +y
        quad(p(0, 0, 0), p(0, 0, 1), p(0, 1, 1), p(0, 1, 0)), // -x
        quad(p(1, 0, 0), p(1, 1, 0), p(1, 1, 1), p(1, 0, 1)), // +x
    ]
    .concat()
}

fn perspective(fov_deg: f32, near: f32, far: f32) -> Projection {
    Projection::Perspective {
        fov_y_rad: fov_deg.to_radians(),
        near,
        far,
        depth: DepthMode::Reversed,
    }
}

fn transformed(tris: &[Tri], scale: f32, shift: Vec3) -> Vec<Tri> {
    tris.iter().map(|t| t.map(|p| p * scale + shift)).collect()
}

fn settings(radius: f32, rays: u32, variant: AoVariant) -> ReferenceSettings {
    ReferenceSettings {
        radius,
        rays_per_pixel: rays,
        seed: 1,
        variant,
    }
}

fn reference(mesh: &FlatMesh, camera: &Camera, w: u32, h: u32, s: &ReferenceSettings) -> ReferenceImage {
    let caster = RayCaster::new(mesh);
    compute_reference(mesh, &caster, camera, w, h, s).expect("valid settings")
}

// ---------------------------------------------------------------------------------------------
// Analytic values

/// A point on a floor (normal +z) at distance d from an infinite vertical wall x = d, radius
/// R, a = d / R. Direction w = (sinθ cosφ, sinθ sinφ, cosθ) reaches the wall plane at
/// t = d / (sinθ cosφ), so it is blocked iff sinθ cosφ >= a.
///
/// k_A: the cosine-weighted measure cosθ dω / π is the uniform measure on the unit disk
/// (x, y) = (sinθ cosφ, sinθ sinφ) with density 1/π (Malley), so the blocked fraction is the
/// area of the disk segment x >= a over π: k_A = 1 - (acos a - a sqrt(1 - a²)) / π.
fn wall_k_a(a: f64) -> f64 {
    if a >= 1.0 {
        return 1.0;
    }
    1.0 - (a.acos() - a * (1.0 - a * a).sqrt()) / PI
}

/// k_U: the directions with x >= a form a spherical cap of area 2π(1 - a) around +x; the
/// floor plane z = 0 halves it, so the upper hemisphere loses π(1 - a) of its 2π:
/// k_U = 1 - (1 - a) / 2 = (1 + a) / 2.
fn wall_k_u(a: f64) -> f64 {
    if a >= 1.0 {
        return 1.0;
    }
    (1.0 + a) / 2.0
}

/// The same two integrals by a 2000 x 2000 midpoint rule over (θ, φ), to check the closed forms.
fn wall_quadrature(a: f64) -> (f64, f64) {
    let n = 2000;
    let (dt, dp) = (0.5 * PI / n as f64, 2.0 * PI / n as f64);
    let (mut blocked_a, mut blocked_u) = (0.0, 0.0);
    for i in 0..n {
        let theta = (i as f64 + 0.5) * dt;
        let (s, c) = theta.sin_cos();
        for j in 0..n {
            let phi = (j as f64 + 0.5) * dp;
            if s * phi.cos() >= a {
                blocked_a += c * s * dt * dp;
                blocked_u += s * dt * dp;
            }
        }
    }
    (1.0 - blocked_a / PI, 1.0 - blocked_u / (2.0 * PI))
}

#[test]
fn wall_closed_forms_match_numerical_integration() {
    for a in [0.0, 0.1, 0.5, 0.9, 1.5] {
        let (qa, qu) = wall_quadrature(a);
        // Midpoint error on an indicator integrand is O(1/n) at the boundary: 1e-3 at n = 2000.
        assert!(
            (qa - wall_k_a(a)).abs() < 1e-3,
            "k_A({a}): {qa} vs {}",
            wall_k_a(a)
        );
        assert!(
            (qu - wall_k_u(a)).abs() < 1e-3,
            "k_U({a}): {qu} vs {}",
            wall_k_u(a)
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Ground truth against analytic values

/// A single-pixel camera straight above `target`, looking down: the pixel's centre ray is the
/// view axis, so it hits `target` exactly.
fn camera_above(target: Vec3, height: f32) -> Camera {
    Camera::look_at(
        target + Vec3::Z * height,
        target,
        Vec3::Y,
        perspective(10.0, 0.01 * height, 1e3 * height),
    )
}

#[test]
fn floor_point_next_to_a_wall_matches_the_analytic_value() {
    let radius = 1.0;
    // Half-extent 50 R: every occluding hit lies within R of the point, so this is infinite.
    let l = 50.0;
    for a in [0.1f32, 0.5, 0.9, 1.5] {
        let d = a * radius;
        let mut tris = quad(
            Vec3::new(-l, -l, 0.0),
            Vec3::new(d, -l, 0.0),
            Vec3::new(d, l, 0.0),
            Vec3::new(-l, l, 0.0),
        )
        .to_vec();
        tris.extend(quad(
            Vec3::new(d, -l, 0.0),
            Vec3::new(d, l, 0.0),
            Vec3::new(d, l, l),
            Vec3::new(d, -l, l),
        ));
        let mesh = mesh_of(&tris);
        let camera = camera_above(Vec3::ZERO, 0.5 * d);
        for (variant, expected) in [
            (AoVariant::CosineWeighted, wall_k_a(a as f64)),
            (AoVariant::Uniform, wall_k_u(a as f64)),
        ] {
            let img = reference(&mesh, &camera, 1, 1, &settings(radius, 1 << 16, variant));
            assert!(!img.sky[0]);
            assert!((img.view_depth[0] - 0.5 * d).abs() < 1e-5 * d);
            let (k, se) = (img.ao[0] as f64, img.stderr[0] as f64);
            assert!(
                (k - expected).abs() <= 4.0 * se,
                "{variant:?} a = {a}: {k} vs {expected} (stderr {se})"
            );
        }
    }
}

#[test]
fn unoccluded_plane_is_exactly_one_at_every_scale() {
    let tilt = Mat3::from_rotation_x(0.4);
    let plane: Vec<Tri> = quad(
        Vec3::new(-10.0, -10.0, 0.0),
        Vec3::new(10.0, -10.0, 0.0),
        Vec3::new(10.0, 10.0, 0.0),
        Vec3::new(-10.0, 10.0, 0.0),
    )
    .iter()
    .map(|t| t.map(|p| tilt * p))
    .collect();
    for (scale, shift) in [(1.0, 0.0), (1e-3, 0.0), (1e3, 0.0), (1e7, 0.0), (1.0, 1e5)] {
        let shift = Vec3::splat(shift);
        let mesh = mesh_of(&transformed(&plane, scale, shift));
        let eye = tilt * Vec3::new(0.0, -8.0, 3.0) * scale + shift;
        let camera = Camera::look_at(
            eye,
            shift,
            tilt * Vec3::Z,
            perspective(90.0, 1e-3 * scale, 1e3 * scale),
        );
        let img = reference(
            &mesh,
            &camera,
            16,
            16,
            &settings(5.0 * scale, 256, AoVariant::CosineWeighted),
        );
        let surfaces = img.sky.iter().filter(|&&s| !s).count();
        assert!(
            surfaces > 100,
            "scale {scale}: only {surfaces} pixels see the plane"
        );
        assert!(
            img.sky.iter().any(|&s| s),
            "the view should include the horizon's sky"
        );
        assert!(
            img.ao.iter().all(|&k| k == 1.0),
            "scale {scale}, shift {shift}: {:?}",
            img.ao
        );
        assert_eq!(img.mean_stderr, 0.0);
        assert_eq!(img.rays_cast, 256 + 256 * surfaces as u64);
    }
}

#[test]
fn a_point_inside_a_closed_box_is_fully_occluded() {
    let unit = box_tris(Vec3::splat(-0.5), Vec3::splat(0.5));
    // The box's diagonal is sqrt(3) < R = 2: every ray hits a wall within R.
    for (scale, shift) in [(1.0, 0.0), (1e-3, 0.0), (1e3, 0.0), (1e7, 0.0), (1.0, 1e5)] {
        let shift = Vec3::new(shift, -shift, 0.5 * shift);
        let mesh = mesh_of(&transformed(&unit, scale, shift));
        let camera = Camera::look_at(
            Vec3::new(0.1, 0.2, 0.3) * scale + shift,
            Vec3::new(-0.2, 0.0, -0.5) * scale + shift,
            Vec3::Y,
            perspective(100.0, 1e-3 * scale, 10.0 * scale),
        );
        let img = reference(
            &mesh,
            &camera,
            8,
            8,
            &settings(2.0 * scale, 256, AoVariant::CosineWeighted),
        );
        assert!(img.sky.iter().all(|&s| !s), "scale {scale}: a ray left the box");
        assert!(img.ao.iter().all(|&k| k == 0.0), "scale {scale}: {:?}", img.ao);
    }
}

/// A box on a floor, seen from above at an angle.
fn box_on_floor() -> (Vec<Tri>, Vec3, Vec3) {
    let mut tris = quad(
        Vec3::new(-3.0, -3.0, 0.0),
        Vec3::new(3.0, -3.0, 0.0),
        Vec3::new(3.0, 3.0, 0.0),
        Vec3::new(-3.0, 3.0, 0.0),
    )
    .to_vec();
    tris.extend(box_tris(Vec3::new(-0.5, -0.5, 0.0), Vec3::new(0.5, 0.5, 1.0)));
    (tris, Vec3::new(2.0, -2.5, 2.5), Vec3::new(0.0, 0.0, 0.3))
}

fn box_on_floor_image(scale: f32, shift: Vec3, size: u32, rays: u32) -> ReferenceImage {
    let (tris, eye, target) = box_on_floor();
    let mesh = mesh_of(&transformed(&tris, scale, shift));
    let camera = Camera::look_at(
        eye * scale + shift,
        target * scale + shift,
        Vec3::Z,
        perspective(60.0, 0.01 * scale, 100.0 * scale),
    );
    reference(
        &mesh,
        &camera,
        size,
        size,
        &settings(1.0 * scale, rays, AoVariant::CosineWeighted),
    )
}

/// Scaling the scene, the camera distance and R together must not change the image; neither
/// may a translation by 1e5, within what f32 can resolve there.
#[test]
fn the_reference_is_scale_and_translation_invariant() {
    let rays = 256;
    let base = box_on_floor_image(1.0, Vec3::ZERO, 32, rays);
    assert!(
        base.ao.iter().any(|&k| k < 0.9),
        "the box should occlude the floor near it"
    );
    // (scale, translation, allowed mean |diff| in units of the mean stderr). Pure scaling keeps
    // every coordinate's relative precision: only rays grazing an edge can flip, so the mean
    // difference must be tiny (it measures 0 here). A translation by 1e5 quantises a unit
    // scene to 2^-7 units (1% of the box), which moves hit points and ray origins by that
    // much: the images must still agree within the reference's own noise.
    for (scale, shift, mean_tolerance) in [
        (1e-3, 0.0, 0.1),
        (1e3, 0.0, 0.1),
        (1.0, 1e5, 1.0),
        (10.0, 1e5, 0.25),
    ] {
        let offset = Vec3::new(shift, 0.5 * shift, -0.25 * shift);
        let img = box_on_floor_image(scale, offset, 32, rays);
        let case = format!("scale {scale}, translation {shift}");
        assert_eq!(img.sky, base.sky, "{case}");
        let mut diff_sum = 0.0;
        for i in 0..img.ao.len() {
            let d = (img.ao[i] - base.ao[i]).abs();
            // Same seed, same sample directions. Allow 5 combined standard errors plus one ray
            // (a single flipped ray is 1/N, also where k = 0 or 1 has a zero stderr).
            let se = (img.stderr[i].powi(2) + base.stderr[i].powi(2)).sqrt();
            assert!(d <= 5.0 * se + 1.0 / rays as f32, "{case}, pixel {i}: |diff| {d}");
            diff_sum += d as f64;
            if !img.sky[i] {
                // f32 rounding of the depth chain (1e-5) plus the quantisation of coordinates of
                // magnitude |shift|: 8 ulps of it, relative to the depth.
                let depth = base.view_depth[i] * scale;
                let tolerance = 1e-5 + 8.0 * f32::EPSILON * shift / depth;
                let rel = (img.view_depth[i] / depth - 1.0).abs();
                assert!(rel <= tolerance, "{case}, pixel {i}: depth off by {rel}");
            }
        }
        let mean = diff_sum / img.ao.len() as f64;
        assert!(
            mean <= mean_tolerance * base.mean_stderr as f64,
            "{case}: mean |diff| {mean}"
        );
    }
}

#[test]
fn the_reference_is_deterministic_across_thread_counts() {
    let (tris, eye, target) = box_on_floor();
    let mesh = mesh_of(&tris);
    let caster = RayCaster::new(&mesh);
    let camera = Camera::look_at(eye, target, Vec3::Z, perspective(60.0, 0.01, 100.0));
    let s = settings(1.0, 64, AoVariant::CosineWeighted);
    let one = compute_reference_with_threads(&mesh, &caster, &camera, 24, 20, &s, 1).unwrap();
    let two = compute_reference_with_threads(&mesh, &caster, &camera, 24, 20, &s, 2).unwrap();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&one.ao), bits(&two.ao));
    assert_eq!(bits(&one.stderr), bits(&two.stderr));
    assert_eq!(bits(&one.view_depth), bits(&two.view_depth));
    assert_eq!(one.sky, two.sky);
    assert_eq!(one.mean_stderr.to_bits(), two.mean_stderr.to_bits());
    assert_eq!(one.rays_cast, two.rays_cast);
    let other_seed = ReferenceSettings { seed: 2, ..s };
    let three = compute_reference_with_threads(&mesh, &caster, &camera, 24, 20, &other_seed, 2).unwrap();
    assert_ne!(bits(&one.ao), bits(&three.ao), "the seed must matter");
}

#[test]
fn invalid_inputs_are_typed_errors() {
    let (tris, eye, target) = box_on_floor();
    let mesh = mesh_of(&tris);
    let caster = RayCaster::new(&mesh);
    let camera = Camera::look_at(eye, target, Vec3::Z, perspective(60.0, 0.01, 100.0));
    let run = |s: ReferenceSettings, m: &FlatMesh| compute_reference(m, &caster, &camera, 4, 4, &s).err();
    let ok = settings(1.0, 4, AoVariant::CosineWeighted);
    assert_eq!(
        run(
            ReferenceSettings {
                rays_per_pixel: 0,
                ..ok
            },
            &mesh
        ),
        Some(ReferenceError::ZeroRaysPerPixel)
    );
    for radius in [0.0, -1.0, f32::NAN] {
        assert!(matches!(
            run(ReferenceSettings { radius, ..ok }, &mesh),
            Some(ReferenceError::InvalidRadius { .. })
        ));
    }
    let other = mesh_of(&tris[..4]);
    assert_eq!(run(ok, &other), Some(ReferenceError::CasterMeshMismatch));
    assert_eq!(run(ok, &mesh), None);
}

#[test]
fn pixel_rays_are_the_ones_the_reference_counts() {
    let (tris, eye, target) = box_on_floor();
    let mesh = mesh_of(&tris);
    let caster = RayCaster::new(&mesh);
    let camera = Camera::look_at(eye, target, Vec3::Z, perspective(60.0, 0.01, 100.0));
    let s = settings(1.0, 128, AoVariant::CosineWeighted);
    let img = compute_reference(&mesh, &caster, &camera, 16, 16, &s).unwrap();
    for (x, y) in [(3, 12), (8, 8), (12, 14)] {
        let (surface, dirs) = pixel_ao_rays(&caster, &camera, (x, y), (16, 16), &s)
            .unwrap()
            .unwrap();
        let free = dirs
            .iter()
            .filter(|&&w| !caster.occluded(surface.origin, w, 0.0, s.radius))
            .count();
        assert_eq!(free as f32 / 128.0, img.ao[(y * 16 + x) as usize]);
        assert!(dirs.iter().all(|w| w.dot(surface.normal) > 0.0));
    }
}

// ---------------------------------------------------------------------------------------------
// Ray caster

#[test]
fn nested_boxes_give_every_analytic_layer_once() {
    let mut tris = Vec::new();
    for h in [1.0, 2.0, 3.0] {
        tris.extend(box_tris(Vec3::splat(-h), Vec3::splat(h)));
    }
    // Duplicate the middle box exactly, and once more with each face split along the other
    // diagonal: coincident surfaces must not add layers.
    let middle = box_tris(Vec3::splat(-2.0), Vec3::splat(2.0));
    tris.extend(middle.iter().copied());
    tris.extend(middle.iter().map(|t| [t[1], t[2], t[0]]));
    let caster = RayCaster::new(&mesh_of(&tris));

    let origin = Vec3::new(-10.0, 0.1, 0.2);
    // Along +x the walls are at x = -3, -2, -1, 1, 2, 3. Obliquely, t scales by 1 / cos.
    for dir in [Vec3::X, Vec3::new(1.0, 0.02, -0.015).normalize()] {
        let hits = caster.hits_along(origin, dir, f32::INFINITY, 16);
        let expected: Vec<f32> = [7.0, 8.0, 9.0, 11.0, 12.0, 13.0]
            .iter()
            .map(|t| t / dir.x)
            .collect();
        assert_eq!(hits.len(), 6, "{hits:?}");
        for (h, e) in hits.iter().zip(&expected) {
            assert!((h.t - e).abs() < 1e-5 * e, "{} vs {e}", h.t);
        }
        // Entering faces (outward winding) are front-facing, leaving faces back-facing.
        let facing: Vec<bool> = hits.iter().map(|h| h.front_facing).collect();
        assert_eq!(facing, [true, true, true, false, false, false]);
        assert!(hits.iter().all(|h| h.geometric_normal.abs().x > 0.999));
        let nearest = caster.nearest(origin, dir, f32::INFINITY).unwrap();
        assert!((nearest.t - expected[0]).abs() < 1e-5 * expected[0]);
        assert_eq!(caster.hits_along(origin, dir, f32::INFINITY, 2).len(), 2);
        assert_eq!(
            caster.hits_along(origin, dir, 10.0 / dir.x, 16).len(),
            3,
            "t_max cuts"
        );
        assert!(caster.occluded(origin, dir, 0.0, 7.5 / dir.x));
        assert!(!caster.occluded(origin, dir, 0.0, 6.5 / dir.x));
        assert!(
            !caster.occluded(origin, dir, 9.5 / dir.x, 10.5 / dir.x),
            "t_min skips"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Metrics

/// A 10 x 10 reference at depth 1 with the left two columns sky; AO values are multiples of
/// 1/64, so adding 1/8 is exact in f32 and errors are exact.
fn metrics_reference() -> ReferenceImage {
    let (w, h) = (10u32, 10u32);
    let n = (w * h) as usize;
    let sky: Vec<bool> = (0..n).map(|i| i % 10 < 2).collect();
    ReferenceImage {
        width: w,
        height: h,
        ao: (0..n)
            .map(|i| if sky[i] { 1.0 } else { (i % 32) as f32 / 64.0 })
            .collect(),
        view_depth: (0..n).map(|i| if sky[i] { f32::INFINITY } else { 1.0 }).collect(),
        stderr: vec![0.0; n],
        sky,
        mean_stderr: 0.0,
        rays_cast: 0,
        seconds: 0.0,
        rays_per_second: 0.0,
    }
}

#[test]
fn constant_error_gives_exact_statistics() {
    let r = metrics_reference();
    for c in [0.125f32, -0.125] {
        let ao: Vec<f32> =
            r.ao.iter()
                .zip(&r.sky)
                .map(|(&k, &s)| if s { 0.0 } else { k + c })
                .collect();
        let m = error_metrics(&ao, &r).unwrap();
        let c = c as f64;
        assert_eq!(m.pixels, 80);
        assert_eq!((m.rmse, m.mae, m.bias, m.p95), (c.abs(), c.abs(), c, c.abs()));
        assert!((m.psnr - 10.0 * (1.0 / (c * c)).log10()).abs() < 1e-12);
        // The sky/non-sky boundary is at columns 1|2: the band is columns 2..=4 (Chebyshev 2
        // from column 2), 3 columns x 10 rows.
        assert_eq!(m.edge_pixels, 30);
        assert_eq!(m.edge_rmse, Some(c.abs()));
    }
}

#[test]
fn a_single_wrong_pixel_and_the_edge_band() {
    let mut r = metrics_reference();
    let mut ao = r.ao.clone();
    ao[55] += 0.5;
    let m = error_metrics(&ao, &r).unwrap();
    assert!((m.rmse - 0.5 / 80f64.sqrt()).abs() < 1e-12);
    assert!((m.mae - 0.5 / 80.0).abs() < 1e-12 && (m.bias - 0.5 / 80.0).abs() < 1e-12);
    // 1 of 80 errors is non-zero: the 76th smallest (ceil(0.95 * 80)) is 0.
    assert_eq!(m.p95, 0.0);
    assert_eq!(m.psnr, 10.0 * (80.0 / 0.25f64).log10());
    // Pixel 55 (column 5) lies outside the sky band; with a depth step between columns 6
    // and 7 (+10%) it is inside the band of columns 4..=9.
    for i in 0..r.ao.len() {
        if !r.sky[i] && i % 10 >= 7 {
            r.view_depth[i] = 1.1;
        }
    }
    let m = error_metrics(&ao, &r).unwrap();
    assert_eq!(
        m.edge_pixels, 80,
        "every non-sky column is within 2 px of an edge"
    );
    assert!((m.edge_rmse.unwrap() - 0.5 / 80f64.sqrt()).abs() < 1e-12);
    // A 4% step is not a discontinuity.
    r.view_depth
        .iter_mut()
        .filter(|d| **d == 1.1)
        .for_each(|d| *d = 1.04);
    assert_eq!(error_metrics(&ao, &r).unwrap().edge_pixels, 30);
}

#[test]
fn metric_errors_are_typed() {
    let mut r = metrics_reference();
    let ao = r.ao.clone();
    assert!(matches!(
        error_metrics(&ao[..50], &r),
        Err(MetricsError::SizeMismatch { .. })
    ));
    let mut nan = ao.clone();
    nan[5] = f32::NAN;
    assert_eq!(
        error_metrics(&nan, &r),
        Err(MetricsError::NonFiniteAo { pixel: 5 })
    );
    let m = error_metrics(&ao, &r).unwrap();
    assert_eq!(
        (m.rmse, m.psnr, m.edge_rmse.is_some()),
        (0.0, f64::INFINITY, true)
    );
    r.sky.iter_mut().for_each(|s| *s = true);
    assert_eq!(error_metrics(&ao, &r), Err(MetricsError::NoComparablePixels));
    assert!(rmse_below_noise_floor(0.01, 0.006) && !rmse_below_noise_floor(0.013, 0.006));
    assert!(noise_floor_warning(0.01, 0.006).is_some() && noise_floor_warning(0.02, 0.006).is_none());
}

// ---------------------------------------------------------------------------------------------
// Throughput (release only):
//   cargo test --release --test reference -- --ignored --nocapture
// With LAYERED_AO_EXPORT_DIR set it also writes the triangles and a subset of the AO rays as
// raw little-endian f32 for comparing other ray tracers on the same work.

/// A closed 10 x 10 x 5 room with 20 UV spheres (12 segments x 8 rings) on its floor.
fn room_with_spheres() -> Vec<Tri> {
    let mut tris: Vec<Tri> = box_tris(Vec3::new(-5.0, -5.0, 0.0), Vec3::new(5.0, 5.0, 5.0));
    let (seg, rings) = (12, 8);
    for k in 0..20 {
        let r = 0.4 + 0.05 * (k % 5) as f32;
        let c = Vec3::new(-4.0 + 2.0 * (k % 5) as f32, -3.0 + 2.0 * (k / 5) as f32, r);
        let at = |i: usize, j: usize| {
            let (th, ph) = (
                PI as f32 * j as f32 / rings as f32,
                2.0 * PI as f32 * i as f32 / seg as f32,
            );
            c + r * Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos())
        };
        for i in 0..seg {
            for j in 0..rings {
                let q = quad(at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
                // The pole rows hold one zero-area triangle each; the caster drops those.
                tris.extend(q);
            }
        }
    }
    tris
}

#[test]
#[ignore = "throughput measurement; run in release with --ignored --nocapture"]
fn throughput_256x256_1024_rays() {
    let tris = room_with_spheres();
    let mesh = mesh_of(&tris);
    let build = std::time::Instant::now();
    let caster = RayCaster::new(&mesh);
    let build_s = build.elapsed().as_secs_f64();
    let camera = Camera::look_at(
        Vec3::new(4.5, -4.5, 4.0),
        Vec3::new(-1.0, 1.0, 0.5),
        Vec3::Z,
        perspective(70.0, 0.01, 100.0),
    );
    let (w, h) = (256, 256);
    let s = settings(1.0, 1024, AoVariant::CosineWeighted);
    let img = compute_reference(&mesh, &caster, &camera, w, h, &s).unwrap();
    println!(
        "{} triangles ({} kept), BVH build {:.3} s; 256x256 x 1024 rays: {:.2} s on {} threads, \
         {:.2} Mrays/s, mean stderr {:.4}, sky {}",
        tris.len(),
        caster.triangle_count(),
        build_s,
        img.seconds,
        rayon::current_num_threads(),
        img.rays_per_second / 1e6,
        img.mean_stderr,
        img.sky.iter().filter(|&&x| x).count()
    );

    // The same work for an outside ray tracer: the AO rays of every 16th row.
    let mut rays: Vec<[f32; 7]> = Vec::new();
    for y in (0..h).step_by(16) {
        for x in 0..w {
            if let Some((surface, dirs)) = pixel_ao_rays(&caster, &camera, (x, y), (w, h), &s).unwrap() {
                let o = surface.origin;
                rays.extend(dirs.iter().map(|d| [o.x, o.y, o.z, d.x, d.y, d.z, s.radius]));
            }
        }
    }
    // Best of 3 passes, as for the outside tracer: the machines are shared and noisy.
    let (mut secs, mut occluded) = (f64::INFINITY, 0);
    for _ in 0..3 {
        let start = std::time::Instant::now();
        occluded = rays
            .iter()
            .filter(|r| {
                let (o, d) = (Vec3::new(r[0], r[1], r[2]), Vec3::new(r[3], r[4], r[5]));
                caster.occluded(o, d, 0.0, r[6])
            })
            .count();
        secs = secs.min(start.elapsed().as_secs_f64());
    }
    println!(
        "single thread, best of 3, {} exported rays: {:.2} Mrays/s, {} occluded ({:.4})",
        rays.len(),
        rays.len() as f64 / secs / 1e6,
        occluded,
        occluded as f64 / rays.len() as f64
    );
    if let Some(dir) = std::env::var_os("LAYERED_AO_EXPORT_DIR") {
        let dir = std::path::PathBuf::from(dir);
        let raw = |v: &mut dyn Iterator<Item = f32>| v.flat_map(f32::to_le_bytes).collect::<Vec<u8>>();
        std::fs::write(
            dir.join("triangles.f32"),
            raw(&mut tris.iter().flatten().flat_map(|p| p.to_array())),
        )
        .expect("export triangles");
        std::fs::write(dir.join("rays.f32"), raw(&mut rays.iter().flatten().copied())).expect("export rays");
        println!(
            "exported {} triangles and {} rays to {}",
            tris.len(),
            rays.len(),
            dir.display()
        );
    }
}
