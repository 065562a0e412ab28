//! A signed error heat map for eyeballing where a method is wrong.

use super::metrics::{check_sizes, MetricsError};
use super::ReferenceImage;

/// The default saturation of [`error_heatmap_rgba8`]: 0.25 of AO. Typical SSAO errors are a
/// few hundredths, halos and missing contact shadows reach a few tenths; 0.25 keeps both
/// readable without saturating the small ones to white.
pub const DEFAULT_HEATMAP_SCALE: f32 = 0.25;

/// RGBA8 heat map of `ao - reference`, row-major like the images, 4 bytes per pixel.
///
/// - Over-occlusion (`ao < reference`, the method is too dark): white fading to **red**.
/// - Under-occlusion (`ao > reference`, too bright, e.g. a missing contact shadow): white
///   fading to **blue**.
/// - Zero error is white; the colour saturates at `|ao - reference| = scale` (AO units, use
///   [`DEFAULT_HEATMAP_SCALE`] unless a report says otherwise); the ramp is linear in between.
/// - Sky pixels are black; a NaN AO value is shown as saturated magenta so it cannot hide.
///
/// Alpha is always 255.
pub fn error_heatmap_rgba8(
    ao: &[f32],
    reference: &ReferenceImage,
    scale: f32,
) -> Result<Vec<u8>, MetricsError> {
    check_sizes(ao, reference)?;
    if !(scale > 0.0 && scale.is_finite()) {
        return Err(MetricsError::InvalidScale { scale });
    }
    let mut out = Vec::with_capacity(4 * ao.len());
    for (i, (&a, &r)) in ao.iter().zip(&reference.ao).enumerate() {
        let rgb = if reference.sky[i] {
            [0, 0, 0]
        } else {
            signed_color((a - r) / scale)
        };
        out.extend_from_slice(&[rgb[0], rgb[1], rgb[2], 255]);
    }
    Ok(out)
}

/// Colour of a scaled error `s` (saturating at |s| = 1).
fn signed_color(s: f32) -> [u8; 3] {
    if s.is_nan() {
        return [255, 0, 255];
    }
    let fade = (255.0 * (1.0 - s.abs().min(1.0))).round() as u8;
    if s < 0.0 {
        [255, fade, fade]
    } else {
        [fade, fade, 255]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(ao: Vec<f32>, sky: Vec<bool>) -> ReferenceImage {
        let n = ao.len();
        ReferenceImage {
            width: n as u32,
            height: 1,
            ao,
            sky,
            view_depth: vec![1.0; n],
            stderr: vec![0.0; n],
            mean_stderr: 0.0,
            rays_cast: 0,
            seconds: 0.0,
            rays_per_second: 0.0,
        }
    }

    #[test]
    fn colours_follow_the_sign_and_saturate_at_the_scale() {
        let r = reference(vec![0.5; 6], vec![false, false, false, false, false, true]);
        let ao = [0.5, 0.0, 1.0, 0.375, 0.625, 0.2];
        let img = error_heatmap_rgba8(&ao, &r, 0.25).unwrap();
        let px = |i: usize| [img[4 * i], img[4 * i + 1], img[4 * i + 2], img[4 * i + 3]];
        assert_eq!(px(0), [255, 255, 255, 255]);
        assert_eq!(px(1), [255, 0, 0, 255], "too dark, saturated");
        assert_eq!(px(2), [0, 0, 255, 255], "too bright, saturated");
        assert_eq!(px(3), [255, 128, 128, 255], "half of the scale too dark");
        assert_eq!(px(4), [128, 128, 255, 255]);
        assert_eq!(px(5), [0, 0, 0, 255], "sky");
        assert!(matches!(
            error_heatmap_rgba8(&ao, &r, 0.0),
            Err(MetricsError::InvalidScale { .. })
        ));
        assert!(matches!(
            error_heatmap_rgba8(&ao[..2], &r, 0.25),
            Err(MetricsError::SizeMismatch { .. })
        ));
    }
}
