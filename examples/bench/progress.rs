//! How long the sweep will take, said before it starts, and its progress while it runs: one
//! live bar on a terminal, a plain line every [`LINE_EVERY`] otherwise (a log).
//!
//! Work is counted in estimated seconds (references and configurations by the cost model
//! below), so the remaining time follows how fast the estimate is being worked off: a slower
//! or faster machine than the model's corrects it within the first items.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Seconds of the cost model, measured with the main job on the 2-core dev machine under
/// lavapipe (`bench` with its defaults, cold cache): a reference costs this per ray cast...
pub const REFERENCE_S_PER_RAY: f64 = 1.0 / 9.0e6;
/// ...and a configuration this much per pixel and frame (its AO frames and its floor's)...
pub const CONFIG_S_PER_PIXEL_FRAME: f64 = 2.0e-8;
/// ...plus this once (pipeline creation, readback, error metrics).
pub const CONFIG_S_FIXED: f64 = 0.05;

/// How often a log gets a progress line.
pub const LINE_EVERY: Duration = Duration::from_secs(10);

/// Estimated seconds of one reference of `pixels` pixels and `rays` rays each.
pub fn reference_s(pixels: u64, rays: u32) -> f64 {
    pixels as f64 * (1 + rays) as f64 * REFERENCE_S_PER_RAY
}

/// Estimated seconds of one configuration at `pixels` pixels with `frames` frames in all.
pub fn config_s(pixels: u64, frames: usize) -> f64 {
    CONFIG_S_FIXED + pixels as f64 * frames as f64 * 2.0 * CONFIG_S_PER_PIXEL_FRAME
}

/// `1m05s`, `42s`.
pub fn duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match s {
        0..=59 => format!("{s}s"),
        _ => format!("{}m{:02}s", s / 60, s % 60),
    }
}

pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    start: Instant,
    last_line: Instant,
    estimate_s: f64,
    done_s: f64,
    configs_done: u64,
    configs: u64,
}

impl Progress {
    /// `estimate_s`: the whole sweep's estimated seconds; `configs`: its configurations.
    pub fn new(estimate_s: f64, configs: u64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            // Positions are estimated milliseconds; the message says which configuration.
            let bar = indicatif::ProgressBar::new((estimate_s * 1e3).max(1.0) as u64);
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("{bar:40} {msg}, {elapsed} elapsed, about {eta} left")
            {
                bar.set_style(style);
            }
            bar
        });
        let now = Instant::now();
        Self {
            bar,
            start: now,
            last_line: now,
            estimate_s,
            done_s: 0.0,
            configs_done: 0,
            configs,
        }
    }

    /// Whether a live bar shows (a terminal); else the log gets plain lines.
    pub fn is_live(&self) -> bool {
        self.bar.is_some()
    }

    /// Says what is being worked on (a reference, a scene).
    pub fn working_on(&self, what: &str) {
        if let Some(bar) = &self.bar {
            bar.set_message(format!(
                "{}/{} configurations, {what}",
                self.configs_done, self.configs
            ));
        }
    }

    /// `estimate_s` of the estimate is done; `config` when it was a configuration.
    pub fn advance(&mut self, estimate_s: f64, config: bool) {
        self.done_s += estimate_s;
        self.configs_done += u64::from(config);
        if let Some(bar) = &self.bar {
            bar.set_position((self.done_s * 1e3) as u64);
            bar.set_message(format!("{}/{} configurations", self.configs_done, self.configs));
        } else if self.last_line.elapsed() >= LINE_EVERY {
            self.last_line = Instant::now();
            let elapsed = self.start.elapsed().as_secs_f64();
            let left = elapsed * (self.estimate_s - self.done_s).max(0.0) / self.done_s.max(1e-9);
            eprintln!(
                "bench: {}/{} configurations, {} elapsed, about {} left",
                self.configs_done,
                self.configs,
                duration(elapsed),
                duration(left)
            );
        }
    }

    /// Clears the bar; returns the sweep's wall-clock seconds.
    pub fn finish(self) -> f64 {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
        self.start.elapsed().as_secs_f64()
    }
}
