//! What an engine needs besides [`AoPipeline`]: the input and output passes that meet the
//! engine's own images, and the rules for them.
//!
//! 1. Make a context from the engine's objects: [`Gpu::from_external`] (the device must have
//!    [`crate::vk::required_device_extensions`] and [`crate::vk::enable_required_features`]).
//! 2. Wrap the engine's images once with [`Image::from_external`] (the crate creates only a
//!    view) and its vertex and index buffers with [`crate::vk::Buffer::from_external`].
//! 3. Make an [`AoPipeline`] for the size, the input (the engine's depth with
//!    [`InputDesc::Depth`], or its geometry to peel with [`InputDesc::Peel`]), the AO settings,
//!    full or dual resolution, the temporal filter, the output, and the bent normals and SSDO
//!    with the engine images they go into ([`crate::pipeline::Outputs`]).
//! 4. Every frame, [`AoPipeline::record`] into the engine's command buffer, naming for each
//!    engine image the state it is in before and the state to leave it in after.
//!
//! What each engine image must be, before the recorded commands and after them:
//!
//! | image | usage it needs | before (the engine says, in [`EngineImage::before`]) | after |
//! |---|---|---|---|
//! | depth | `SAMPLED` | any layout but `UNDEFINED`, with the stage/access of its last write (e.g. `DEPTH_ATTACHMENT_OPTIMAL`, `LATE_FRAGMENT_TESTS`, `DEPTH_STENCIL_ATTACHMENT_WRITE`) | [`EngineImage::after`]; read in `SHADER_READ_ONLY_OPTIMAL` by `COMPUTE_SHADER` / `SHADER_SAMPLED_READ` in between |
//! | normals (optional) | `SAMPLED` | as depth | as depth |
//! | output, [`OutputMode::Store`] | `COLOR_ATTACHMENT` | any layout (`UNDEFINED` allowed: every pixel is written) | [`EngineImage::after`]; written in `COLOR_ATTACHMENT_OPTIMAL` by `COLOR_ATTACHMENT_OUTPUT` / `COLOR_ATTACHMENT_WRITE` in between |
//! | output, [`OutputMode::Multiply`] | `COLOR_ATTACHMENT` | any layout but `UNDEFINED` (its contents are read) | as Store, plus `COLOR_ATTACHMENT_READ` |
//! | albedo and direct light ([`SurfaceDesc`], SSDO) | `SAMPLED` | any layout but `UNDEFINED` | as depth |
//! | bent normals, SSDO ([`DirectionalOutputDesc`]), [`DirectionalMode::Store`] | `COLOR_ATTACHMENT` | any layout (`UNDEFINED` allowed) | as the output's Store |
//! | SSDO, [`DirectionalMode::Add`] | `COLOR_ATTACHMENT` | any layout but `UNDEFINED` | as the output's Multiply |
//!
//! | buffer | needs | before the recorded commands | after |
//! |---|---|---|---|
//! | vertex buffer | `VERTEX_BUFFER` usage | the engine's writes made available to `VERTEX_ATTRIBUTE_INPUT` (a barrier, or the upload's submission waited for) | unchanged, only read |
//! | index buffer | `INDEX_BUFFER` usage | as the vertex buffer, for `INDEX_INPUT` | unchanged, only read |
//!
//! The recorded commands begin with the barriers from each `before` state to the crate's use,
//! and end with the barriers from the crate's use to each `after` state (an `after` layout of
//! `UNDEFINED` keeps the crate's layout). The crate's own resources carry their barriers
//! between frames themselves, so frames may be in flight concurrently. Nothing is submitted.
//!
//! [`AoPipeline`]: crate::pipeline::AoPipeline
//! [`AoPipeline::record`]: crate::pipeline::AoPipeline::record
//! [`InputDesc::Depth`]: crate::pipeline::InputDesc::Depth
//! [`InputDesc::Peel`]: crate::pipeline::InputDesc::Peel
//! [`EngineImage::before`]: crate::pipeline::EngineImage::before
//! [`EngineImage::after`]: crate::pipeline::EngineImage::after

pub mod ao_output;
pub mod depth_import;
pub mod directional_output;
pub mod surface;

pub use crate::pipeline::EngineImage;
pub use ao_output::{AoOutputPass, OutputMode};
pub use depth_import::{DepthImport, NormalEncoding, NormalSpace, NormalsDesc};
pub use directional_output::{
    DirectionalMode, DirectionalOutput, DirectionalOutputDesc, DirectionalOutputPass,
};
pub use surface::SurfaceDesc;

#[allow(unused_imports)] // rustdoc links
use crate::vk::{Gpu, Image};
