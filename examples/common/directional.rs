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
