//! What the engine tests share: the states the engine leaves its images in and wants them
//! back in, and its reversed-infinite camera. Included with `#[path]` next to `mod engine`
//! (examples/integrate/engine.rs, whose `EngineImage::wrap` gives the crate's wrapper).
#![allow(dead_code)] // each test binary uses a different subset

use crate::engine::{self, Engine};
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::pipeline::PipelineError;
use layered_ao::scene::builtin::builtin;
use layered_ao::vk::ash::vk;
use layered_ao::vk::ExternalState;

pub fn depth_written(format: vk::Format) -> ExternalState {
    ExternalState::new(
        engine::attachment_layout(format),
        vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
        vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
    )
}

/// What the engine does with its depth next frame: render into it again.
pub fn depth_next(format: vk::Format) -> ExternalState {
    ExternalState::new(
        engine::attachment_layout(format),
        vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
        vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ,
    )
}

pub const NORMALS_WRITTEN: ExternalState = ExternalState::new(
    vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
    vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
    vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
);

/// The engine's lighting pass samples the output next.
pub const SAMPLED_BY_ENGINE: ExternalState = ExternalState::new(
    vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
    vk::PipelineStageFlags2::FRAGMENT_SHADER,
    vk::AccessFlags2::SHADER_SAMPLED_READ,
);

/// The scene's camera with a reversed-infinite projection of the same field of view and near.
pub fn reversed_infinite_camera(scene: &str) -> (Camera, f32, f32) {
    let b = builtin(scene).expect("built-in scene");
    let (fov_y_rad, near) = match b.camera.projection {
        Projection::Perspective { fov_y_rad, near, .. } => (fov_y_rad, near),
        Projection::Orthographic { .. } => panic!("{scene} has a perspective camera"),
    };
    let camera = Camera {
        view_from_world: b.camera.view_from_world,
        projection: Projection::Perspective {
            fov_y_rad,
            near,
            far: f32::INFINITY,
            depth: DepthMode::ReversedInfinite,
        },
    };
    (camera, fov_y_rad, near)
}

/// Tears the engine down and fails on any validation message (object tracking at device
/// destruction included).
pub fn finish(engine: Engine) {
    if let Some(allocator) = &engine.allocator {
        let live = allocator
            .lock()
            .expect("lock")
            .generate_report()
            .allocations
            .len();
        assert_eq!(live, 0, "allocations left in the engine's allocator");
    }
    let monitor = engine.monitor().expect("validation was on");
    drop(engine);
    monitor.assert_clean();
}

/// `result` must be refused with an error `matches` accepts.
pub fn expect_err<T>(result: Result<T, PipelineError>, what: &str, matches: impl Fn(&PipelineError) -> bool) {
    match result {
        Ok(_) => panic!("{what}: accepted"),
        Err(e) => assert!(matches(&e), "{what}: wrong error {e:?}"),
    }
}
