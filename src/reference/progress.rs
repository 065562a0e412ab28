//! Row progress on stderr, drawn only when stderr is a terminal (CI logs and pipes stay clean).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

/// Counts finished rows; a no-op when stderr is not a terminal.
pub(crate) struct Rows(Option<ProgressBar>);

impl Rows {
    /// `label` names what is computed, at the start of the line.
    pub fn new(label: &str, rows: u32) -> Self {
        if !std::io::stderr().is_terminal() {
            return Self(None);
        }
        let style = ProgressStyle::with_template(&format!(
            "{label} {{bar:40}} {{pos}}/{{len}} rows, {{elapsed}} elapsed, {{eta}} left"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        Self(Some(ProgressBar::new(rows as u64).with_style(style)))
    }

    pub fn row_done(&self) {
        if let Some(bar) = &self.0 {
            bar.inc(1);
        }
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.0 {
            bar.finish_and_clear();
        }
    }
}
