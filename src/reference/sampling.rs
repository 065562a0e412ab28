//! Hemisphere directions for the reference: one 2-D Hammersley point set shared by every pixel,
//! moved per pixel by a Cranley–Patterson rotation (a toroidal shift) drawn from a hash of
//! (pixel, seed).
//!
//! Why: Hammersley points are stratified in both dimensions, which lowers the variance well
//! below that of independent samples; the random shift keeps each pixel's estimate unbiased
//! and decorrelates neighbouring pixels. Every direction is a pure function of (pixel, seed,
//! N, sample index), so the image cannot depend on threads or scheduling.

use super::AoVariant;
use glam::Vec3;

/// The unshifted point set: `(i / N, radical_inverse_base2(i))` for `i < N`.
pub(crate) fn hammersley(n: u32) -> Vec<[f32; 2]> {
    (0..n)
        .map(|i| {
            let u = (i as f64 / n as f64) as f32;
            // Bit reversal of i is the base-2 radical inverse scaled by 2^32.
            let v = (i.reverse_bits() as f64 / 4_294_967_296.0) as f32;
            [u, v]
        })
        .collect()
}

/// SplitMix64's output function: a bijective 64-bit mix with full avalanche.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The per-pixel shift, each coordinate a 24-bit fraction in [0, 1).
pub(crate) fn pixel_rotation(x: u32, y: u32, seed: u64) -> [f32; 2] {
    let pixel = ((y as u64) << 32) | x as u64;
    let h = mix64(mix64(pixel) ^ mix64(seed.wrapping_add(0x9e37_79b9_7f4a_7c15)));
    let unit = |bits: u64| (bits & 0x00ff_ffff) as f32 / 16_777_216.0;
    [unit(h >> 40), unit(h >> 8)]
}

/// `(a + b) mod 1` for a, b in [0, 1); the result is in [0, 1) (`s - 1` is exact for s in
/// [1, 2)).
fn wrap(a: f32, b: f32) -> f32 {
    let s = a + b;
    if s >= 1.0 {
        s - 1.0
    } else {
        s
    }
}

/// Maps a point of the unit square to a direction around +Z (local frame), cosine-weighted
/// (Malley: uniform on the disk, lifted) or uniform in solid angle. `z > 0` always: u in
/// [0, 1) never reaches the tangent plane.
pub(crate) fn local_direction(variant: AoVariant, u: f32, v: f32) -> Vec3 {
    let phi = std::f32::consts::TAU * v;
    let (sin_phi, cos_phi) = phi.sin_cos();
    let (r, z) = match variant {
        AoVariant::CosineWeighted => (u.sqrt(), (1.0 - u).max(0.0).sqrt()),
        AoVariant::Uniform => {
            let z = 1.0 - u;
            (((1.0 - z * z).max(0.0)).sqrt(), z)
        }
    };
    Vec3::new(r * cos_phi, r * sin_phi, z)
}

/// An orthonormal frame around a unit normal.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frame {
    tangent: Vec3,
    bitangent: Vec3,
    normal: Vec3,
}

impl Frame {
    pub fn around(normal: Vec3) -> Self {
        let (tangent, bitangent) = normal.any_orthonormal_pair();
        Self {
            tangent,
            bitangent,
            normal,
        }
    }
    pub fn to_world(self, local: Vec3) -> Vec3 {
        local.x * self.tangent + local.y * self.bitangent + local.z * self.normal
    }
}

/// Direction `i` of the pixel whose rotation is `rotation`, in world space.
pub(crate) fn direction(
    points: &[[f32; 2]],
    i: usize,
    rotation: [f32; 2],
    variant: AoVariant,
    frame: &Frame,
) -> Vec3 {
    let [u, v] = points[i];
    frame.to_world(local_direction(
        variant,
        wrap(u, rotation[0]),
        wrap(v, rotation[1]),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hammersley_is_stratified_in_both_dimensions() {
        let n = 256;
        let pts = hammersley(n);
        for d in 0..2 {
            let mut cells = vec![0; n as usize];
            for p in &pts {
                cells[(p[d] * n as f32) as usize] += 1;
            }
            assert!(cells.iter().all(|&c| c == 1), "dimension {d}");
        }
    }

    #[test]
    fn rotations_are_fractions_and_differ_between_pixels_and_seeds() {
        let a = pixel_rotation(3, 4, 0);
        assert!(a.iter().all(|&c| (0.0..1.0).contains(&c)));
        assert_ne!(a, pixel_rotation(4, 3, 0));
        assert_ne!(a, pixel_rotation(3, 4, 1));
        assert_eq!(a, pixel_rotation(3, 4, 0));
        assert_eq!(wrap(0.75, 0.5), 0.25);
    }

    /// The mean of cos(theta) is 2/3 for cosine-weighted and 1/2 for uniform directions; the
    /// stratified set gets within 1e-3 of both with 4096 points (its error is ~1/N, far below
    /// the 1/sqrt(N) = 0.016 of independent samples).
    #[test]
    fn hemisphere_mappings_have_the_right_mean_cosine() {
        let pts = hammersley(4096);
        let frame = Frame::around(Vec3::new(0.3, -0.4, 0.5).normalize());
        for (variant, expected) in [(AoVariant::CosineWeighted, 2.0 / 3.0), (AoVariant::Uniform, 0.5)] {
            let rot = pixel_rotation(1, 2, 3);
            let mean: f64 = (0..pts.len())
                .map(|i| {
                    let w = direction(&pts, i, rot, variant, &frame);
                    assert!((w.length() - 1.0).abs() < 1e-5);
                    w.dot(frame.normal) as f64
                })
                .sum::<f64>()
                / pts.len() as f64;
            assert!((mean - expected).abs() < 1e-3, "{variant:?}: {mean}");
        }
    }
}
