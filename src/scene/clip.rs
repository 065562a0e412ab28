//! Clip distances that follow the camera: near and far planes fitted to the geometry as seen
//! from a given eye, so that a camera placed anywhere (inside a room, close to a table, far
//! away) clips nothing in front of it.
//!
//! Rasteriser and reference both clip primary rays to the view depth range `[near, far]`, so a
//! near plane chosen for another eye can hide a whole foreground from both and still give
//! plausible error figures. The rule lives here, once, for every front end.

use glam::{Mat4, Vec3};

use super::FlatMesh;
use crate::camera::{Camera, Projection};

/// Near distance as a fraction of the distance from the eye to the nearest geometry. A point at
/// distance `d` from the eye, `a` off the view axis, has view depth `d cos a`; 0.1 keeps every
/// point within 84 degrees of the axis in front of the near plane, which covers any frustum up
/// to a 168 degree diagonal field of view (guard band included) whatever the aspect. It costs
/// about one decimal digit of depth precision against a plane fitted to one exact frustum.
pub const NEAR_FRACTION_OF_NEAREST_DISTANCE: f32 = 0.1;
/// Far distance as a multiple of the deepest vertex's view depth: beyond every surface with a
/// margin that keeps the far plane clear of rounding. Far barely affects depth precision (the
/// near plane sets it), so the margin is free.
pub const FAR_MARGIN: f32 = 1.5;
/// Smallest near distance as a fraction of the far one, for an eye that touches a surface
/// (nearest distance 0): a standard 32-bit float depth buffer still separates surfaces at this
/// ratio, while the surface touching the eye loses only a speck around the eye.
pub const MIN_NEAR_FRACTION_OF_FAR: f32 = 1e-5;

/// Near and far clip distances along the view axis, world units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipPlanes {
    pub near: f32,
    pub far: f32,
}

impl ClipPlanes {
    /// The clip planes for `flat` seen through `camera` (its view and its kind of projection;
    /// its own near and far are ignored), or `None` when no geometry lies in front of the eye.
    ///
    /// Perspective: `near` is [`NEAR_FRACTION_OF_NEAREST_DISTANCE`] of the distance from the eye
    /// to the nearest triangle that reaches in front of it (at least
    /// [`MIN_NEAR_FRACTION_OF_FAR`] of `far`), `far` is [`FAR_MARGIN`] times the deepest
    /// vertex's view depth. Orthographic: `near` is 0 (the view plane itself: depth is linear,
    /// so nothing is lost by starting there, and nothing in front of it is clipped), `far` as
    /// for perspective. A reversed-infinite projection ignores `far`.
    pub fn fit(flat: &FlatMesh, camera: &Camera) -> Option<ClipPlanes> {
        let view = camera.view_from_world;
        let depth = |p: Vec3| -view.transform_point3(p).z;
        let deepest = flat.positions.iter().map(|&p| depth(p)).fold(0.0f32, f32::max);
        if !(deepest > 0.0 && deepest.is_finite()) {
            return None;
        }
        let far = FAR_MARGIN * deepest;
        let near = match camera.projection {
            Projection::Orthographic { .. } => 0.0,
            Projection::Perspective { .. } => {
                let nearest = nearest_distance_in_front(flat, &view);
                (NEAR_FRACTION_OF_NEAREST_DISTANCE * nearest).max(MIN_NEAR_FRACTION_OF_FAR * far)
            }
        };
        Some(ClipPlanes { near, far })
    }

    /// `projection` with these planes (the far plane is kept, and ignored, by a
    /// reversed-infinite projection).
    pub fn apply(self, projection: Projection) -> Projection {
        match projection {
            Projection::Perspective { fov_y_rad, depth, .. } => Projection::Perspective {
                fov_y_rad,
                near: self.near,
                far: self.far,
                depth,
            },
            Projection::Orthographic { height, .. } => Projection::Orthographic {
                height,
                near: self.near,
                far: self.far,
            },
        }
    }
}

/// Distance from the eye (the view-space origin) to the nearest triangle with a corner in front
/// of it. The whole triangle counts, also a part behind the eye: that can only make the distance
/// smaller, so the near plane only moves towards the eye.
fn nearest_distance_in_front(flat: &FlatMesh, view_from_world: &Mat4) -> f32 {
    let mut nearest = f32::INFINITY;
    for t in 0..flat.triangle_count() {
        let corners = flat.triangle(t).map(|p| view_from_world.transform_point3(p));
        if corners.iter().all(|c| c.z >= 0.0) {
            continue;
        }
        nearest = nearest.min(distance_to_triangle(Vec3::ZERO, corners));
    }
    nearest
}

/// Distance from `p` to the closest point of triangle `[a, b, c]` (Ericson, "Real-Time Collision
/// Detection", 5.1.5: the Voronoi region of `p` picks a corner, an edge or the face). A
/// degenerate triangle falls to its corners and edges.
fn distance_to_triangle(p: Vec3, [a, b, c]: [Vec3; 3]) -> f32 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + v * ab - p).length();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + w * ac - p).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + w * (c - b) - p).length();
    }
    let denom = va + vb + vc;
    if denom.abs() <= f32::MIN_POSITIVE {
        // Degenerate (zero area): the corners and edges above did not catch it by rounding.
        return [a, b, c]
            .into_iter()
            .map(|q| (q - p).length())
            .fold(f32::INFINITY, f32::min);
    }
    let (v, w) = (vb / denom, vc / denom);
    (a + v * ab + w * ac - p).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_triangle_in_each_region() {
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        // Above the face, beyond a corner, beyond an edge.
        assert!((distance_to_triangle(Vec3::new(0.25, 0.25, 2.0), tri) - 2.0).abs() < 1e-6);
        assert!((distance_to_triangle(Vec3::new(-3.0, -4.0, 0.0), tri) - 5.0).abs() < 1e-6);
        assert!((distance_to_triangle(Vec3::new(0.5, -1.0, 0.0), tri) - 1.0).abs() < 1e-6);
        let hyp = distance_to_triangle(Vec3::new(1.0, 1.0, 0.0), tri);
        assert!((hyp - 0.5f32.sqrt()).abs() < 1e-6);
        // Degenerate: three points on a line.
        let line = [Vec3::ZERO, Vec3::X, 2.0 * Vec3::X];
        assert!((distance_to_triangle(Vec3::new(1.0, 1.0, 0.0), line) - 1.0).abs() < 1e-6);
    }
}
