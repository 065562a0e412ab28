//! Bent normals and SSDO read back from a pipeline, and their errors against the directional
//! reference: what `render --outputs` writes and `bench --outputs` tabulates.

use glam::Vec3;
use layered_ao::camera::Camera;
use layered_ao::pipeline::AoPipeline;
use layered_ao::vk::{Gpu, VkResult};

/// The pipeline's directional images of the last frame, on the host, row 0 at the top.
pub struct DirectionalImages {
    pub width: u32,
    pub height: u32,
    /// World space (the pipeline's are view space); sky 0.
    pub bent_world: Option<Vec<Vec3>>,
    pub ssdo: Option<Vec<Vec3>>,
    pub direct: Option<Vec<Vec3>>,
}

fn rgb(texels: Vec<[f32; 4]>) -> Vec<Vec3> {
    texels.into_iter().map(|t| Vec3::new(t[0], t[1], t[2])).collect()
}

impl DirectionalImages {
    /// Reads what `pipeline` computed; `None` when it computed neither quantity.
    pub fn read(gpu: &Gpu, pipeline: &AoPipeline, camera: &Camera) -> VkResult<Option<Self>> {
        let read =
            |image: Option<&layered_ao::vk::Image>| image.map(|i| gpu.read_image_rgba16f(i, 0)).transpose();
        let bent = read(pipeline.bent_normal_image())?;
        let ssdo = read(pipeline.ssdo_image())?;
        let direct = read(pipeline.direct_light_image())?;
        if bent.is_none() && ssdo.is_none() {
            return Ok(None);
        }
        let desc = pipeline.desc();
        Ok(Some(Self {
            width: desc.width,
            height: desc.height,
            // The zero vector of a sky pixel stays zero.
            bent_world: bent.map(|b| {
                let world_from_view = camera.view_from_world.inverse();
                rgb(b)
                    .into_iter()
                    .map(|v| world_from_view.transform_vector3(v))
                    .collect()
            }),
            ssdo: ssdo.map(rgb),
            direct: direct.map(rgb),
        }))
    }
}

/// Linear radiance to sRGB-encoded 8 bits with the tone map `x / (1 + x)` per channel (no
/// exposure: the scenes' radiance is of order 1).
pub fn tone_map(values: &[Vec3]) -> Vec<u8> {
    values
        .iter()
        .flat_map(|v| v.to_array())
        .map(|x| match x.is_nan() {
            true => 0,
            false => {
                let mapped = (x.max(0.0) / (1.0 + x.max(0.0))).clamp(0.0, 1.0);
                (srgb(mapped) * 255.0).round() as u8
            }
        })
        .collect()
}

/// The sRGB transfer function of a linear value in 0..=1.
fn srgb(linear: f32) -> f32 {
    match linear <= 0.003_130_8 {
        true => 12.92 * linear,
        false => 1.055 * linear.powf(1.0 / 2.4) - 0.055,
    }
}

/// Against the CPU reference (`reference` feature).
#[cfg(feature = "reference")]
pub mod errors {
    use super::*;
    use layered_ao::reference::{
        ao_baseline, bent_normal_metrics, ssdo_metrics, BentNormalMetrics, DirectionalImage, MetricsError,
        SsdoMetrics,
    };

    /// The errors of one run's directional images against the reference.
    pub struct DirectionalErrors {
        pub bent_normal: Option<BentNormalMetrics>,
        pub ssdo: Option<SsdoMetrics>,
        /// The AO-only baseline `rho / pi k_A E_open(n)` of the run's own k_A.
        pub baseline: Vec<Vec3>,
        /// Pixels the reference sees a surface in but the G-buffer's layer 0 does not (edge
        /// pixels; the bent normal compared there is the reference's normal, the radiance 0).
        pub sky_mismatch_px: usize,
    }

    /// The errors of `images` (with `ao`, the same run's k_A, for the baseline) against
    /// `reference`.
    pub fn errors(
        images: &DirectionalImages,
        ao: &[f32],
        reference: &DirectionalImage,
    ) -> Result<DirectionalErrors, MetricsError> {
        let baseline = ao_baseline(ao, reference)?;
        let sky = reference.sky();
        let mut sky_mismatch_px = 0;
        let bent_normal = match &images.bent_world {
            None => None,
            Some(b) => {
                let estimate: Vec<Vec3> = b
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| match (sky[i], v == Vec3::ZERO) {
                        (false, true) => {
                            sky_mismatch_px += 1;
                            reference.normal[i]
                        }
                        _ => v,
                    })
                    .collect();
                Some(bent_normal_metrics(&estimate, reference)?)
            }
        };
        let ssdo = match &images.ssdo {
            None => None,
            Some(s) => Some(ssdo_metrics(s, &baseline, reference)?),
        };
        Ok(DirectionalErrors {
            bent_normal,
            ssdo,
            baseline,
            sky_mismatch_px,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tone_map_maps_black_one_huge_negative_and_nan_as_defined() {
        let out = tone_map(&[Vec3::new(0.0, 1.0, 1e9), Vec3::new(-1.0, f32::NAN, 0.25)]);
        // 1 maps to 0.5 linear, sRGB 0.7354 -> 188; huge to 255; negative and NaN to 0.
        assert_eq!(out, vec![0, 188, 255, 0, 0, srgb_u8(0.2)]);
    }

    fn srgb_u8(linear: f32) -> u8 {
        (srgb(linear) * 255.0).round() as u8
    }
}
