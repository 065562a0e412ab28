//! `bench --quick` end to end on lavapipe: every output exists, the CSV has one finite row per
//! configuration and the JSON the same rows with the run's provenance and configuration, and
//! the pictures are valid PNGs of the expected size. Timings are not checked.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs the bench example with `args`, validated, into `out` (references cached under it).
fn bench(out: &Path, args: &[&str]) {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // The same profile as the tests, so the library build is reused.
    let status = Command::new(cargo)
        .args(["run", "--quiet", "--all-features", "--example", "bench", "--"])
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--cache")
        .arg(out.join("cache"))
        .env("LAYERED_AO_VALIDATION", "1")
        .status()
        .expect("cargo runs");
    assert!(status.success(), "bench {args:?} failed: {status}");
}

/// The CSV's header and rows.
fn read_csv(path: &Path) -> (Vec<String>, Vec<csv::StringRecord>) {
    let mut csv = csv::Reader::from_path(path).expect("results.csv");
    let header: Vec<String> = csv.headers().expect("header").iter().map(String::from).collect();
    let rows: Vec<csv::StringRecord> = csv.records().map(|r| r.expect("a CSV row")).collect();
    (header, rows)
}

fn column<'r>(header: &[String], rows: &'r [csv::StringRecord], name: &str) -> Vec<&'r str> {
    let col = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("column {name}"));
    rows.iter().map(|r| &r[col]).collect()
}

/// An SVG file that plotters finished: one root element, closed, with text in it.
fn assert_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let body = text.trim();
    assert!(
        body.starts_with("<svg") && body.ends_with("</svg>"),
        "{}: not one closed <svg> element",
        path.display()
    );
    assert_eq!(body.matches("<svg").count(), 1, "{}", path.display());
    assert!(body.contains("<text"), "{}: no text (labels)", path.display());
}

#[test]
fn bench_quick_produces_every_output() {
    // Removed when the test ends, also when it fails.
    let tmp = tempfile::Builder::new()
        .prefix("layered-ao-bench-")
        .tempdir()
        .expect("temporary folder");
    let out = tmp.path().to_path_buf();
    bench(&out, &["--quick"]);

    let (header, rows) = read_csv(&out.join("results.csv"));
    // Quick mode: 2 scenes x 4 methods x 2 presets x 2 layer counts x 2 resolutions.
    assert_eq!(rows.len(), 2 * 4 * 2 * 2 * 2, "one row per configuration");
    for name in [
        "gbuffer_ms",
        "ao_ms",
        "total_ms",
        "floor_ms",
        "rmse",
        "mae",
        "p95",
        "memory_bytes",
        "near",
        "far",
    ] {
        for (v, r) in column(&header, &rows, name).iter().zip(&rows) {
            let v: f64 = v.parse().unwrap_or(f64::NAN);
            assert!(v.is_finite() && v >= 0.0, "{name} = {v:?} in {r:?}");
        }
    }
    // Without `--outputs` the directional columns are not there.
    assert!(!header
        .iter()
        .any(|h| h.starts_with("ssdo") || h.starts_with("bent_normal")));
    assert!(column(&header, &rows, "set").iter().all(|s| *s == "builtin"));
    assert!(column(&header, &rows, "family").iter().all(|s| *s == "builtin"));
    // The automatic guard band at 48x36: a fifth of 36 px, rounded up to an even count.
    assert!(column(&header, &rows, "guard_band_px").iter().all(|s| *s == "8"));
    for (file, size) in [
        ("plot_builtin.png", Some((1200, 800))),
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
    for file in ["plot_builtin.svg", "plot_halo.svg", "plot_plane.svg"] {
        assert_svg(&out.join(file));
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
        "corpus",
        "guard_band",
        "estimated_s",
        "wall_s",
        "views",
        "config",
    ] {
        assert!(json.get(key).is_some(), "results.json has no {key}");
    }
    assert_eq!(
        json["config"]["quick"], true,
        "the configuration that ran, for --config"
    );
    let md = std::fs::read_to_string(out.join("results.md")).expect("results.md");
    assert!(md.contains("## Set `builtin`: 2 views") && md.contains("### Family `builtin`"));
    assert!(md.contains("#### halo") && md.contains("Dual over full"));
    // The summary states both targets from the run's own numbers.
    assert!(
        md.contains("### Means over the 2 views") && md.contains("Pareto front of the means, fastest first")
    );
    assert!(md.contains("of the fetch floor") && md.contains("from the cheapest multi-layer configuration"));
}

/// `--corpus held-out` on one scene of each of two families, ssao and hbao with K = 1 and 4
/// at full and dual resolution: every row is in the held-out set with its scene's family,
/// every camera of each scene is a view, and the report has a table per family, the set's
/// plot and the corpus targets (best configuration per scene, SSAO K = 4 against K = 1 on
/// every view and resolution, dual against full per family).
#[test]
fn bench_held_out_reports_per_family() {
    use layered_ao::scene::corpus::{specs, Split};
    let held_out: Vec<_> = specs().iter().filter(|s| s.split() == Split::HeldOut).collect();
    let first = held_out[0];
    let second = held_out
        .iter()
        .find(|s| s.family != first.family)
        .expect("held-out scenes of two families");
    let tmp = tempfile::Builder::new()
        .prefix("layered-ao-bench-held-out-")
        .tempdir()
        .expect("temporary folder");
    let out = tmp.path().to_path_buf();
    let scenes = format!("{},{}", first.name, second.name);
    bench(
        &out,
        &[
            "--corpus",
            "held-out",
            "--scenes",
            &scenes,
            "--methods",
            "ssao,hbao",
            "--presets",
            "low",
            "--layers",
            "1,4",
            "--resolutions",
            "full,dual",
            "--width",
            "40",
            "--height",
            "30",
            "--reference",
            "16",
            "--frames",
            "1",
            "--warmup",
            "0",
        ],
    );
    let (header, rows) = read_csv(&out.join("results.csv"));
    let cameras = |name: &str| {
        layered_ao::scene::corpus::by_name(name)
            .expect("a corpus scene")
            .cameras
            .len()
    };
    let views = cameras(first.name) + cameras(second.name);
    // Two methods, two layer counts, two resolutions.
    assert_eq!(rows.len(), 8 * views, "eight rows per view");
    assert!(column(&header, &rows, "set").iter().all(|s| *s == "held-out"));
    for (scene, family) in column(&header, &rows, "scene")
        .iter()
        .zip(column(&header, &rows, "family"))
    {
        let spec = if scene.starts_with(first.name) {
            first
        } else {
            second
        };
        assert!(scene.starts_with(&format!("{}/", spec.name)), "{scene}");
        assert_eq!(family, spec.family.name(), "{scene}");
    }
    let md = std::fs::read_to_string(out.join("results.md")).expect("results.md");
    assert!(md.contains("## Set `held-out`"), "{md}");
    assert!(!md.contains("## Set `builtin`") && !md.contains("## Set `tuning`"));
    for spec in [first, second] {
        assert!(
            md.contains(&format!("### Family `{}`", spec.family.name())),
            "{md}"
        );
    }
    assert!(md.contains("### Corpus targets, from this run"), "{md}");
    for spec in [first, second] {
        assert!(
            md.contains(&format!("| {} | {} |", spec.name, spec.family.name())),
            "{md}"
        );
    }
    assert!(md.contains("of 2 scenes reach 28 dB"), "{md}");
    assert!(
        md.contains("- full resolution, Crytek SSAO K = 4 RMSE <= K = 1 on every view: ")
            && md.contains(&format!("of {views} (view, preset) pairs")),
        "{md}"
    );
    assert!(md.contains("| hbao |") && md.contains("| ssao |"), "{md}");
    let img = image::open(out.join("plot_held-out.png")).expect("plot_held-out.png");
    assert_eq!((img.width(), img.height()), (1200, 800));
    assert_svg(&out.join("plot_held-out.svg"));
}

/// `--outputs ao,bent-normals,ssdo` on `cornell`, quick-sized (48x36, 64 reference rays), gtao
/// and ssao at high, full resolution, K = 1 and 4: gtao's rows have finite bent-normal and SSDO
/// columns and beat the AO-only baseline, ssao's are empty (it reads no normals), and the SSDO
/// sheet exists.
#[test]
fn bench_reports_bent_normals_and_ssdo() {
    let tmp = tempfile::Builder::new()
        .prefix("layered-ao-bench-ssdo-")
        .tempdir()
        .expect("temporary folder");
    let out = tmp.path().to_path_buf();
    bench(
        &out,
        &[
            "--quick",
            "--scenes",
            "cornell",
            "--methods",
            "gtao,ssao",
            "--presets",
            "high",
            "--resolutions",
            "full",
            "--outputs",
            "ao,bent-normals,ssdo",
        ],
    );
    let (header, rows) = read_csv(&out.join("results.csv"));
    assert_eq!(rows.len(), 2 * 2, "2 methods x 2 layer counts");
    let num = |name: &str| -> Vec<f64> {
        column(&header, &rows, name)
            .iter()
            .map(|v| v.parse().unwrap_or(f64::NAN))
            .collect()
    };
    let methods = column(&header, &rows, "method");
    let layers = num("layers_requested");
    let (mean, p95) = (num("bent_normal_mean_deg"), num("bent_normal_p95_deg"));
    let (rmse, psnr, baseline) = (num("ssdo_rmse"), num("ssdo_psnr"), num("ssdo_baseline_rmse"));
    let time = num("directional_ao_ms");
    for i in 0..rows.len() {
        if methods[i] == "ssao" {
            for name in [
                "directional_ao_ms",
                "bent_normal_mean_deg",
                "ssdo_rmse",
                "ssdo_baseline_rmse",
            ] {
                assert_eq!(column(&header, &rows, name)[i], "", "ssao has no {name}");
            }
            continue;
        }
        for (name, v) in [
            ("directional_ao_ms", time[i]),
            ("bent_normal_mean_deg", mean[i]),
            ("bent_normal_p95_deg", p95[i]),
            ("ssdo_rmse", rmse[i]),
            ("ssdo_psnr", psnr[i]),
            ("ssdo_baseline_rmse", baseline[i]),
        ] {
            assert!(v.is_finite() && v >= 0.0, "{name} = {v} in {:?}", rows[i]);
        }
        assert!(
            mean[i] <= 180.0 && p95[i] <= 180.0,
            "angles in degrees: {:?}",
            rows[i]
        );
        // docs/ssdo.md: on cornell at 320x240 gtao's SSDO is 0.25x (K = 4) and 0.30x (K = 1)
        // the baseline's RMSE, and at 64x48 it stays below 0.8x for K = 4 (tests/directional.rs).
        // At 48x36 with 64 rays (this run) it measured 0.55x (K = 4) and 0.75x (K = 1): SSDO
        // must beat the baseline at both, and K = 4 keep the 64x48 bound of 0.8x.
        let bound = if layers[i] == 4.0 { 0.8 } else { 1.0 };
        assert!(
            rmse[i] < bound * baseline[i],
            "gtao K = {}: SSDO RMSE {} not below {bound} x the baseline's {}",
            layers[i],
            rmse[i],
            baseline[i]
        );
    }
    // Three tiles (SSDO, reference, baseline) at 48x36 scaled by 6 in one row.
    let img = image::open(out.join("ssdo_cornell.png")).expect("ssdo_cornell.png");
    assert!(
        img.width() >= 3 * 48 * 6 && img.height() >= 36 * 6,
        "{}x{}",
        img.width(),
        img.height()
    );
    let json = std::fs::read_to_string(out.join("results.json")).expect("results.json");
    let json: serde_json::Value = serde_json::from_str(&json).expect("results.json is JSON");
    assert_eq!(json["outputs"], serde_json::json!(["ao", "bent-normals", "ssdo"]));
    let gtao = json["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .find(|r| r["method"] == "gtao")
        .expect("a gtao row");
    // A gtao row's fields are the CSV's columns.
    let fields: Vec<&String> = gtao.as_object().expect("a row").keys().collect();
    assert_eq!(fields, header.iter().collect::<Vec<_>>());
    let md = std::fs::read_to_string(out.join("results.md")).expect("results.md");
    assert!(md.contains("### Bent normals and SSDO") && md.contains("none (reads no normals)"));
}
