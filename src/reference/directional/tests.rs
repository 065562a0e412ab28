//! The directional cache file: round trip and every way an entry can be untrustworthy.

use super::*;
use crate::camera::{DepthMode, Projection};
use crate::reference::{CacheOutcome, InvalidReason, ReferenceCache};

fn camera() -> Camera {
    Camera::look_at(
        Vec3::new(0.0, 1.0, 3.0),
        Vec3::ZERO,
        Vec3::Y,
        Projection::Perspective {
            fov_y_rad: 1.0,
            near: 0.1,
            far: 50.0,
            depth: DepthMode::Reversed,
        },
    )
}

/// A 4 x 3 image whose every value is distinct, so a misplaced array shows.
fn image(settings: DirectionalSettings) -> DirectionalImage {
    let (w, h) = (4u32, 3u32);
    let n = (w * h) as usize;
    let v = |k: f32| {
        (0..n)
            .map(|i| Vec3::new(k, i as f32, 0.5 * k + i as f32))
            .collect::<Vec<_>>()
    };
    DirectionalImage {
        settings,
        ao: ReferenceImage {
            width: w,
            height: h,
            ao: (0..n).map(|i| i as f32 / n as f32).collect(),
            sky: (0..n).map(|i| i % 5 == 0).collect(),
            view_depth: (0..n).map(|i| 1.0 + i as f32).collect(),
            stderr: vec![0.01; n],
            mean_stderr: 0.01,
            rays_cast: 99,
            seconds: 0.5,
            rays_per_second: 198.0,
        },
        normal: v(1.0),
        albedo: v(2.0),
        bent_normal: v(3.0),
        bent_normal_stderr_rad: (0..n).map(|i| 0.001 * i as f32).collect(),
        sky_irradiance: v(4.0),
        sky_irradiance_stderr: v(5.0),
        bounce_irradiance: v(6.0),
        bounce_irradiance_stderr: v(7.0),
        ssdo: v(8.0),
        ssdo_stderr: v(9.0),
        baseline: v(10.0),
        direct: v(11.0),
        mean_bent_normal_stderr_deg: 0.25,
        mean_ssdo_stderr: 0.125,
        unresolved_bounce_rays: 3,
    }
}

fn key(seed: u64) -> (DirectionalKey, DirectionalSettings) {
    let s = DirectionalSettings {
        seed,
        ..DirectionalSettings::new(0.5, 64)
    };
    (DirectionalKey::from_hashes(42, 43, &camera(), 4, 3, &s), s)
}

#[test]
fn entries_round_trip_bit_exactly_and_carry_their_settings() {
    let dir = tempfile::tempdir().expect("a scratch folder");
    let cache = ReferenceCache::new(dir.path());
    let (k, s) = key(0);
    let img = image(s);
    cache.store_directional(&k, &img).unwrap();
    assert_eq!(cache.load_directional(&k), Ok(Some(img)));
    assert_eq!(cache.load_directional(&key(1).0), Ok(None));
    assert!(k.file_name().starts_with("directional-"));
}

/// Damages a stored entry and checks that it is reported with `reason` and recomputed.
fn check_damage(damage: impl FnOnce(&mut Vec<u8>), reason: InvalidReason) {
    let dir = tempfile::tempdir().expect("a scratch folder");
    let cache = ReferenceCache::new(dir.path());
    let (k, s) = key(0);
    let path = cache.store_directional(&k, &image(s)).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    damage(&mut bytes);
    std::fs::write(&path, &bytes).unwrap();
    let mut fresh = image(s);
    fresh.ssdo[3] = Vec3::splat(0.75);
    let (img, outcome) = cache
        .get_or_compute_directional(&k, || Ok::<_, String>(fresh.clone()))
        .unwrap();
    assert_eq!(
        outcome,
        CacheOutcome::Recomputed {
            reason,
            store_error: None
        }
    );
    assert_eq!(img, fresh);
    assert_eq!(cache.load_directional(&k), Ok(Some(fresh)));
}

#[test]
fn damaged_or_foreign_entries_are_recomputed() {
    check_damage(|b| b.truncate(b.len() - 9), InvalidReason::Truncated);
    check_damage(
        |b| {
            let n = b.len();
            b[n - 30] ^= 0x04;
        },
        InvalidReason::ChecksumMismatch,
    );
    check_damage(|b| b[2] = b'X', InvalidReason::BadMagic);
    check_damage(
        |b| b[8..12].copy_from_slice(&7u32.to_le_bytes()),
        InvalidReason::UnsupportedVersion { found: 7 },
    );
    let (other, s) = key(5);
    let foreign = cache::encode(&other, &image(s));
    check_damage(|b| *b = foreign, InvalidReason::KeyMismatch);
    // A k_A entry under a directional name is not a directional entry.
    check_damage(|b| b[..8].copy_from_slice(b"LAOREF\r\n"), InvalidReason::BadMagic);
}

#[test]
fn a_size_the_key_does_not_describe_is_malformed() {
    let dir = tempfile::tempdir().expect("a scratch folder");
    let cache = ReferenceCache::new(dir.path());
    let (k, s) = key(0);
    // The same key bytes with another image: sealed as if valid, then read under 4 x 3.
    let mut small = image(s);
    small.ao.width = 2;
    small.ao.height = 2;
    for v in [&mut small.normal, &mut small.ssdo] {
        v.truncate(4);
    }
    let bytes = cache::encode(&k, &small);
    std::fs::write(cache.directional_path_for(&k), bytes).unwrap();
    assert_eq!(
        cache.load_directional(&k),
        Err(InvalidReason::Malformed(
            "payload length does not match the image size"
        ))
    );
}
