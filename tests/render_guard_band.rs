//! `render --guard-band`: the files it writes keep the visible size, the visible part of layer
//! 0 is the same surface with and without the band (the widened projection keeps every visible
//! pixel's ray, up to rounding), and metrics.json records the band.
#![cfg(all(feature = "gltf", feature = "images", feature = "serde"))]

use layered_ao::image_io::read_exr_gray_f32;
use std::path::Path;
use std::process::Command;

const SIZE_PX: (u32, u32) = (64, 48);

/// Runs render on `cornell` with `guard` into `out`.
fn render(out: &Path, guard: &str) {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // The same profile and features as the tests, so the library build is reused.
    let status = Command::new(cargo)
        .args(["run", "--quiet", "--all-features", "--example", "render", "--"])
        .args([
            "--scene", "cornell", "--layers", "2", "--method", "hbao", "--preset", "low",
        ])
        .args([
            "--width",
            &SIZE_PX.0.to_string(),
            "--height",
            &SIZE_PX.1.to_string(),
        ])
        .args(["--guard-band", guard])
        .arg("--out")
        .arg(out)
        .env("LAYERED_AO_VALIDATION", "1")
        .status()
        .expect("cargo runs");
    assert!(status.success(), "render --guard-band {guard} failed: {status}");
}

fn guard_band_px(out: &Path) -> u64 {
    let text = std::fs::read_to_string(out.join("metrics.json")).expect("metrics.json");
    let json: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    json["guard_band_px"].as_u64().expect("guard_band_px")
}

#[test]
fn guard_band_files_keep_the_visible_size_and_surface() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (banded, plain) = (dir.path().join("banded"), dir.path().join("plain"));
    render(&banded, "16");
    render(&plain, "off");
    assert_eq!((guard_band_px(&banded), guard_band_px(&plain)), (16, 0));
    for file in ["ao.exr", "depth_layer0.exr", "depth_layer1.exr"] {
        let path = banded.join(file);
        // Layer 1 exists where the scene has a second surface behind the first.
        if file == "ao.exr" || file == "depth_layer0.exr" || path.exists() {
            let (w, h, _) = read_exr_gray_f32(&path).expect(file);
            assert_eq!((w, h), SIZE_PX, "{file}");
        }
    }
    let (_, _, with) = read_exr_gray_f32(&banded.join("depth_layer0.exr")).expect("layer 0");
    let (_, _, without) = read_exr_gray_f32(&plain.join("depth_layer0.exr")).expect("layer 0");
    let mut covered_differently = 0;
    for (i, (a, b)) in with.iter().zip(&without).enumerate() {
        match (a.is_finite(), b.is_finite()) {
            // The same surface: rasterisation precision of the depth (as the clip-plane test).
            (true, true) => assert!((a - b).abs() <= 1e-3 * b.abs(), "pixel {i}: {a} vs {b}"),
            (false, false) => {}
            // A ray that grazes a silhouette may fall on either side after the rounding of
            // the widened projection.
            _ => covered_differently += 1,
        }
    }
    // A crop off by one pixel would also change the depth of every sloped surface by more
    // than the tolerance above.
    assert!(
        covered_differently <= with.len() / 100,
        "{covered_differently} pixels covered in one image only"
    );
}
