use super::*;
use crate::cli::CameraArgs;
use crate::output::ErrorPair;
use crate::setup::RadiusSource;
use layered_ao::ao::AoSettings;
use serde_json::{json, Value};

fn provenance() -> Provenance {
    Provenance {
        crate_version: "0.0.0",
        git_commit: None,
        device: "test device".into(),
        driver: Some("test driver".into()),
        date: "2000-01-01T00:00:00Z".into(),
    }
}

fn measured() -> Measured {
    Measured {
        provenance: provenance(),
        gbuffer_ms: 1.5,
        ao_ms: 2.25,
        temporal_ms: None,
        timing: Timing::Median {
            frames_timed: 20,
            warmup_frames: 3,
        },
        layers_used: 2,
        guard_band_px: 0,
        coverage_px: vec![10, 5, 0],
        validation_messages: Some(0),
    }
}

fn config() -> AoConfig {
    AoConfig {
        settings: AoSettings::new(AoMethod::Ssao, Preset::Low, 0.8),
        radius_source: RadiusSource::Scene,
    }
}

fn halo() -> Setup {
    crate::setup::load("halo", &CameraArgs::default(), 4.0 / 3.0).unwrap()
}

fn keys(v: &Value) -> Vec<&str> {
    v.as_object()
        .map_or(Vec::new(), |m| m.keys().map(String::as_str).collect())
}

fn metrics(
    options: &Options,
    m: &Measured,
    reference: Option<&ReferenceSummary>,
    frames: &[FrameRun],
) -> Value {
    let setup = halo();
    let config = config();
    let run = Run {
        setup: &setup,
        options,
        config: &config,
        measured: m,
        reference,
        frames,
    };
    serde_json::to_value(MetricsFile::new(&run)).unwrap()
}

#[test]
fn metrics_hold_every_documented_field() {
    let mut options = Options::default();
    options.ao.resolution = ResolutionName::Dual;
    let plain = metrics(&options, &measured(), None, &[]);
    for key in [
        "scene",
        "width",
        "height",
        "method",
        "preset",
        "layers_requested",
        "layers_used",
        "resolution",
        "radius",
        "near",
        "far",
        "device",
        "timings_ms",
        "frames_timed",
        "validation_messages",
        "crate_version",
        "driver",
        "date",
        "config",
    ] {
        assert!(keys(&plain).contains(&key), "{key} missing");
    }
    assert!(
        plain.get("git_commit").is_none(),
        "an unknown commit is absent, not null"
    );
    assert!(plain.get("reference").is_none() && plain.get("error").is_none());
    assert!(plain.get("frames").is_none(), "one frame has no frames array");
    assert_eq!(plain["timing"], "median");
    assert_eq!(keys(&plain["timings_ms"]), ["gbuffer", "ao", "total"]);
    assert_eq!(plain["timings_ms"]["total"], 3.75);
    assert_eq!(plain["method"], "ssao");
    assert_eq!(plain["resolution"], "dual");
    // halo's own camera keeps its own planes.
    assert_eq!(
        (plain["near"].as_f64(), plain["far"].as_f64()),
        (Some(2.0), Some(12.0))
    );
    // The flags, as --config reads them back.
    assert_eq!(plain["config"]["width"], 640);
    assert_eq!(plain["config"]["method"], "gtao");

    let summary = ReferenceSummary {
        rays_per_pixel: 64,
        mean_stderr: 0.01,
        rays_per_second: 1e6,
        seconds: 2.0,
        cache: "hit".into(),
        rmse: 0.05,
        mae: 0.02,
        bias: -0.01,
        psnr: f64::INFINITY,
        p95: 0.1,
        edge_rmse: None,
        pixels: 15,
        edge_pixels: 0,
        heatmap_scale: 0.25,
        noise_floor_warning: None,
    };
    let with = metrics(&options, &measured(), Some(&summary), &[]);
    for key in ["rays_per_pixel", "mean_stderr", "rays_per_second"] {
        assert!(keys(&with["reference"]).contains(&key), "reference.{key} missing");
    }
    for key in ["rmse", "mae", "bias", "psnr", "p95", "edge_rmse", "heatmap_scale"] {
        assert!(keys(&with["error"]).contains(&key), "error.{key} missing");
    }
    // An empty edge band and an exact match are null, not made-up numbers.
    assert_eq!(with["error"]["edge_rmse"], Value::Null);
    assert_eq!(with["error"]["psnr"], Value::Null);
}

fn frame_run(frame: u32, errors: Option<FrameErrors>) -> FrameRun {
    FrameRun {
        frame,
        camera: halo().camera,
        layers_planned: 3,
        layers_used: 2,
        gbuffer_ms: 1.0,
        ao_ms: 0.5,
        temporal_ms: Some(0.25),
        images: None,
        errors,
    }
}

#[test]
fn a_sequence_reports_every_frame_timed_once_in_json_and_csv() {
    let mut options = Options::default();
    options.ao.frames = 2;
    options.ao.temporal = Some(TemporalSettings::default());
    let errors = FrameErrors {
        unfiltered: ErrorPair {
            rmse: 0.1,
            edge_rmse: Some(0.2),
        },
        filtered: Some(ErrorPair {
            rmse: 0.05,
            edge_rmse: None,
        }),
        mean_stderr: 0.01,
        cache: "hit".into(),
    };
    let frames = [frame_run(0, Some(errors)), frame_run(1, None)];
    let mut m = measured();
    m.timing = Timing::PerFrame { frames: 2 };
    m.temporal_ms = Some(0.25);
    let j = metrics(&options, &m, None, &frames);
    assert_eq!(j["timing"], "per frame");
    assert_eq!(j["frames_timed"], 2);
    assert_eq!(keys(&j["timings_ms"]), ["gbuffer", "ao", "temporal", "total"]);
    assert_eq!(j["camera_path"], json!({"kind": "orbit", "total_deg": 10.0}));
    let list = j["frames"].as_array().unwrap();
    assert_eq!(list.len(), 2);
    assert_eq!(list[0]["rmse_filtered"], 0.05);
    assert_eq!(list[0]["edge_rmse_filtered"], Value::Null);
    assert_eq!(list[1]["rmse_unfiltered"], Value::Null);

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(FRAMES_CSV);
    crate::common::files::write_csv(&path, frames.iter().map(FrameRecord::of)).unwrap();
    let mut reader = csv::Reader::from_path(&path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    // The columns are the record's fields, the JSON entries' keys.
    assert_eq!(header, keys(&list[0]));
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let cell = |row: usize, name: &str| rows[row][header.iter().position(|h| h == name).unwrap()].to_string();
    assert_eq!(
        (cell(0, "frame"), cell(0, "rmse_filtered")),
        ("0".into(), "0.05".into())
    );
    assert_eq!(cell(0, "edge_rmse_filtered"), "");
    assert_eq!(
        (cell(1, "rmse_unfiltered"), cell(1, "temporal_ms")),
        ("".into(), "0.25".into())
    );
}
