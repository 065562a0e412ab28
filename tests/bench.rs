//! `bench --quick` end to end on lavapipe: every output exists, the CSV has one finite row per
//! configuration and the JSON the same rows with the run's provenance and configuration, and
//! the pictures are valid PNGs of the expected size. Timings are not checked.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn bench_quick_produces_every_output() {
    // Removed when the test ends, also when it fails.
    let tmp = tempfile::Builder::new()
        .prefix("layered-ao-bench-")
        .tempdir()
        .expect("temporary folder");
    let out = tmp.path().to_path_buf();
    let cache = out.join("cache");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // The same profile as the tests, so the library build is reused.
    let status = Command::new(cargo)
        .args([
            "run",
            "--quiet",
            "--all-features",
            "--example",
            "bench",
            "--",
            "--quick",
            "--out",
        ])
        .arg(&out)
        .arg("--cache")
        .arg(&cache)
        .env("LAYERED_AO_VALIDATION", "1")
        .status()
        .expect("cargo runs");
    assert!(status.success(), "bench --quick failed: {status}");

    let mut csv = csv::Reader::from_path(out.join("results.csv")).expect("results.csv");
    let header: Vec<String> = csv.headers().expect("header").iter().map(String::from).collect();
    let rows: Vec<csv::StringRecord> = csv.records().map(|r| r.expect("a CSV row")).collect();
    // Quick mode: 2 scenes x 4 methods x 2 presets x 3 layer counts x 2 resolutions.
    assert_eq!(rows.len(), 2 * 4 * 2 * 3 * 2, "one row per configuration");
    for name in [
        "gbuffer_ms",
        "ao_ms",
        "total_ms",
        "floor_ms",
        "rmse",
        "mae",
        "p95",
        "memory_bytes",
    ] {
        let col = header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("column {name}"));
        for r in &rows {
            let v: f64 = r[col].parse().unwrap_or(f64::NAN);
            assert!(v.is_finite() && v >= 0.0, "{name} = {:?} in {r:?}", &r[col]);
        }
    }
    for (file, size) in [
        ("plot.png", Some((1200, 800))),
        ("plot_halo.png", Some((1200, 800))),
        ("plot_plane.png", Some((1200, 800))),
        ("sheet_halo.png", None),
        ("sheet_plane.png", None),
    ] {
        let path: PathBuf = out.join(file);
        let img = image::open(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
        if let Some((w, h)) = size {
            assert_eq!((img.width(), img.height()), (w, h), "{file}");
        } else {
            // Reference + 8 configurations x (AO, error) = 17 tiles in 4 columns: 5 rows of
            // tiles at 48x36 scaled by 6, so the sheet is larger than the tiles alone.
            assert!(
                img.width() >= 4 * 48 * 6 && img.height() >= 5 * 36 * 6,
                "{file}: {}x{}",
                img.width(),
                img.height()
            );
        }
    }
    let json = std::fs::read_to_string(out.join("results.json")).expect("results.json");
    let json: serde_json::Value = serde_json::from_str(&json).expect("results.json is JSON");
    let json_rows = json["rows"].as_array().expect("rows");
    assert_eq!(json_rows.len(), rows.len(), "the JSON has the CSV's rows");
    // The CSV's columns are the JSON rows' fields.
    let fields: Vec<&String> = json_rows[0].as_object().expect("a row").keys().collect();
    assert_eq!(fields, header.iter().collect::<Vec<_>>());
    for key in [
        "crate_version",
        "device",
        "driver",
        "date",
        "frames_timed",
        "config",
    ] {
        assert!(json.get(key).is_some(), "results.json has no {key}");
    }
    assert_eq!(
        json["config"]["quick"], true,
        "the configuration that ran, for --config"
    );
    let md = std::fs::read_to_string(out.join("results.md")).expect("results.md");
    assert!(md.contains("## halo") && md.contains("Dual over full"));
    // The summary states both targets from the run's own numbers.
    assert!(md.contains("## Means over the") && md.contains("Pareto front of the means, fastest first"));
    assert!(md.contains("of the fetch floor") && md.contains("from the cheapest multi-layer configuration"));
}
