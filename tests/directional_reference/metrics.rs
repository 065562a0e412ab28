//! The bent-normal and SSDO metrics on a hand-made reference.

use super::*;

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
