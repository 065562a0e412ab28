use super::*;
use clap::error::ErrorKind;

fn run(args: &[&str]) -> Result<Options, clap::Error> {
    parse(
        std::iter::once("render")
            .chain(args.iter().copied())
            .map(OsString::from),
    )
}

/// The refusal's text (as printed), which must name the flag.
fn refusal(args: &[&str]) -> String {
    match run(args) {
        Ok(o) => panic!("{args:?} was accepted: {o:?}"),
        Err(e) => {
            assert_eq!(e.exit_code(), 2, "{args:?}: {e}");
            e.to_string()
        }
    }
}

#[test]
fn defaults_and_both_value_forms() {
    let o = run(&[]).unwrap();
    assert_eq!((o.width_px, o.height_px, o.layers), (640, 480, 4));
    assert_eq!(o.scene, "cornell");
    assert_eq!(o.out_dir, PathBuf::from("out/render"));
    let o = run(&["--width=37", "--height", "23", "--eye", "1,2,3", "--layers=8"]).unwrap();
    assert_eq!((o.width_px, o.height_px, o.layers), (37, 23, 8));
    assert_eq!(o.camera.eye, Some(Vec3::new(1.0, 2.0, 3.0)));
    // Negative values are values, not flags.
    let o = run(&["--near", "-0.5", "--far=-0.1", "--projection", "ortho"]).unwrap();
    assert_eq!((o.camera.near, o.camera.far), (Some(-0.5), Some(-0.1)));
}

#[test]
fn ao_defaults() {
    let o = run(&[]).unwrap();
    assert_eq!(o.ao.method, AoMethod::Gtao);
    assert_eq!(o.ao.preset, Preset::High);
    assert_eq!(o.ao.resolution, ResolutionName::Full);
    assert_eq!(o.ao.radius, None);
    assert_eq!(o.ao.reference_rays, 0);
    assert_eq!(o.ao.cache_dir, PathBuf::from("out/cache"));
    assert_eq!(o.ao.frames, 1);
    assert_eq!(o.ao.temporal, None);
}

#[test]
fn ao_flags_parse_in_both_forms() {
    let o = run(&[
        "--method",
        "ssao-normal",
        "--preset=ultra",
        "--resolution",
        "dual",
        "--radius=0.25",
        "--reference",
        "1024",
        "--cache",
        "cache/dir",
        "--frames=1",
        "--layers",
        "1",
    ])
    .unwrap();
    assert_eq!(o.ao.method, AoMethod::SsaoNormal);
    assert_eq!(o.ao.preset, Preset::Ultra);
    assert_eq!(o.ao.resolution, ResolutionName::Dual);
    assert_eq!(o.ao.radius, Some(0.25));
    assert_eq!(o.ao.reference_rays, 1024);
    assert_eq!(o.ao.cache_dir, PathBuf::from("cache/dir"));
    assert_eq!(o.layers, 1);
    // Every method and preset of the library is accepted by its own name.
    for m in AoMethod::ALL {
        assert_eq!(run(&["--method", m.name()]).unwrap().ao.method, m);
    }
    for p in Preset::ALL {
        assert_eq!(run(&["--preset", p.name()]).unwrap().ao.preset, p);
    }
    // More frames run along the default path (a 10-degree orbit) with the default filter.
    let o = run(&["--frames", "8"]).unwrap();
    assert_eq!(o.ao.frames, 8);
    assert_eq!(o.ao.path, CameraPath::Orbit { total_deg: 10.0 });
    assert_eq!(o.ao.temporal, Some(TemporalSettings::default()));
}

#[test]
fn camera_path_and_temporal_flags_parse() {
    let o = run(&["--path", "orbit", "--path-degrees=-30", "--frames", "4"]).unwrap();
    assert_eq!(o.ao.path, CameraPath::Orbit { total_deg: -30.0 });
    // Order does not matter: --frames may come last.
    let o = run(&["--path=dolly", "--path-fraction", "0.25", "--frames=3"]).unwrap();
    assert_eq!(o.ao.path, CameraPath::Dolly { fraction: 0.25 });
    let o = run(&["--frames", "2", "--path", "dolly"]).unwrap();
    assert_eq!(o.ao.path, CameraPath::Dolly { fraction: 0.1 });
    let t = run(&["--frames", "2", "--temporal-weight", "0.5"])
        .unwrap()
        .ao
        .temporal
        .unwrap();
    assert_eq!(t.history_weight, 0.5);
    assert_eq!(t.depth_tolerance, TemporalSettings::default().depth_tolerance);
    assert_eq!(
        run(&["--frames", "2", "--no-temporal"]).unwrap().ao.temporal,
        None
    );
}

#[test]
fn mistakes_are_usage_errors_naming_the_flag() {
    for (args, needles) in [
        (&["--bogus"][..], &["--bogus"][..]),
        (&["--width"], &["--width"]),
        (&["--width", "0"], &["--width", "1 to 16384"]),
        (&["--width", "-3"], &["--width"]),
        (&["--eye", "1,2"], &["--eye", "x,y,z"]),
        (&["--eye", "1,nan,2"], &["--eye"]),
        (&["--fov-y", "180"], &["--fov-y"]),
        (&["--projection", "fisheye"], &["--projection", "standard"]),
        (&["--layers", "0"], &["--layers", "1 to 8"]),
        (&["--min-separation", "-1"], &["--min-separation"]),
        (&["--method", "xyz"], &["--method", "ssao-normal"]),
        (&["--method", "SSAO"], &["--method"]),
        (&["--preset", "extreme"], &["--preset", "ultra"]),
        (&["--resolution", "half"], &["--resolution", "dual"]),
        (&["--radius", "0"], &["--radius", "greater than 0"]),
        (&["--radius", "inf"], &["--radius"]),
        (&["--reference", "-1"], &["--reference"]),
        (&["--reference", "many"], &["--reference"]),
        (&["--cache", ""], &["--cache"]),
        (&["--frames", "0"], &["--frames"]),
        (&["--frames", "1025"], &["--frames", "1024"]),
        (&["--print-plan=yes"], &["--print-plan"]),
        (&["stray"], &["stray"]),
        (&["--frames", "4", "--path", "spiral"], &["--path", "orbit"]),
        (&["--frames", "4", "--path-degrees", "400"], &["--path-degrees"]),
        (
            &["--frames", "4", "--path", "dolly", "--path-fraction", "1"],
            &["--path-fraction"],
        ),
        (
            &["--frames", "4", "--path-fraction", "0.2"],
            &["--path-fraction", "applies to --path dolly"],
        ),
        (
            &["--frames", "4", "--path", "dolly", "--path-degrees", "5"],
            &["--path-degrees", "applies to --path orbit"],
        ),
        (
            &["--frames", "4", "--temporal-weight", "1.5"],
            &["--temporal-weight"],
        ),
        (&["--frames", "4", "--no-temporal=yes"], &["--no-temporal"]),
        (
            &["--frames", "4", "--no-temporal", "--temporal-weight", "0.5"],
            &["contradict"],
        ),
        (&["--path", "orbit"], &["--path needs --frames"]),
        (
            &["--frames", "1", "--no-temporal"],
            &["--no-temporal needs --frames"],
        ),
        (&["--config", "/nonexistent/metrics.json"], &["--config"]),
    ] {
        let text = refusal(args);
        for needle in needles {
            assert!(text.contains(needle), "{args:?}: {needle:?} not in {text}");
        }
    }
}

#[test]
fn help_and_version_exit_zero_and_document_every_flag() {
    for flag in ["--help", "-h", "--version"] {
        let e = run(&["--method", "gtao", flag]).unwrap_err();
        assert_eq!(e.exit_code(), 0, "{flag}");
    }
    let e = run(&["--help"]).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::DisplayHelp);
    let help = e.to_string();
    for flag in [
        "--scene",
        "--width",
        "--height",
        "--eye",
        "--target",
        "--up",
        "--fov-y",
        "--projection",
        "--near",
        "--far",
        "--ortho-height",
        "--layers",
        "--min-separation",
        "--method",
        "--preset",
        "--radius",
        "--resolution",
        "--reference",
        "--cache",
        "--frames",
        "--path",
        "--path-degrees",
        "--path-fraction",
        "--temporal-weight",
        "--no-temporal",
        "--out",
        "--print-plan",
        "--device",
        "--export-gltf",
        "--validation",
        "--config",
    ] {
        assert!(help.contains(flag), "{flag} missing from --help");
    }
    assert!(help.contains("[default: 640]") && help.contains("[default: gtao]"));
}

#[test]
fn a_saved_configuration_runs_again_and_flags_beside_it_override_it() {
    let first = run(&[
        "--scene",
        "halo",
        "--width",
        "96",
        "--frames",
        "3",
        "--path",
        "dolly",
        "--no-temporal",
    ])
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("metrics.json");
    let saved = serde_json::json!({ "scene": "halo", "config": first.flags });
    std::fs::write(&file, saved.to_string()).unwrap();
    let config = file.to_str().unwrap();
    let again = run(&["--config", config]).unwrap();
    assert_eq!(
        Flags {
            config: None,
            ..again.flags.clone()
        },
        first.flags
    );
    assert_eq!(again.ao, first.ao);
    let changed = run(&["--config", config, "--width", "64", "--method", "hbao"]).unwrap();
    assert_eq!((changed.width_px, changed.height_px), (64, 480));
    assert_eq!(changed.ao.method, AoMethod::Hbao);
    assert_eq!(changed.ao.path, CameraPath::Dolly { fraction: 0.1 });
    // Saved values pass the same checks as typed ones.
    std::fs::write(&file, r#"{"config": {"width": 0}}"#).unwrap();
    assert!(refusal(&["--config", config]).contains("--width"));
    std::fs::write(&file, r#"{"config": {"bogus": 1}}"#).unwrap();
    assert!(refusal(&["--config", config]).contains("bogus"));
}
