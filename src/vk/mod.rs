//! The thin Vulkan layer: the only module of the crate with `unsafe`.
//!
//! Owning wrappers (`Gpu`, `Buffer`, `Image`, `ComputePipeline`, `GpuTimer`) free what they own
//! on drop; `Recorder` turns declared resource uses into synchronization2 barriers, so passes
//! never place barriers by hand; `ValidationMonitor` counts what the validation layer reports.
//!
//! Engines bring their own objects: [`Gpu::from_external`] borrows an engine's instance,
//! device, queue and allocator, [`Image::from_external`] wraps an engine's image,
//! [`Recorder::external`] records into an engine's command buffer.

mod block;
mod budget;
mod device;
mod error;
mod external;
mod fullscreen;
mod gpu;
mod graphics;
mod instance;
mod memory;
#[cfg(feature = "serde")]
pub(crate) mod names;
mod pipeline;
mod recorder;
mod reflect;
mod submit;
mod sync;
mod timestamp;
mod validation;

pub use ash;
#[cfg(test)]
pub(crate) use block::check_block;
pub(crate) use block::gpu_block;
#[cfg(test)]
pub(crate) use block::BlockEntry;
pub use block::{GlslField, GpuBlock, HostMember};
pub use device::DeviceChoice;
pub use error::{VkError, VkResult};
pub use external::{
    check_device_support, enable_required_features, enable_required_features_khr, required_device_extensions,
    ExternalDevice,
};
pub use fullscreen::{Blend, FullscreenPipeline};
pub use gpu::{Gpu, GpuOptions};
pub use gpu_allocator;
pub use gpu_allocator::MemoryLocation;
pub use graphics::{index_bytes, vertex_format_supported, Draw, DrawItem, GraphicsDesc, GraphicsPipeline};
pub use instance::{validation_requested_by_env, VALIDATION_ENV};
pub use memory::{format_features, texel_bytes, Buffer, ExternalState, Image, ImageDesc};
pub use pipeline::{Bound, ComputePipeline, DescriptorSet, LayoutBinding};
pub use recorder::{Recorder, Use};
#[cfg(test)]
pub(crate) use reflect::reflect;
pub use reflect::{DescriptorKind, GlslType, Scalar};
pub use sync::Access;
pub use timestamp::{ticks_to_ms, GpuTimer, RegionTime};
pub use validation::{attach_validation_monitor, ValidationAttachment, ValidationCounts, ValidationMonitor};
