//! Error of an AO image against the reference, over the reference's non-sky pixels of
//! layer 0.

use super::ReferenceImage;
use std::fmt;

/// Relative view-depth jump between 4-neighbours that makes a depth discontinuity: 5%, the
/// project's definition of the edge band.
pub const EDGE_DEPTH_JUMP: f32 = 0.05;
/// Pixels within this Chebyshev distance of a discontinuity form the edge band.
pub const EDGE_BAND_PX: usize = 2;

/// Error statistics of `ao - reference` over the comparable (non-sky) pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorMetrics {
    /// Non-sky pixels compared.
    pub pixels: usize,
    pub rmse: f64,
    pub mae: f64,
    /// Mean signed error `mean(ao - reference)`: negative = too dark (over-occluded).
    pub bias: f64,
    /// `10 log10(1 / MSE)` in dB (AO has peak value 1); `f64::INFINITY` when MSE is 0.
    pub psnr: f64,
    /// 95th percentile of `|ao - reference|`, nearest-rank: the `ceil(0.95 n)`-th smallest
    /// value (an actual error value, never interpolated).
    pub p95: f64,
    /// RMSE over the edge band: non-sky pixels within 2 px (Chebyshev) of a depth
    /// discontinuity, i.e. a 4-neighbour pair whose view depths differ by more than 5% of the
    /// nearer one, or a sky/non-sky pair. `None` when the band is empty.
    pub edge_rmse: Option<f64>,
    /// Pixels in the edge band.
    pub edge_pixels: usize,
}

/// Why metrics could not be computed.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum MetricsError {
    /// The AO image has a different number of pixels than the reference.
    SizeMismatch {
        ao_pixels: usize,
        reference_pixels: usize,
    },
    /// The reference's own arrays disagree with its width and height.
    MalformedReference {
        field: &'static str,
        len: usize,
        expected: usize,
    },
    /// Every pixel is sky: there is nothing to compare.
    NoComparablePixels,
    /// The AO image holds a NaN or infinity at a compared pixel.
    NonFiniteAo { pixel: usize },
    /// A heat-map scale that is not a positive finite number.
    InvalidScale { scale: f32 },
    /// A bent-normal or radiance image has a different number of pixels than the reference.
    EstimateSizeMismatch {
        estimate: &'static str,
        pixels: usize,
        reference_pixels: usize,
    },
    /// A bent-normal or radiance estimate holds a NaN or infinity at a compared pixel.
    NonFiniteEstimate { pixel: usize },
    /// A bent-normal estimate is the zero vector at a compared pixel: it has no direction.
    ZeroDirection { pixel: usize },
}

impl fmt::Display for MetricsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::SizeMismatch {
                ao_pixels,
                reference_pixels,
            } => write!(
                f,
                "AO image has {ao_pixels} pixels, the reference {reference_pixels}"
            ),
            Self::MalformedReference { field, len, expected } => write!(
                f,
                "reference field `{field}` has {len} entries, expected {expected}"
            ),
            Self::NoComparablePixels => write!(f, "every pixel is sky: nothing to compare"),
            Self::NonFiniteAo { pixel } => write!(f, "AO value at pixel {pixel} is not finite"),
            Self::InvalidScale { scale } => {
                write!(f, "heat-map scale must be positive and finite, got {scale}")
            }
            Self::EstimateSizeMismatch {
                estimate,
                pixels,
                reference_pixels,
            } => write!(
                f,
                "{estimate} image has {pixels} pixels, the reference {reference_pixels}"
            ),
            Self::NonFiniteEstimate { pixel } => write!(f, "estimate at pixel {pixel} is not finite"),
            Self::ZeroDirection { pixel } => {
                write!(f, "bent-normal estimate at pixel {pixel} is the zero vector")
            }
        }
    }
}

impl std::error::Error for MetricsError {}

/// Checks that `ao` and the reference's arrays all have width x height entries.
pub(crate) fn check_sizes(ao: &[f32], reference: &ReferenceImage) -> Result<usize, MetricsError> {
    let expected = reference.width as usize * reference.height as usize;
    let fields = [
        ("ao", reference.ao.len()),
        ("sky", reference.sky.len()),
        ("view_depth", reference.view_depth.len()),
    ];
    for (field, len) in fields {
        if len != expected {
            return Err(MetricsError::MalformedReference { field, len, expected });
        }
    }
    if ao.len() != expected {
        return Err(MetricsError::SizeMismatch {
            ao_pixels: ao.len(),
            reference_pixels: expected,
        });
    }
    Ok(expected)
}

/// Computes [`ErrorMetrics`] of `ao` (row-major, same size as the reference) against the
/// reference's k over its non-sky pixels. Sums run in f64 in pixel order.
pub fn error_metrics(ao: &[f32], reference: &ReferenceImage) -> Result<ErrorMetrics, MetricsError> {
    check_sizes(ao, reference)?;
    let band = edge_band(reference);
    let mut abs_errors = Vec::with_capacity(ao.len());
    let (mut sum, mut sum_sq, mut edge_sq, mut edge_pixels) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    for (i, (&a, &r)) in ao.iter().zip(&reference.ao).enumerate() {
        if reference.sky[i] {
            continue;
        }
        if !a.is_finite() {
            return Err(MetricsError::NonFiniteAo { pixel: i });
        }
        let e = a as f64 - r as f64;
        sum += e;
        sum_sq += e * e;
        abs_errors.push(e.abs());
        if band[i] {
            edge_sq += e * e;
            edge_pixels += 1;
        }
    }
    let n = abs_errors.len();
    if n == 0 {
        return Err(MetricsError::NoComparablePixels);
    }
    let mse = sum_sq / n as f64;
    Ok(ErrorMetrics {
        pixels: n,
        rmse: mse.sqrt(),
        mae: abs_errors.iter().sum::<f64>() / n as f64,
        bias: sum / n as f64,
        psnr: if mse > 0.0 {
            10.0 * (1.0 / mse).log10()
        } else {
            f64::INFINITY
        },
        p95: nearest_rank(&mut abs_errors, 95),
        edge_rmse: (edge_pixels > 0).then(|| (edge_sq / edge_pixels as f64).sqrt()),
        edge_pixels,
    })
}

/// The nearest-rank `percent`-th percentile of a non-empty list: its `ceil(percent/100 * n)`-th
/// smallest entry.
pub(crate) fn nearest_rank(values: &mut [f64], percent: usize) -> f64 {
    values.sort_by(f64::total_cmp);
    let rank = (percent * values.len()).div_ceil(100).max(1);
    values[rank - 1]
}

/// Whether a 4-neighbour pair is a depth discontinuity (see [`ErrorMetrics::edge_rmse`]).
fn discontinuous(sky_a: bool, depth_a: f32, sky_b: bool, depth_b: f32) -> bool {
    match (sky_a, sky_b) {
        (true, true) => false,
        (false, false) => (depth_a - depth_b).abs() > EDGE_DEPTH_JUMP * depth_a.min(depth_b),
        _ => true,
    }
}

/// Non-sky pixels within [`EDGE_BAND_PX`] (Chebyshev) of a depth discontinuity. Both pixels
/// of a discontinuous pair count as on the discontinuity. The reference's arrays must have
/// width x height entries (see `check_sizes`).
pub fn edge_band(reference: &ReferenceImage) -> Vec<bool> {
    let (w, h) = (reference.width as usize, reference.height as usize);
    let (sky, depth) = (&reference.sky, &reference.view_depth);
    let mut on_edge = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            for j in [(x + 1 < w).then(|| i + 1), (y + 1 < h).then(|| i + w)]
                .into_iter()
                .flatten()
            {
                if discontinuous(sky[i], depth[i], sky[j], depth[j]) {
                    on_edge[i] = true;
                    on_edge[j] = true;
                }
            }
        }
    }
    // A square (Chebyshev) dilation is separable: dilate rows, then columns.
    let r = EDGE_BAND_PX;
    let mut rows = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            rows[y * w + x] = (x.saturating_sub(r)..(x + r + 1).min(w)).any(|k| on_edge[y * w + k]);
        }
    }
    let mut band = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let near = (y.saturating_sub(r)..(y + r + 1).min(h)).any(|k| rows[k * w + x]);
            band[y * w + x] = near && !sky[y * w + x];
        }
    }
    band
}

/// Whether an RMSE is too small to mean anything against this reference: below twice its
/// mean standard error, the reference's own noise dominates the comparison.
pub fn rmse_below_noise_floor(rmse: f64, mean_stderr: f64) -> bool {
    rmse < 2.0 * mean_stderr
}

/// A warning for reports when [`rmse_below_noise_floor`] holds, `None` otherwise.
pub fn noise_floor_warning(rmse: f64, mean_stderr: f64) -> Option<String> {
    rmse_below_noise_floor(rmse, mean_stderr).then(|| {
        format!(
            "RMSE {rmse:.5} is below twice the reference's mean standard error \
             ({mean_stderr:.5}): the reference's noise dominates, so the comparison is not \
             meaningful; raise the reference's rays per pixel (4x the rays halves the noise)"
        )
    })
}
