//! layered-ao: screen-space ambient occlusion from depth-peeled multi-layer G-buffers.
//!
//! The output is k_A, the cosine-weighted fraction of the hemisphere around a surface point
//! that no geometry blocks within a radius R (1 = fully visible, 0 = fully occluded). Start at
//! [`pipeline::AoPipeline`], the one object that turns a frame's input (an engine's depth
//! buffer, geometry to depth-peel into K layers, or a layered G-buffer) into that image.
//!
//! The crate's documentation pages, in `docs/` of the repository and the package:
//! `conventions.md` (k_A, view space, depth, the G-buffer format, units, the reference and the
//! error metrics), `methods.md` (what each pass computes), `engine-integration.md` (the layouts,
//! usages and barriers an engine provides, frames in flight, timing regions), `cli.md` (the
//! example tools and the files they write), `benchmark-record.md` and `stability.md` (what was
//! measured). The README has the two commands that run the benchmark and the tests.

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

/// The README's Rust code, compiled by `cargo test --doc` so that it stays true to the API.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
