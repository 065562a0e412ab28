//! Camera placement for the corpus: perspective cameras whose far plane follows the scene's
//! bounds, and cameras aimed so that one frame edge passes through a chosen point.
//!
//! Cameras may use trigonometry: they are not part of the geometry hash, and a last-bit
//! difference in a view direction changes no triangle.

use glam::Vec3;

use super::{CameraRole, CorpusCamera};
use crate::camera::{Camera, DepthMode, Projection};
use crate::scene::Aabb;

/// A named perspective camera (standard depth, the renderer's default) from `eye` towards
/// `target`, +Y up. The far plane lies 2% beyond the farthest corner of `bounds`, so nothing
/// in the scene is ever clipped by it; `near_m` is the family's choice (nothing in any frame
/// is nearer, `tests/corpus.rs` checks it).
pub(crate) fn camera(
    name: &'static str,
    role: CameraRole,
    eye: Vec3,
    target: Vec3,
    fov_y_deg: f32,
    near_m: f32,
    bounds: &Aabb,
) -> CorpusCamera {
    let mut far_m: f32 = 0.0;
    for i in 0..8 {
        let corner = Vec3::new(
            if i & 1 == 0 { bounds.min.x } else { bounds.max.x },
            if i & 2 == 0 { bounds.min.y } else { bounds.max.y },
            if i & 4 == 0 { bounds.min.z } else { bounds.max.z },
        );
        far_m = far_m.max((corner - eye).length());
    }
    CorpusCamera {
        name,
        role,
        camera: Camera::look_at(
            eye,
            target,
            Vec3::Y,
            Projection::Perspective {
                fov_y_rad: fov_y_deg.to_radians(),
                near: near_m,
                far: (1.02 * far_m).max(2.0 * near_m),
                depth: DepthMode::Standard,
            },
        ),
    }
}

/// Which horizontal frame edge [`aim_edge_through`] places.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Edge {
    Top,
    Bottom,
}

/// The target for a camera at `eye` (vertical field of view `fov_y_deg`, no roll) whose top
/// or bottom frame edge passes through `point`. The edge of a perspective frame is a plane
/// through the eye containing the camera's horizontal axis, so everything on the far side of
/// that plane is outside the frame at any aspect ratio: aiming the top edge just in front of
/// a wall's foot, for example, keeps the wall out of the picture and its floor crease in it.
pub(crate) fn aim_edge_through(eye: Vec3, point: Vec3, fov_y_deg: f32, edge: Edge) -> Vec3 {
    let w = point - eye;
    let horizontal = (w.x * w.x + w.z * w.z).sqrt();
    let elevation = w.y.atan2(horizontal);
    let half_fov = 0.5 * fov_y_deg.to_radians();
    let centre = match edge {
        Edge::Top => elevation - half_fov,
        Edge::Bottom => elevation + half_fov,
    };
    let (sin_c, cos_c) = centre.sin_cos();
    let dir = Vec3::new(w.x / horizontal * cos_c, sin_c, w.z / horizontal * cos_c);
    eye + dir * w.length()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aimed_edge_ray_passes_through_the_point() {
        let bounds = Aabb {
            min: Vec3::splat(-10.0),
            max: Vec3::splat(10.0),
        };
        let eye = Vec3::new(1.0, 2.0, 3.0);
        let point = Vec3::new(-2.0, 0.5, -4.0);
        for (edge, v) in [(Edge::Top, 0.0), (Edge::Bottom, 1.0)] {
            let target = aim_edge_through(eye, point, 50.0, edge);
            let cam = camera("t", CameraRole::Overview, eye, target, 50.0, 0.1, &bounds).camera;
            // The view-space direction of the edge's centre, (0, +-tan(fov/2), -1).
            let t = (25f32).to_radians().tan() * if v == 0.0 { 1.0 } else { -1.0 };
            let world = cam
                .view_from_world
                .inverse()
                .transform_vector3(Vec3::new(0.0, t, -1.0));
            let to_point = (point - eye).normalize();
            assert!(world.normalize().dot(to_point) > 1.0 - 1e-6, "{edge:?}");
        }
    }
}
