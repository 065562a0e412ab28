//! Colour bleeding in the Cornell box.

use super::*;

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
