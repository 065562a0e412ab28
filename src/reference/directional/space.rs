//! World- and view-space directions. The references store world-space vectors (world up is
//! +Y, which the sky's gradient is defined by); G-buffers and kernels work in view space.

use crate::camera::Camera;
use glam::Vec3;

/// Rotates world-space directions into `camera`'s view space; zero vectors (sky) stay zero.
pub fn world_to_view_directions(directions: &[Vec3], camera: &Camera) -> Vec<Vec3> {
    let m = camera.view_from_world;
    directions
        .iter()
        .map(|&d| m.transform_vector3(d).normalize_or_zero())
        .collect()
}

/// Rotates view-space directions of `camera` into world space; zero vectors stay zero.
pub fn view_to_world_directions(directions: &[Vec3], camera: &Camera) -> Vec<Vec3> {
    let m = camera.view_from_world.inverse();
    directions
        .iter()
        .map(|&d| m.transform_vector3(d).normalize_or_zero())
        .collect()
}
