//! Every example tool's command line as a user meets it: `--help` and `--version` print to
//! stdout and exit 0, an unknown flag exits 2 with the flag named on stderr.

use std::process::{Command, Output};

const EXAMPLES: [&str; 6] = [
    "render",
    "bench",
    "generators",
    "dualcost",
    "raybench",
    "integrate",
];

/// Runs `example` with `args` through cargo, in the tests' profile (the library build is reused).
fn run(example: &str, args: &[&str]) -> Output {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    Command::new(cargo)
        .args(["run", "--quiet", "--all-features", "--example", example, "--"])
        .args(args)
        .output()
        .expect("cargo runs")
}

#[test]
fn help_and_version_exit_zero_on_stdout_and_unknown_flags_exit_two_naming_the_flag() {
    for example in EXAMPLES {
        let help = run(example, &["--help"]);
        let stdout = String::from_utf8_lossy(&help.stdout);
        assert_eq!(help.status.code(), Some(0), "{example} --help: {help:?}");
        assert!(
            stdout.contains("Usage:"),
            "{example} --help prints its usage on stdout: {stdout}"
        );

        let version = run(example, &["--version"]);
        assert_eq!(version.status.code(), Some(0), "{example} --version: {version:?}");
        assert!(
            String::from_utf8_lossy(&version.stdout).contains(env!("CARGO_PKG_VERSION")),
            "{example} --version names the crate version"
        );

        let wrong = run(example, &["--no-such-flag"]);
        let stderr = String::from_utf8_lossy(&wrong.stderr);
        assert_eq!(
            wrong.status.code(),
            Some(2),
            "{example} --no-such-flag: {wrong:?}"
        );
        assert!(
            stderr.contains("--no-such-flag"),
            "{example} names the flag: {stderr}"
        );
    }
}
