//! Measuring GPU work the way DESIGN.md §10 asks: warm-up runs first, then the median of the
//! timed runs (medians, because a shared machine's noise is one-sided and bursty).
//!
//! [`measure`] repeats a whole run (allocation, submission, wait) per frame; [`record_frames`]
//! records every frame into one command buffer, each in its own timestamp region, so a
//! benchmark pays the host's submission and allocation costs once per configuration while the
//! median is still one of per-frame GPU times.

use crate::vk::{Gpu, GpuTimer, Recorder, VkError};

/// Warm-up runs before timing: the first runs pay for pipeline compilation, allocation and cold
/// caches (on lavapipe the first dispatch of a kernel is several times slower).
pub const WARMUP_FRAMES: usize = 3;
/// Timed runs; the median of 20 is stable to a few percent on the project's 2-core machines.
pub const TIMED_FRAMES: usize = 20;

/// The median (mean of the two middle values for an even count); NaN for no values.
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Runs `run` `warmup` times untimed and `frames` times timed; `run` returns its result and
/// its GPU milliseconds. Gives the last result and the median time. Each result is dropped
/// before the next run, so only one is alive at a time.
pub fn measure<T, E>(
    warmup: usize,
    frames: usize,
    mut run: impl FnMut() -> Result<(T, f64), E>,
) -> Result<(T, f64), E> {
    for _ in 0..warmup {
        drop(run()?);
    }
    let (mut last, first_ms) = run()?;
    let mut times_ms = vec![first_ms];
    for _ in 1..frames {
        drop(last);
        let (value, ms) = run()?;
        last = value;
        times_ms.push(ms);
    }
    Ok((last, median(&times_ms)))
}

/// Records `warmup + frames` frames with `record` (given the frame's index) into one
/// submission, each frame between its own pair of timestamps, waits once, and returns the
/// median GPU milliseconds of the timed frames (the warm-up frames are recorded first and not
/// counted). `record` returns its own error type; a failure of recording or of the submission
/// comes back as `E` through `From<VkError>`.
///
/// Each region ends behind an execution barrier (`Recorder::end_region`), so a frame's work
/// cannot overlap the next frame's and the per-frame times stay separable.
pub fn record_frames<E: From<VkError>>(
    gpu: &Gpu,
    warmup: usize,
    frames: usize,
    mut record: impl FnMut(&mut Recorder<'_>, usize) -> Result<(), E>,
) -> Result<f64, E> {
    let total = warmup + frames.max(1);
    let timer = GpuTimer::new(gpu, total as u32)?;
    // Recording stops at the first refusal; what was recorded is still submitted (see
    // `Gpu::submit_with`).
    gpu.submit_with(|rec| {
        for frame in 0..total {
            rec.begin_region(&timer, "frame")?;
            record(rec, frame)?;
            rec.end_region(&timer, "frame")?;
        }
        Ok::<(), E>(())
    })?;
    let times_ms: Vec<f64> = timer.read()?.iter().skip(warmup).map(|t| t.ms).collect();
    Ok(median(&times_ms))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_empty() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
        assert_eq!(median(&[f64::NAN, 5.0]), 5.0);
    }

    #[test]
    fn measure_runs_warmup_plus_frames_and_keeps_the_last() {
        let mut calls = 0;
        let (last, ms) = measure::<_, ()>(2, 5, || {
            calls += 1;
            Ok((calls, calls as f64))
        })
        .unwrap_or((0, 0.0));
        assert_eq!(calls, 7);
        assert_eq!(last, 7);
        // Timed runs were 3..=7.
        assert_eq!(ms, 5.0);
    }
}
