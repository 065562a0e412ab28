//! The directional cache: round trip, damage, keys.

use super::*;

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
