//! The AO-only baseline that directional occlusion is measured against: ambient occlusion
//! times the unoccluded sky, `L_ao(x) = rho_x / pi * k_A(x) * E_open(n)`. It knows where the
//! sky is blocked (k_A) but not from which side, nor that blocked directions bounce light.

use super::DirectionalImage;
use crate::lighting::Lighting;
use crate::reference::MetricsError;
use glam::Vec3;
use std::f32::consts::PI;

/// `L_ao` of one surface point of albedo `albedo`, unit normal `normal` and AO `ao`
/// ([`Lighting::open_sky_irradiance`] is the closed-form `E_open`).
pub fn ao_baseline_radiance(albedo: Vec3, ao: f32, normal: Vec3, lighting: &Lighting) -> Vec3 {
    albedo / PI * ao * lighting.open_sky_irradiance(normal)
}

/// The baseline image of any AO image `ao` (the reference's own k_A, or an estimate such as
/// a GPU kernel's), with the reference's normals, albedos and lighting, so that the only
/// difference from [`DirectionalImage::baseline`] is the AO; sky pixels are 0. `ao` is
/// row-major with the reference's size.
pub fn ao_baseline(ao: &[f32], reference: &DirectionalImage) -> Result<Vec<Vec3>, MetricsError> {
    let expected = reference.pixel_count();
    if ao.len() != expected {
        return Err(MetricsError::SizeMismatch {
            ao_pixels: ao.len(),
            reference_pixels: expected,
        });
    }
    reference.check_lengths()?;
    let lighting = &reference.settings.lighting;
    (0..expected)
        .map(|i| {
            if reference.ao.sky[i] {
                return Ok(Vec3::ZERO);
            }
            if !ao[i].is_finite() {
                return Err(MetricsError::NonFiniteAo { pixel: i });
            }
            Ok(ao_baseline_radiance(
                reference.albedo[i],
                ao[i],
                reference.normal[i],
                lighting,
            ))
        })
        .collect()
}
