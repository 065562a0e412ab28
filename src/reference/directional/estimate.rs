//! The per-pixel estimator of the directional references. It rides on k_A's rays
//! ([`Integrator::cast`]): each cosine-weighted direction w, with its occlusion decision v,
//! adds to every estimate at once.
//!
//! With the cosine-weighted density p(w) = cos(theta) / pi, `Integral f(w) cos(theta) dw =
//! pi E[f(w)]`, so over the N rays:
//!
//! - bent normal: normalize(sum of v w) (the factor pi does not change a direction);
//! - E_sky = pi mean(v L_sky(w)); E_bounce = pi mean((1 - v) L_direct(h(w)));
//! - L_ssdo = rho / pi (E_sky + E_bounce) = rho mean(v L_sky + (1 - v) L_direct).
//!
//! Standard errors are those of a mean of N independent samples, sqrt(variance / N), with
//! the sample variance, like k_A's binomial error: for the stratified directions the
//! reference uses they overstate the actual error (in the tests, by a factor of five or more). The two integrands never overlap (v (1 - v) = 0), so the
//! variance of their sum needs no cross term.

use super::super::integrate::{Integrator, PixelResult};
use crate::lighting::Lighting;
use crate::raycast::Hit;
use crate::scene::FlatMesh;
use glam::{DVec3, Vec3};
use std::f64::consts::PI;

/// What the estimator needs besides the rays: the albedo and the light.
pub(crate) struct Shading<'a> {
    pub mesh: &'a FlatMesh,
    pub lighting: &'a Lighting,
}

impl Shading<'_> {
    /// The albedo at a hit, interpolated from the triangle's vertex albedos (constant per mesh
    /// in practice, and then returned exactly). The caster was checked to be built from this mesh,
    /// so the triangle exists; the default albedo stands in if it ever does not.
    fn albedo(&self, hit: &Hit) -> Vec3 {
        let Some(corners) = self.mesh.indices.get(3 * hit.triangle..3 * hit.triangle + 3) else {
            return crate::scene::Mesh::DEFAULT_ALBEDO;
        };
        let [a0, a1, a2] = [corners[0], corners[1], corners[2]].map(|v| self.mesh.albedo_at(v as usize));
        if a0 == a1 && a1 == a2 {
            // The usual case; the weighted sum would round it.
            return a0;
        }
        let (u, v) = (hit.bary.x, hit.bary.y);
        a0 * (1.0 - u - v) + a1 * u + a2 * v
    }

    /// `L_direct` of a secondary hit seen along `w`: its shading normal is flipped to face the
    /// ray's origin, by the rule the primary hit's normal faces the camera.
    fn direct_seen_along(&self, hit: &Hit, w: Vec3) -> Vec3 {
        let normal = if hit.shading_normal.dot(-w) < 0.0 {
            -hit.shading_normal
        } else {
            hit.shading_normal
        };
        self.lighting.direct_radiance(self.albedo(hit), normal)
    }
}

/// One pixel's directional estimates (zero for sky).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct DirectionalPixel {
    pub normal: Vec3,
    pub albedo: Vec3,
    pub bent_normal: Vec3,
    pub bent_normal_stderr_rad: f32,
    pub sky_irradiance: Vec3,
    pub sky_irradiance_stderr: Vec3,
    pub bounce_irradiance: Vec3,
    pub bounce_irradiance_stderr: Vec3,
    pub ssdo: Vec3,
    pub ssdo_stderr: Vec3,
    pub baseline: Vec3,
    pub direct: Vec3,
    /// Occluded rays for which the nearest-hit query found no surface (see
    /// [`super::DirectionalImage::unresolved_bounce_rays`]).
    pub unresolved: u64,
}

/// Running sums over one pixel's rays, in f64 and in ray order (deterministic).
#[derive(Default)]
struct Sums {
    /// Sum of v w.
    open_dir: DVec3,
    /// Sum of v w w^T: xx, yy, zz, xy, xz, yz.
    open_dir_sq: [f64; 6],
    /// Sums of v L_sky(w) and its square, per channel.
    sky: DVec3,
    sky_sq: DVec3,
    /// Sums of (1 - v) L_direct(h) and its square, per channel.
    bounce: DVec3,
    bounce_sq: DVec3,
    unresolved: u64,
}

impl Sums {
    fn add_open(&mut self, w: Vec3, sky: Vec3) {
        let w = w.as_dvec3();
        self.open_dir += w;
        let q = &mut self.open_dir_sq;
        q[0] += w.x * w.x;
        q[1] += w.y * w.y;
        q[2] += w.z * w.z;
        q[3] += w.x * w.y;
        q[4] += w.x * w.z;
        q[5] += w.y * w.z;
        let l = sky.as_dvec3();
        self.sky += l;
        self.sky_sq += l * l;
    }

    fn add_bounce(&mut self, direct: Vec3) {
        let l = direct.as_dvec3();
        self.bounce += l;
        self.bounce_sq += l * l;
    }

    /// `b^T M b` for the symmetric matrix whose upper triangle `open_dir_sq` holds.
    fn quadratic_form(&self, b: DVec3) -> f64 {
        let q = &self.open_dir_sq;
        q[0] * b.x * b.x
            + q[1] * b.y * b.y
            + q[2] * b.z * b.z
            + 2.0 * (q[3] * b.x * b.y + q[4] * b.x * b.z + q[5] * b.y * b.z)
    }
}

/// sqrt(max(0, mean of squares - square of mean) / n), per channel.
fn stderr_of_mean(sum: DVec3, sum_sq: DVec3, n: f64) -> DVec3 {
    let mean = sum / n;
    ((sum_sq / n - mean * mean).max(DVec3::ZERO) / n).sqrt()
}

/// The k_A result and the directional estimates of pixel (x, y), from one pass of rays.
pub(crate) fn pixel(
    integrator: &Integrator<'_>,
    shading: &Shading<'_>,
    x: u32,
    y: u32,
) -> (PixelResult, DirectionalPixel) {
    let Some((surface, primary)) = integrator.primary(x, y) else {
        return (PixelResult::SKY, DirectionalPixel::default());
    };
    let radius = integrator.settings.radius;
    let mut sums = Sums::default();
    let unoccluded = integrator.cast(x, y, &surface, |w, occluded, field| {
        if !occluded {
            sums.add_open(w, shading.lighting.sky_radiance(w));
        } else if let Some(hit) = field.nearest(w, 0.0, radius) {
            sums.add_bounce(shading.direct_seen_along(&hit, w));
        } else {
            sums.unresolved += 1;
        }
    });
    let n_rays = integrator.ray_count();
    let ao = PixelResult::of_surface(surface, unoccluded, n_rays);
    let n = n_rays as f64;
    let k = unoccluded as f64 / n;
    let normal = surface.normal;
    let albedo = shading.albedo(&primary);

    let mean_dir = sums.open_dir / n;
    let (bent_normal, bent_normal_stderr_rad) = match mean_dir.try_normalize() {
        // Every direction occluded: b = n by definition, and no uncertainty about it.
        None => (normal, 0.0),
        Some(b) => {
            // Variance of v w across b (the trace of its covariance there): k - b^T M b / n,
            // since |w| = 1 makes the trace of the second moment k. Over |mean| it is the
            // root-mean-square angle of the estimate's error, in radians.
            let across = (k - sums.quadratic_form(b) / n).max(0.0);
            (b.as_vec3(), ((across / n).sqrt() / mean_dir.length()) as f32)
        }
    };
    let sky_mean = sums.sky / n;
    let bounce_mean = sums.bounce / n;
    let sky_se = stderr_of_mean(sums.sky, sums.sky_sq, n);
    let bounce_se = stderr_of_mean(sums.bounce, sums.bounce_sq, n);
    let ssdo_se = stderr_of_mean(sums.sky + sums.bounce, sums.sky_sq + sums.bounce_sq, n);
    let rho = albedo.as_dvec3();
    let lighting = shading.lighting;
    let directional = DirectionalPixel {
        normal,
        albedo,
        bent_normal,
        bent_normal_stderr_rad,
        sky_irradiance: (PI * sky_mean).as_vec3(),
        sky_irradiance_stderr: (PI * sky_se).as_vec3(),
        bounce_irradiance: (PI * bounce_mean).as_vec3(),
        bounce_irradiance_stderr: (PI * bounce_se).as_vec3(),
        ssdo: (rho * (sky_mean + bounce_mean)).as_vec3(),
        ssdo_stderr: (rho * ssdo_se).as_vec3(),
        baseline: super::baseline::ao_baseline_radiance(albedo, ao.ao, normal, lighting),
        direct: lighting.direct_radiance(albedo, normal),
        unresolved: sums.unresolved,
    };
    (ao, directional)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quadratic_form_is_that_of_the_symmetric_second_moment() {
        let mut sums = Sums::default();
        let dirs = [
            Vec3::new(0.6, 0.8, 0.0),
            Vec3::new(0.0, 0.6, 0.8),
            Vec3::new(0.48, 0.6, 0.64),
        ];
        for w in dirs {
            sums.add_open(w, Vec3::ONE);
        }
        let b = DVec3::new(0.3, -0.5, 0.7);
        let explicit: f64 = dirs.iter().map(|w| w.as_dvec3().dot(b).powi(2)).sum();
        assert!((sums.quadratic_form(b) - explicit).abs() < 1e-12);
        // |w| = 1: the trace of the second moment is the count.
        let trace = sums.open_dir_sq[0] + sums.open_dir_sq[1] + sums.open_dir_sq[2];
        assert!((trace - 3.0).abs() < 1e-6);
    }

    #[test]
    fn standard_errors_are_those_of_a_sample_mean() {
        // Samples 0, 0, 1, 1 in one channel: variance 1/4, standard error sqrt(1/4 / 4).
        let (sum, sum_sq) = (DVec3::new(2.0, 0.0, 4.0), DVec3::new(2.0, 0.0, 4.0));
        let se = stderr_of_mean(sum, sum_sq, 4.0);
        assert_eq!(se, DVec3::new(0.25, 0.0, 0.0));
    }
}
