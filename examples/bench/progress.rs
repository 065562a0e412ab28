//! How long the sweep will take, said before it starts, and its progress while it runs: one
//! live bar on a terminal, a plain line every [`LINE_EVERY`] otherwise (a log).
//!
//! Work is counted in estimated seconds (references and configurations by the [`CostModel`]:
//! the previous run's measured costs, else the dev machine's), so the remaining time follows
//! how fast the estimate is being worked off: a slower or faster machine than the model's
//! corrects it within the first items.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// What the sweep's time is estimated from: seconds per ray of a reference and per pixel
/// and frame of a configuration (its AO frames, its share of the floor's and the peel's).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CostModel {
    pub s_per_ray: f64,
    pub s_per_pixel_frame: f64,
    /// Where the numbers come from: `previous run` or `built in`.
    #[serde(skip_deserializing, default = "built_in")]
    pub source: &'static str,
}

fn built_in() -> &'static str {
    "built in"
}

impl CostModel {
    /// Measured by the main job on the 2-core dev machine under lavapipe (`bash scripts/run`
    /// with its defaults from a fresh clone, cold cache, otherwise idle: 8 references of 256
    /// rays and 256 configurations of 6 frames at 320x240 in 2 min 20 s). A loaded machine is
    /// slower (the same run took 12 min 22 s at load average 17 to 21), and the next run in
    /// the same output directory estimates from its predecessor's own costs.
    pub const BUILT_IN: CostModel = CostModel {
        s_per_ray: 2.08e-8,
        s_per_pixel_frame: 1.16e-6,
        source: "built in",
    };

    /// The costs measured by the run whose results.json is in `out`, else [`Self::BUILT_IN`].
    pub fn previous_or_built_in(out: &std::path::Path) -> CostModel {
        let read = || -> Option<CostModel> {
            let text = std::fs::read_to_string(out.join("results.json")).ok()?;
            let value: serde_json::Value = serde_json::from_str(&text).ok()?;
            let model: CostModel = serde_json::from_value(value.get("cost_model")?.clone()).ok()?;
            let sane = |x: f64| x.is_finite() && x > 0.0;
            (sane(model.s_per_ray) && sane(model.s_per_pixel_frame)).then_some(CostModel {
                source: "previous run",
                ..model
            })
        };
        read().unwrap_or(Self::BUILT_IN)
    }

    /// Estimated seconds of one reference of `pixels` pixels and `rays` rays each.
    pub fn reference_s(&self, pixels: u64, rays: u32) -> f64 {
        pixels as f64 * f64::from(1 + rays) * self.s_per_ray
    }

    /// Estimated seconds of one configuration at `pixels` pixels with `frames` frames in all.
    pub fn config_s(&self, pixels: u64, frames: usize) -> f64 {
        pixels as f64 * frames as f64 * self.s_per_pixel_frame
    }

    /// This run's own costs: `reference_s` seconds for `rays` rays, `configs_s` for
    /// `pixel_frames` pixels times frames over all configurations.
    pub fn measured(reference: Option<(f64, f64)>, configs: (f64, f64), fallback: &CostModel) -> CostModel {
        let per = |(s, n): (f64, f64)| (n > 0.0 && s > 0.0).then(|| s / n);
        CostModel {
            s_per_ray: reference.and_then(per).unwrap_or(fallback.s_per_ray),
            s_per_pixel_frame: per(configs).unwrap_or(fallback.s_per_pixel_frame),
            source: "this run",
        }
    }
}

/// How often a log gets a progress line.
pub const LINE_EVERY: Duration = Duration::from_secs(10);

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
