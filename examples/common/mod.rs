//! What the examples share: value parsers for the flags they have in common (so a flag reads
//! and fails alike everywhere), `--config FILE` (a configuration saved by an earlier run, with
//! the flags given beside it overriding it), the run's provenance for the files they write, and
//! JSON and CSV output with errors that name the file.
#![allow(dead_code)] // each example uses a part

pub mod config;
pub mod directional;
pub mod files;
pub mod values;

use layered_ao::vk::Gpu;
use serde::Serialize;
use std::process::ExitCode;

/// Ends a tool whose command line clap refused: help and version on stdout with status 0,
/// mistakes on stderr with status 2 (clap's own codes).
pub fn usage_exit(e: clap::Error) -> ExitCode {
    let _ = e.print();
    ExitCode::from(e.exit_code().clamp(0, 255) as u8)
}

/// Where a result came from: the crate's version, the commit when known, the device and driver,
/// and when (UTC, ISO 8601).
#[derive(Clone, Debug, Serialize)]
pub struct Provenance {
    pub crate_version: &'static str,
    /// `git rev-parse --short HEAD` of the crate's checkout at run time; absent outside one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub git_commit: Option<String>,
    pub device: String,
    /// The driver's own name and version; `null` where the instance cannot ask.
    pub driver: Option<String>,
    pub date: String,
}

impl Provenance {
    pub fn new(gpu: &Gpu) -> Self {
        Self {
            crate_version: env!("CARGO_PKG_VERSION"),
            git_commit: git_commit(),
            device: gpu.device_name().to_string(),
            driver: gpu.driver_info(),
            date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        }
    }
}

/// The short hash of the checkout the example was built from, if git answers for it.
fn git_commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .arg("-C")
        .arg(env!("CARGO_MANIFEST_DIR"))
        .args(["rev-parse", "--short", "HEAD"])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    let hash = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (out.status.success() && !hash.is_empty()).then_some(hash)
}
