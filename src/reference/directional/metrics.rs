//! Error of bent-normal and directional-occlusion images against the directional reference.
//!
//! Both compare layer 0's non-sky pixels only. Sums run in f64 in pixel order.

use super::DirectionalImage;
use crate::reference::metrics::nearest_rank;
use crate::reference::MetricsError;
use glam::{DVec3, Vec3};

/// Bent normals are compared only where the reference's k_A is at least this: where nearly
/// every direction is blocked the bent normal is the mean of a handful of rays (or, fully
/// occluded, the normal by convention) and its direction means little.
pub const BENT_NORMAL_MIN_AO: f32 = 0.02;

/// Angle between estimated and reference bent normals over the compared pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BentNormalMetrics {
    /// Mean angle, degrees.
    pub mean_deg: f64,
    /// 95th percentile of the angle, degrees, nearest-rank (an actual pixel's angle).
    pub p95_deg: f64,
    /// Pixels compared: non-sky, reference k_A >= [`BENT_NORMAL_MIN_AO`].
    pub pixels: usize,
}

/// Error of a radiance image (and of a baseline) against the reference's `L_ssdo`, linear
/// RGB, over the non-sky pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SsdoMetrics {
    /// Root-mean-square error over every channel of every compared pixel.
    pub rmse: f64,
    /// `10 log10(peak^2 / MSE)` in dB; `f64::INFINITY` when MSE is 0.
    pub psnr: f64,
    /// [`SsdoMetrics::rmse`] of the baseline image.
    pub rmse_baseline: f64,
    /// [`SsdoMetrics::psnr`] of the baseline image, with the same peak.
    pub psnr_baseline: f64,
    /// The reference's largest channel value over the compared pixels: the PSNR's peak.
    pub peak: f64,
    /// Non-sky pixels compared.
    pub pixels: usize,
}

fn check_size(what: &'static str, len: usize, reference: &DirectionalImage) -> Result<(), MetricsError> {
    let expected = reference.pixel_count();
    if len != expected {
        return Err(MetricsError::EstimateSizeMismatch {
            estimate: what,
            pixels: len,
            reference_pixels: expected,
        });
    }
    Ok(())
}

/// The angle in radians between two non-zero vectors, accurate at 0 and pi (atan2 of the
/// sine and cosine parts, in f64).
fn angle_between(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// [`BentNormalMetrics`] of `estimate` (world-space vectors, row-major, the reference's size;
/// they need not be unit length, only non-zero and finite where compared).
pub fn bent_normal_metrics(
    estimate: &[Vec3],
    reference: &DirectionalImage,
) -> Result<BentNormalMetrics, MetricsError> {
    check_size("bent normal", estimate.len(), reference)?;
    reference.check_lengths()?;
    let mut angles_deg = Vec::with_capacity(estimate.len());
    for (i, &e) in estimate.iter().enumerate() {
        if reference.ao.sky[i] || reference.ao.ao[i] < BENT_NORMAL_MIN_AO {
            continue;
        }
        if !e.is_finite() {
            return Err(MetricsError::NonFiniteEstimate { pixel: i });
        }
        if e == Vec3::ZERO {
            return Err(MetricsError::ZeroDirection { pixel: i });
        }
        let angle = angle_between(e.as_dvec3(), reference.bent_normal[i].as_dvec3());
        angles_deg.push(angle.to_degrees());
    }
    if angles_deg.is_empty() {
        return Err(MetricsError::NoComparablePixels);
    }
    let pixels = angles_deg.len();
    Ok(BentNormalMetrics {
        mean_deg: angles_deg.iter().sum::<f64>() / pixels as f64,
        p95_deg: nearest_rank(&mut angles_deg, 95),
        pixels,
    })
}

/// Mean squared error of `image` against `reference` over every channel of `pixels`.
fn mse(image: &[Vec3], reference: &[Vec3], pixels: &[usize]) -> Result<f64, MetricsError> {
    let mut sum = 0.0f64;
    for &i in pixels {
        if !image[i].is_finite() {
            return Err(MetricsError::NonFiniteEstimate { pixel: i });
        }
        let d = image[i].as_dvec3() - reference[i].as_dvec3();
        sum += d.length_squared();
    }
    Ok(sum / (3 * pixels.len()) as f64)
}

fn psnr(peak: f64, mse: f64) -> f64 {
    if mse > 0.0 {
        10.0 * (peak * peak / mse).log10()
    } else {
        f64::INFINITY
    }
}

/// [`SsdoMetrics`] of `estimate` and `baseline` (linear-RGB radiance, row-major, the
/// reference's size) against the reference's `L_ssdo`. For the baseline pass
/// [`DirectionalImage::baseline`] (the reference's own AO times the open sky) or
/// [`super::ao_baseline`] of the estimated AO that goes with `estimate`.
pub fn ssdo_metrics(
    estimate: &[Vec3],
    baseline: &[Vec3],
    reference: &DirectionalImage,
) -> Result<SsdoMetrics, MetricsError> {
    check_size("radiance", estimate.len(), reference)?;
    check_size("baseline radiance", baseline.len(), reference)?;
    reference.check_lengths()?;
    let pixels: Vec<usize> = (0..estimate.len()).filter(|&i| !reference.ao.sky[i]).collect();
    if pixels.is_empty() {
        return Err(MetricsError::NoComparablePixels);
    }
    let peak = pixels
        .iter()
        .map(|&i| reference.ssdo[i].max_element() as f64)
        .fold(0.0, f64::max);
    let (mse_estimate, mse_baseline) = (
        mse(estimate, &reference.ssdo, &pixels)?,
        mse(baseline, &reference.ssdo, &pixels)?,
    );
    Ok(SsdoMetrics {
        rmse: mse_estimate.sqrt(),
        psnr: psnr(peak, mse_estimate),
        rmse_baseline: mse_baseline.sqrt(),
        psnr_baseline: psnr(peak, mse_baseline),
        peak,
        pixels: pixels.len(),
    })
}
