//! The engine-facing API: ambient occlusion recorded into an engine's own command buffer, from
//! the engine's own device, depth buffer and (optionally) normals, into the engine's own image.
//!
//! 1. Make a context from the engine's objects: [`Gpu::from_external`] (the device must have
//!    [`crate::vk::required_device_extensions`] and [`crate::vk::enable_required_features`]).
//! 2. Wrap the engine's images once: [`Image::from_external`] (the crate creates only a view).
//! 3. Create an [`AoRenderer`] for (size, settings, input formats, output).
//! 4. Every frame, [`AoRenderer::record`] into the engine's command buffer, naming for each
//!    engine image the state it is in before and the state to leave it in after.
//!
//! For multi-layer AO from the engine's geometry instead of its depth buffer, a
//! [`PeelRenderer`] depth-peels the engine's vertex and index buffers (see [`peel_input`]).
//!
//! What each input must be, before the recorded commands and after them:
//!
//! | image | usage it needs | before (the engine says, in [`EngineImage::before`]) | after |
//! |---|---|---|---|
//! | depth | `SAMPLED` | any layout but `UNDEFINED`, with the stage/access of its last write (e.g. `DEPTH_ATTACHMENT_OPTIMAL`, `LATE_FRAGMENT_TESTS`, `DEPTH_STENCIL_ATTACHMENT_WRITE`) | [`EngineImage::after`]; read in `SHADER_READ_ONLY_OPTIMAL` by `COMPUTE_SHADER` / `SHADER_SAMPLED_READ` in between |
//! | normals (optional) | `SAMPLED` | as depth | as depth |
//! | output, [`OutputMode::Store`] | `COLOR_ATTACHMENT` | any layout (`UNDEFINED` allowed: every pixel is written) | [`EngineImage::after`]; written in `COLOR_ATTACHMENT_OPTIMAL` by `COLOR_ATTACHMENT_OUTPUT` / `COLOR_ATTACHMENT_WRITE` in between |
//! | output, [`OutputMode::Multiply`] | `COLOR_ATTACHMENT` | any layout but `UNDEFINED` (its contents are read) | as Store, plus `COLOR_ATTACHMENT_READ` |
//!
//! The recorded commands begin with the barriers from each `before` state to the crate's use,
//! and end with the barriers from the crate's use to each `after` state (an `after` layout of
//! `UNDEFINED` keeps the crate's layout). The crate's own resources carry their barriers
//! between frames themselves, so frames may be in flight concurrently. Nothing is submitted.

pub mod ao_output;
pub mod depth_import;
pub mod peel_input;
mod renderer;

pub use ao_output::{AoOutputPass, OutputMode};
pub use depth_import::{DepthImport, NormalEncoding, NormalSpace, NormalsDesc};
pub use peel_input::{PeelFrame, PeelRenderer, PeelRendererDesc};
pub use renderer::{AoRenderer, EngineImage, FrameInputs, RendererDesc};

use crate::ao::AoError;
use crate::vk::ash::vk;
use crate::vk::VkError;
#[allow(unused_imports)] // rustdoc links
use crate::vk::{Gpu, Image};
use std::fmt;

/// What the engine-facing API refuses, and why.
#[derive(Debug)]
pub enum EngineError {
    /// From the Vulkan layer; includes [`VkError::MissingUsage`] (an image lacks a usage flag)
    /// and [`VkError::UnsupportedFormat`] (a format the crate does not accept or the device
    /// cannot use that way).
    Vk(VkError),
    /// From the AO pass (invalid settings).
    Ao(AoError),
    /// From the depth peel of the engine's geometry ([`PeelRenderer`]): buffers, vertex layout,
    /// index ranges, draws ([`crate::peel::InputError`]) or peel settings.
    Peel(crate::peel::PeelError),
    /// An image's size differs from the renderer's.
    SizeMismatch {
        image: &'static str,
        expected_px: (u32, u32),
        found_px: (u32, u32),
    },
    /// An image's format differs from the one the renderer was created for.
    FormatMismatch {
        image: &'static str,
        expected: vk::Format,
        found: vk::Format,
    },
    /// Inputs that do not fit the renderer's description (normals given or missing, an
    /// `UNDEFINED` before-layout where contents are needed).
    InvalidInput(String),
}

impl fmt::Display for EngineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EngineError::Vk(e) => write!(f, "engine integration: {e}"),
            EngineError::Ao(e) => write!(f, "engine integration: {e}"),
            EngineError::Peel(e) => write!(f, "engine integration: {e}"),
            EngineError::SizeMismatch {
                image,
                expected_px,
                found_px,
            } => write!(
                f,
                "engine integration: {image} is {}x{} px, the renderer {}x{} px",
                found_px.0, found_px.1, expected_px.0, expected_px.1
            ),
            EngineError::FormatMismatch {
                image,
                expected,
                found,
            } => write!(
                f,
                "engine integration: {image} has format {found:?}, the renderer was made for {expected:?}"
            ),
            EngineError::InvalidInput(m) => write!(f, "engine integration: {m}"),
        }
    }
}

impl std::error::Error for EngineError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            EngineError::Vk(e) => Some(e),
            EngineError::Ao(e) => Some(e),
            EngineError::Peel(e) => Some(e),
            _ => None,
        }
    }
}

impl From<VkError> for EngineError {
    fn from(e: VkError) -> Self {
        EngineError::Vk(e)
    }
}

impl From<AoError> for EngineError {
    fn from(e: AoError) -> Self {
        match e {
            AoError::Vk(v) => EngineError::Vk(v),
            other => EngineError::Ao(other),
        }
    }
}

impl From<crate::peel::PeelError> for EngineError {
    fn from(e: crate::peel::PeelError) -> Self {
        match e {
            crate::peel::PeelError::Vk(v) => EngineError::Vk(v),
            other => EngineError::Peel(other),
        }
    }
}
