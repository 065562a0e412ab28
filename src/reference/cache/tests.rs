use super::*;
use crate::camera::{Camera, DepthMode, Projection};
use glam::Vec3;
use tempfile::TempDir;

/// A fresh folder per test (tests run in parallel), removed when the guard drops, on a failed
/// assertion too; the cache itself is a not yet existing folder inside, as on first use.
fn temp_dir() -> (TempDir, PathBuf) {
    let guard = tempfile::Builder::new()
        .prefix("layered-ao-cache-test-")
        .tempdir()
        .expect("temporary folder");
    let dir = guard.path().join("cache");
    (guard, dir)
}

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

fn image(w: u32, h: u32) -> ReferenceImage {
    let n = (w * h) as usize;
    ReferenceImage {
        width: w,
        height: h,
        ao: (0..n).map(|i| i as f32 / n as f32).collect(),
        sky: (0..n).map(|i| i % 3 == 0).collect(),
        view_depth: (0..n)
            .map(|i| if i % 3 == 0 { f32::INFINITY } else { i as f32 })
            .collect(),
        stderr: vec![0.01; n],
        mean_stderr: 0.01,
        rays_cast: 12345,
        seconds: 1.5,
        rays_per_second: 8230.0,
    }
}

fn key(seed: u64) -> CacheKey {
    let settings = ReferenceSettings {
        seed,
        ..ReferenceSettings::new(0.5, 64)
    };
    CacheKey::from_geometry_hash(42, &camera(), 4, 3, &settings)
}

fn never() -> Result<ReferenceImage, String> {
    Err("must not recompute".into())
}

#[test]
fn miss_then_hit_round_trips_bit_exactly() {
    let (_guard, dir) = temp_dir();
    let cache = ReferenceCache::new(dir);
    let (img, outcome) = cache
        .get_or_compute(&key(0), || Ok::<_, String>(image(4, 3)))
        .unwrap();
    assert_eq!(outcome, CacheOutcome::Miss { store_error: None });
    let (again, outcome) = cache.get_or_compute(&key(0), never).unwrap();
    assert_eq!(outcome, CacheOutcome::Hit);
    assert_eq!(again, img);
    // Another seed is another entry.
    assert_eq!(cache.load(&key(1)), Ok(None));
}

#[test]
fn every_key_part_changes_the_key() {
    let s = ReferenceSettings::new(0.5, 64);
    let base = CacheKey::from_geometry_hash(1, &camera(), 4, 3, &s);
    let mut cam2 = camera();
    cam2.projection = Projection::Orthographic {
        height: 2.0,
        near: 0.1,
        far: 50.0,
    };
    let variants = [
        CacheKey::from_geometry_hash(2, &camera(), 4, 3, &s),
        CacheKey::from_geometry_hash(1, &cam2, 4, 3, &s),
        CacheKey::from_geometry_hash(1, &camera(), 3, 4, &s),
        CacheKey::from_geometry_hash(1, &camera(), 4, 3, &ReferenceSettings { radius: 0.6, ..s }),
        CacheKey::from_geometry_hash(
            1,
            &camera(),
            4,
            3,
            &ReferenceSettings {
                rays_per_pixel: 65,
                ..s
            },
        ),
        CacheKey::from_geometry_hash(1, &camera(), 4, 3, &ReferenceSettings { seed: 9, ..s }),
        CacheKey::from_geometry_hash(
            1,
            &camera(),
            4,
            3,
            &ReferenceSettings {
                variant: AoVariant::Uniform,
                ..s
            },
        ),
    ];
    for v in &variants {
        assert_ne!(v, &base);
        assert_ne!(v.file_name(), base.file_name());
    }
}

/// Damages a stored entry with `damage` and checks that it is reported with `reason` and
/// replaced by a fresh computation.
fn check_damage(damage: impl FnOnce(&mut Vec<u8>), reason: InvalidReason) {
    let (_guard, dir) = temp_dir();
    let cache = ReferenceCache::new(dir);
    let k = key(0);
    let path = cache.store(&k, &image(4, 3)).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    damage(&mut bytes);
    std::fs::write(&path, &bytes).unwrap();
    let mut fresh = image(4, 3);
    fresh.ao[5] = 0.75;
    let (img, outcome) = cache
        .get_or_compute(&k, || Ok::<_, String>(fresh.clone()))
        .unwrap();
    assert_eq!(
        outcome,
        CacheOutcome::Recomputed {
            reason,
            store_error: None
        }
    );
    assert_eq!(img, fresh);
    // The bad file was replaced.
    assert_eq!(
        cache.get_or_compute(&k, never).unwrap(),
        (fresh, CacheOutcome::Hit)
    );
}

#[test]
fn truncated_files_are_recomputed() {
    check_damage(|b| b.truncate(b.len() - 7), InvalidReason::Truncated);
    check_damage(|b| b.truncate(20), InvalidReason::Truncated);
    check_damage(|b| b.truncate(3), InvalidReason::BadMagic);
}

#[test]
fn corrupt_files_are_recomputed() {
    check_damage(
        |b| {
            let n = b.len();
            b[n - 40] ^= 0x10;
        },
        InvalidReason::ChecksumMismatch,
    );
    check_damage(|b| b[0] = b'X', InvalidReason::BadMagic);
    check_damage(
        |b| b.push(0),
        InvalidReason::Malformed("trailing bytes after the payload"),
    );
}

#[test]
fn stale_files_are_recomputed() {
    check_damage(
        |b| b[8..12].copy_from_slice(&99u32.to_le_bytes()),
        InvalidReason::UnsupportedVersion { found: 99 },
    );
    // Another key's file under this key's name.
    let other = encode(&key(7), &image(4, 3));
    check_damage(|b| *b = other, InvalidReason::KeyMismatch);
}

#[test]
fn a_failed_store_still_returns_the_image() {
    // A regular file where the cache folder should be makes every write fail.
    let (_guard, blocker) = temp_dir();
    std::fs::write(&blocker, b"not a folder").unwrap();
    let cache = ReferenceCache::new(&blocker);
    let (img, outcome) = cache
        .get_or_compute(&key(0), || Ok::<_, String>(image(4, 3)))
        .unwrap();
    assert_eq!(img, image(4, 3));
    // Reading through a non-folder fails too, so the (unusable) entry is reported as well.
    assert!(
        matches!(
            outcome,
            CacheOutcome::Miss { store_error: Some(_) }
                | CacheOutcome::Recomputed {
                    store_error: Some(_),
                    ..
                }
        ),
        "{outcome:?}"
    );
    // And compute errors pass through.
    assert_eq!(
        cache.get_or_compute(&key(0), never),
        Err("must not recompute".to_string())
    );
}

/// The file name and bytes of an entry are pinned: a change to either makes every cached
/// reference on every machine unfindable or untrusted, which must be a deliberate format
/// version bump, not a side effect of a refactor.
#[test]
fn entry_names_and_bytes_are_pinned() {
    let k = key(0);
    let bytes = encode(&k, &image(4, 3));
    let mut h = Fnv1a::default();
    h.write(&bytes);
    assert_eq!(k.file_name(), "reference-dcd5a4ed4dfd54d8.bin");
    assert_eq!((bytes.len(), h.finish()), (348, 0x3289_eaa4_6c7f_26ae));
}
