//! A single open plane: the bent normal is the normal, SSDO and the baseline are the open sky.

use super::*;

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
