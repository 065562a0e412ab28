//! layered-ao: screen-space ambient occlusion from depth-peeled multi-layer G-buffers.
//!
//! See the README for the two commands that run the benchmark and the tests, and for the
//! definitions and conventions everything follows.

pub mod ao;
pub mod camera;
pub mod dual;
pub mod engine;
#[cfg(feature = "images")]
pub mod image_io;
pub mod lighting;
/// Limits and sizes the host code and the shaders share (build.rs hands them to GLSL).
pub mod limits;
pub mod peel;
pub mod pipeline;
pub mod plan;
#[cfg(feature = "reference")]
pub mod raycast;
#[cfg(feature = "reference")]
pub mod reference;
#[cfg(feature = "images")]
pub mod scene;
pub mod temporal;
pub mod timing;
pub mod vk;

/// The SPIR-V of every shader in `shaders-glsl/`: the committed `shaders-spirv/`, or with the
/// feature `compile-shaders` a fresh compile that build.rs checks against it.
pub mod shaders {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));

    /// The module compiled from `shaders-glsl/<name>`, if there is one.
    pub fn by_name(name: &str) -> Option<&'static [u32]> {
        ALL.iter().find(|(n, _)| *n == name).map(|(_, words)| *words)
    }
}

#[cfg(test)]
mod block_tests;
