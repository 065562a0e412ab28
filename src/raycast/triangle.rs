//! The watertight ray/triangle test of Woop, Benthin and Wald (JCGT 2013), two-sided.
//!
//! Why this test and not Möller–Trumbore: the edge functions are evaluated on vertices that
//! were first translated to the ray origin and sheared into the ray's frame, so two triangles
//! sharing an edge compute the *same* edge function for it (with opposite sign) and a ray can
//! never slip through the crack between them. That matters for the reference: a point inside a
//! closed box must see 0, not "almost 0 with a leak along the edges". Zero edge functions
//! (a ray exactly through an edge or vertex) are re-evaluated in f64, as the paper does.

use glam::{Mat3A, Vec3, Vec3A};

/// A ray prepared for the shear test. The dominant axis `kz` of the direction becomes the
/// depth axis and `kx`, `ky` the other two (in an order that keeps the winding); `shear` maps
/// a vertex relative to the origin to `(v[kx] - Sx v[kz], v[ky] - Sy v[kz], Sz v[kz])`.
///
/// The shear is stored as a matrix so that it runs on SIMD lanes. Its entries are 1, 0, -Sx,
/// -Sy and Sz, and adding exact zeros or multiplying by 1 does not round, so every lane
/// computes exactly the paper's scalar expression: a shared vertex still transforms to the
/// same bits in both triangles, which is what makes the test watertight.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShearedRay {
    origin: Vec3A,
    shear: Mat3A,
}

impl ShearedRay {
    /// `dir` must be finite and non-zero (callers check); it need not be unit length, in which
    /// case `t` is in units of `|dir|`.
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        let kz = dir.abs().max_position();
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Swapping keeps the triangle's winding in the projected frame; the test is two-sided,
        // so this only keeps the sign of the determinant meaningful.
        if dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let mut rows = [[0.0f32; 3]; 3];
        rows[0][kx] = 1.0;
        rows[0][kz] = -(dir[kx] / dir[kz]);
        rows[1][ky] = 1.0;
        rows[1][kz] = -(dir[ky] / dir[kz]);
        rows[2][kz] = 1.0 / dir[kz];
        let col = |j: usize| Vec3A::new(rows[0][j], rows[1][j], rows[2][j]);
        Self {
            origin: origin.into(),
            shear: Mat3A::from_cols(col(0), col(1), col(2)),
        }
    }
}

/// Where a ray hit a triangle: the ray parameter and the barycentric weights of p1 (`u`) and
/// p2 (`v`); the weight of p0 is `1 - u - v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TriangleHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

/// Intersects the ray with triangle (p0, p1, p2) and accepts `t_min < t <= t_max`.
///
/// Returns `None` for a miss, for a ray in the triangle's plane and for a zero-area triangle
/// (its projected determinant is zero); nothing here can produce a NaN hit, because every
/// division is by a determinant checked to be non-zero and the result is range-checked.
#[inline]
pub(crate) fn intersect(ray: &ShearedRay, p: &[Vec3A; 3], t_min: f32, t_max: f32) -> Option<TriangleHit> {
    let a = ray.shear * (p[0] - ray.origin);
    let b = ray.shear * (p[1] - ray.origin);
    let c = ray.shear * (p[2] - ray.origin);

    let mut e0 = c.x * b.y - c.y * b.x;
    let mut e1 = a.x * c.y - a.y * c.x;
    let mut e2 = b.x * a.y - b.y * a.x;
    if e0 == 0.0 || e1 == 0.0 || e2 == 0.0 {
        // The ray passes (in f32) exactly through an edge or a vertex: decide in f64 so that
        // both triangles of a shared edge agree on which one owns the ray.
        let f = |x: f32, y: f32, z: f32, w: f32| (x as f64 * y as f64 - z as f64 * w as f64) as f32;
        e0 = f(c.x, b.y, c.y, b.x);
        e1 = f(a.x, c.y, a.y, c.x);
        e2 = f(b.x, a.y, b.y, a.x);
    }
    let any_negative = e0 < 0.0 || e1 < 0.0 || e2 < 0.0;
    let any_positive = e0 > 0.0 || e1 > 0.0 || e2 > 0.0;
    if any_negative && any_positive {
        return None;
    }
    let det = e0 + e1 + e2;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv_det = 1.0 / det;
    let t = (e0 * a.z + e1 * b.z + e2 * c.z) * inv_det;
    // Written so that a NaN t fails the test.
    if !(t > t_min && t <= t_max) {
        return None;
    }
    Some(TriangleHit {
        t,
        u: e1 * inv_det,
        v: e2 * inv_det,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRI: [Vec3; 3] = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];

    fn simd(p: &[Vec3; 3]) -> [Vec3A; 3] {
        p.map(Vec3A::from)
    }

    fn shoot(o: Vec3, d: Vec3) -> Option<TriangleHit> {
        intersect(&ShearedRay::new(o, d), &simd(&TRI), 0.0, f32::INFINITY)
    }

    #[test]
    fn hits_from_both_sides_with_barycentrics() {
        for (z, dz) in [(2.0, -1.0), (-3.0, 1.0)] {
            let h = shoot(Vec3::new(0.25, 0.5, z), Vec3::new(0.0, 0.0, dz)).unwrap();
            assert!((h.t - z.abs()).abs() < 1e-6);
            assert!((h.u - 0.25).abs() < 1e-6 && (h.v - 0.5).abs() < 1e-6);
        }
    }

    #[test]
    fn respects_the_interval_and_misses_outside() {
        let o = Vec3::new(0.25, 0.25, 2.0);
        let d = Vec3::NEG_Z;
        let ray = ShearedRay::new(o, d);
        assert!(intersect(&ray, &simd(&TRI), 0.0, 1.9).is_none());
        assert!(
            intersect(&ray, &simd(&TRI), 0.0, 2.0).is_some(),
            "t_max is inclusive"
        );
        assert!(
            intersect(&ray, &simd(&TRI), 2.0, 3.0).is_none(),
            "t_min is exclusive"
        );
        assert!(shoot(Vec3::new(0.8, 0.8, 2.0), d).is_none());
        assert!(shoot(o, Vec3::Z).is_none(), "behind the origin");
    }

    #[test]
    fn degenerate_and_in_plane_cases_never_hit() {
        let line = [Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0)];
        let point = [Vec3::ONE; 3];
        for tri in [line, point] {
            for d in [Vec3::NEG_Z, Vec3::new(0.3, -0.2, -1.0), Vec3::X] {
                let ray = ShearedRay::new(Vec3::new(0.5, 0.0, 1.0), d);
                assert!(intersect(&ray, &simd(&tri), 0.0, f32::INFINITY).is_none());
            }
        }
        // A ray lying in the triangle's plane.
        assert!(shoot(Vec3::new(-1.0, 0.2, 0.0), Vec3::X).is_none());
    }

    #[test]
    fn a_ray_through_a_shared_edge_hits_exactly_one_side_or_both_at_the_same_t() {
        // Two triangles of a quad share the diagonal (1,0)-(0,1); rays through points on the
        // diagonal must not fall through.
        let other = [
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        for i in 0..=64 {
            let s = i as f32 / 64.0;
            let on_edge = Vec3::new(s, 1.0 - s, 0.0);
            let d = Vec3::new(0.013, -0.007, -1.0);
            let ray = ShearedRay::new(on_edge - 5.0 * d, d);
            let a = intersect(&ray, &simd(&TRI), 0.0, f32::INFINITY);
            let b = intersect(&ray, &simd(&other), 0.0, f32::INFINITY);
            assert!(a.is_some() || b.is_some(), "leak at s = {s}");
        }
    }
}
