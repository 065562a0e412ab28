//! Every output well formed, determinism, the shared k_A, typed errors.

use super::*;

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
