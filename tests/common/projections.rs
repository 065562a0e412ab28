//! Cameras the integration tests share: every supported projection of a built-in scene's view.
#![allow(dead_code)] // each test binary uses a different subset

use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::scene::builtin::BuiltinScene;

/// The four projections the crate supports for a built-in scene's camera: its view matrix,
/// field of view and clip planes, with standard, reversed, reversed-infinite and orthographic
/// depth. The orthographic view is as tall as the perspective view at the scene's centre, so it
/// frames the same geometry.
pub fn projections(b: &BuiltinScene) -> Vec<(&'static str, Camera)> {
    let Projection::Perspective {
        fov_y_rad, near, far, ..
    } = b.camera.projection
    else {
        panic!("{}: built-in cameras are perspective", b.name);
    };
    let bounds = b.scene.bounds();
    let centre = 0.5 * (bounds.min + bounds.max);
    let world_from_view = b.camera.view_from_world.inverse();
    let forward = -world_from_view.z_axis.truncate();
    let distance = (centre - b.camera.eye()).dot(forward);
    let with = |projection| Camera {
        view_from_world: b.camera.view_from_world,
        projection,
    };
    let perspective = |depth| Projection::Perspective {
        fov_y_rad,
        near,
        far,
        depth,
    };
    vec![
        ("standard", with(perspective(DepthMode::Standard))),
        ("reversed", with(perspective(DepthMode::Reversed))),
        (
            "reversed-infinite",
            with(perspective(DepthMode::ReversedInfinite)),
        ),
        (
            "ortho",
            with(Projection::Orthographic {
                height: 2.0 * distance * (0.5 * fov_y_rad).tan(),
                near,
                far,
            }),
        ),
    ]
}
