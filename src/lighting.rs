//! The lighting model of screen-space directional occlusion (SSDO) and of its ray-traced
//! reference: a gradient sky, one sun, diffuse albedo. It needs no optional feature, so a GPU
//! pass and the CPU reference read the same settings.
//!
//! All radiometric quantities are linear RGB. Radiance (`L`) is per steradian, irradiance
//! (`E`) is radiance integrated against `cos(theta)` over a hemisphere, so a white diffuse
//! surface under irradiance `E` leaves radiance `E / pi`.
//!
//! ## The open-sky irradiance in closed form
//!
//! The sky's radiance is `L_sky(w) = L_h + (L_z - L_h) max(0, w_y)`. Over the hemisphere of a
//! unit normal `n` at angle `alpha = acos(n_y)` from world up:
//!
//! ```text
//! E_open(n) = Integral over H(n) of L_sky(w) (w . n) dw
//!           = pi L_h + (L_z - L_h) J(alpha),
//! J(alpha)  = Integral over the sphere of max(0, w . n) max(0, w_y) dw
//!           = (2/3) ((pi - alpha) cos(alpha) + sin(alpha)).
//! ```
//!
//! `J` is the overlap of two clamped cosine lobes: both are positive on a lune of opening
//! `pi - alpha` whose edge is `n x up`. With that edge as the polar axis and the two axes at
//! azimuths `-alpha/2` and `+alpha/2`, the integrand is `sin^2(theta) cos(phi + alpha/2)
//! cos(phi - alpha/2)`; the polar integral of `sin^3` is 4/3 and the azimuthal one over
//! `|phi| <= (pi - alpha)/2` is `((pi - alpha) cos(alpha) + sin(alpha)) / 2`. Checks: facing
//! up (`alpha = 0`) gives `pi L_h + (2 pi / 3)(L_z - L_h)`, facing down (`alpha = pi`) gives
//! `pi L_h` (only the uniform horizon term reaches it); the unit tests compare it with
//! numerical integration at other angles.

use glam::Vec3;
use std::f32::consts::PI;

/// The sky and the sun that directional occlusion is lit by. The defaults are a clear day:
/// under them open ground gets about as much light from the sky as from the sun, so both
/// the sky term and bounced sunlight are visible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// `L_h`, sky radiance at and below the horizon (`w_y <= 0`), linear RGB, >= 0.
    /// Default (0.2, 0.2, 0.2): a neutral haze, so that surfaces facing down still get light.
    pub sky_horizon_radiance: Vec3,
    /// `L_z`, sky radiance straight up, linear RGB, >= 0; the sky blends linearly in `w_y`
    /// from `L_h` to it. Default (0.5, 0.7, 1.0): the blue of a clear sky.
    pub sky_zenith_radiance: Vec3,
    /// `l`, direction towards the sun, world space (normalised where it is used; must be
    /// finite and non-zero). Default normalize(0.4, 1.0, 0.3): 27 degrees from the zenith,
    /// off every axis, so no axis-aligned wall is lit head-on or exactly edge-on.
    pub sun_direction: Vec3,
    /// `E_sun`, the sun's irradiance on a surface facing it, linear RGB, >= 0. Default
    /// (3.0, 2.8, 2.5): warm; on open ground (2.7, 2.5, 2.2) against the default sky's
    /// (1.3, 1.7, 2.3), so sunlit surfaces are warm and shadowed ones blue.
    pub sun_irradiance: Vec3,
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            sky_horizon_radiance: Vec3::splat(0.2),
            sky_zenith_radiance: Vec3::new(0.5, 0.7, 1.0),
            sun_direction: Vec3::new(0.4, 1.0, 0.3).normalize(),
            sun_irradiance: Vec3::new(3.0, 2.8, 2.5),
        }
    }
}

/// Which [`Lighting`] field is unusable (see [`Lighting::validate`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightingField {
    SkyHorizonRadiance,
    SkyZenithRadiance,
    SunDirection,
    SunIrradiance,
}

impl LightingField {
    pub fn name(self) -> &'static str {
        match self {
            Self::SkyHorizonRadiance => "sky_horizon_radiance",
            Self::SkyZenithRadiance => "sky_zenith_radiance",
            Self::SunDirection => "sun_direction",
            Self::SunIrradiance => "sun_irradiance",
        }
    }
}

impl Lighting {
    /// Checks that every radiance and irradiance is finite and non-negative and that the sun
    /// direction can be normalised.
    pub fn validate(&self) -> Result<(), LightingField> {
        let colour_ok = |c: Vec3| c.is_finite() && c.min_element() >= 0.0;
        if !colour_ok(self.sky_horizon_radiance) {
            return Err(LightingField::SkyHorizonRadiance);
        }
        if !colour_ok(self.sky_zenith_radiance) {
            return Err(LightingField::SkyZenithRadiance);
        }
        if !colour_ok(self.sun_irradiance) {
            return Err(LightingField::SunIrradiance);
        }
        if self.sun_direction.try_normalize().is_none() {
            return Err(LightingField::SunDirection);
        }
        Ok(())
    }

    /// The unit direction towards the sun (+Y for an unusable one; [`Lighting::validate`]
    /// refuses those before any reference is computed).
    pub fn sun_unit(&self) -> Vec3 {
        self.sun_direction.try_normalize().unwrap_or(Vec3::Y)
    }

    /// `L_sky(w)` for a unit direction `w`.
    pub fn sky_radiance(&self, w: Vec3) -> Vec3 {
        self.sky_horizon_radiance + (self.sky_zenith_radiance - self.sky_horizon_radiance) * w.y.max(0.0)
    }

    /// `E_open(n)`: the irradiance the whole, unoccluded sky gives a surface with unit normal
    /// `n` (closed form, see the module docs).
    pub fn open_sky_irradiance(&self, n: Vec3) -> Vec3 {
        let cos_alpha = n.y.clamp(-1.0, 1.0) as f64;
        let alpha = cos_alpha.acos();
        let sin_alpha = (1.0 - cos_alpha * cos_alpha).max(0.0).sqrt();
        let lobe_overlap = (2.0 / 3.0) * ((std::f64::consts::PI - alpha) * cos_alpha + sin_alpha);
        PI * self.sky_horizon_radiance
            + (self.sky_zenith_radiance - self.sky_horizon_radiance) * lobe_overlap as f32
    }

    /// `L_direct(y) = rho_y / pi * E_sun * max(0, n_y . l)`: the radiance a diffuse surface of
    /// albedo `albedo` leaves under the unshadowed sun, `normal` being its unit normal already
    /// flipped to face whoever looks at it.
    pub fn direct_radiance(&self, albedo: Vec3, normal: Vec3) -> Vec3 {
        albedo / PI * self.sun_irradiance * normal.dot(self.sun_unit()).max(0.0)
    }

    /// The twelve f32 bit patterns of the fields, in declaration order: what a cache of
    /// results lit by this lighting keys on.
    pub fn key_bits(&self) -> [u32; 12] {
        let mut words = [0u32; 12];
        let fields = [
            self.sky_horizon_radiance,
            self.sky_zenith_radiance,
            self.sun_direction,
            self.sun_irradiance,
        ];
        for (i, v) in fields.iter().flat_map(|v| v.to_array()).enumerate() {
            words[i] = v.to_bits();
        }
        words
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `E_open(n)` by a midpoint rule over (theta, phi) of the hemisphere around `n`.
    fn open_sky_numerically(lighting: &Lighting, n: Vec3) -> [f64; 3] {
        let (t, b) = n.any_orthonormal_pair();
        let steps = 1000;
        let (dt, dp) = (
            0.5 * std::f64::consts::PI / steps as f64,
            std::f64::consts::TAU / steps as f64,
        );
        let mut sum = [0.0f64; 3];
        for i in 0..steps {
            let theta = (i as f64 + 0.5) * dt;
            let (s, c) = theta.sin_cos();
            for j in 0..steps {
                let (sp, cp) = ((j as f64 + 0.5) * dp).sin_cos();
                let w = (t * (s * cp) as f32 + b * (s * sp) as f32 + n * c as f32).normalize();
                let l = lighting.sky_radiance(w);
                for k in 0..3 {
                    sum[k] += l[k] as f64 * c * s * dt * dp;
                }
            }
        }
        sum
    }

    #[test]
    fn open_sky_closed_form_matches_the_horizontal_case_and_quadrature() {
        let lighting = Lighting::default();
        let (lh, lz) = (lighting.sky_horizon_radiance, lighting.sky_zenith_radiance);
        let up = lighting.open_sky_irradiance(Vec3::Y);
        let expected_up = PI * lh + (2.0 * PI / 3.0) * (lz - lh);
        assert!(
            (up - expected_up).abs().max_element() < 1e-5,
            "{up} vs {expected_up}"
        );
        let down = lighting.open_sky_irradiance(Vec3::NEG_Y);
        assert!((down - PI * lh).abs().max_element() < 1e-5, "{down}");
        for n in [
            Vec3::Y,
            Vec3::X,
            Vec3::NEG_Y,
            Vec3::new(0.3, 0.8, -0.2),
            Vec3::new(-0.5, -0.4, 0.6),
            Vec3::new(0.0, 0.05, 1.0),
        ] {
            let n = n.normalize();
            let closed = lighting.open_sky_irradiance(n);
            let numeric = open_sky_numerically(&lighting, n);
            for k in 0..3 {
                // The midpoint rule on this smooth integrand (kinked only at w_y = 0) is
                // accurate to ~1e-5 at 1000 x 1000; 1e-4 leaves margin.
                assert!(
                    (closed[k] as f64 - numeric[k]).abs() < 1e-4,
                    "n = {n}, channel {k}: {} vs {}",
                    closed[k],
                    numeric[k]
                );
            }
        }
    }

    #[test]
    fn direct_light_follows_the_cosine_and_stops_at_the_terminator() {
        let lighting = Lighting::default();
        let albedo = Vec3::new(0.5, 0.25, 1.0);
        let l = lighting.sun_unit();
        let facing = lighting.direct_radiance(albedo, l);
        assert!(
            (facing - albedo / PI * lighting.sun_irradiance)
                .abs()
                .max_element()
                < 1e-6
        );
        assert_eq!(lighting.direct_radiance(albedo, -l), Vec3::ZERO);
        let up = lighting.direct_radiance(albedo, Vec3::Y);
        assert!((up - facing * l.y).abs().max_element() < 1e-6);
    }

    #[test]
    fn validation_names_the_bad_field() {
        let ok = Lighting::default();
        assert_eq!(ok.validate(), Ok(()));
        let bad = |f: fn(&mut Lighting)| {
            let mut l = ok;
            f(&mut l);
            l.validate()
        };
        assert_eq!(
            bad(|l| l.sky_horizon_radiance.x = -0.1),
            Err(LightingField::SkyHorizonRadiance)
        );
        assert_eq!(
            bad(|l| l.sky_zenith_radiance.y = f32::NAN),
            Err(LightingField::SkyZenithRadiance)
        );
        assert_eq!(
            bad(|l| l.sun_irradiance.z = f32::INFINITY),
            Err(LightingField::SunIrradiance)
        );
        assert_eq!(
            bad(|l| l.sun_direction = Vec3::ZERO),
            Err(LightingField::SunDirection)
        );
    }
}
