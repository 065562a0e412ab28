//! Contexts over an engine's Vulkan objects: the crate borrows the engine's instance, device,
//! queue and (optionally) gpu-allocator, destroys none of them, and frees only what it made.

use super::device;
use super::error::VkResult;
use super::gpu::{Gpu, Parts};
use super::instance::Instance;
use ash::vk;
use gpu_allocator::vulkan::Allocator;
use std::sync::{Arc, Mutex};

/// An engine's Vulkan objects, for [`Gpu::from_external`].
pub struct ExternalDevice {
    /// The engine's instance (ash's function table; the crate never destroys it).
    pub instance: ash::Instance,
    /// The `apiVersion` the engine created its instance with (`VkApplicationInfo`): core 1.3
    /// entry points are only used when both it and the device's version are 1.3 or newer.
    pub instance_api_version: u32,
    pub physical: vk::PhysicalDevice,
    /// The engine's device, created with [`required_device_extensions`] and the features of
    /// [`enable_required_features`] enabled.
    pub device: ash::Device,
    /// The family of the queue the engine will submit the crate's commands on; it must do
    /// graphics, compute and timestamps.
    pub queue_family: u32,
    /// A queue of that family for the crate's own submissions (uploads, readback, the
    /// one-shot helpers): `None` makes the context record-only, and every submitting call
    /// then returns [`crate::vk::VkError::NoQueue`].
    pub queue: Option<vk::Queue>,
    /// The engine's gpu-allocator, made for this device, to share; `None` gives the crate an
    /// allocator of its own on the engine's device.
    pub allocator: Option<Arc<Mutex<Allocator>>>,
}

pub use device::{
    check_device_support, enable_required_features, enable_required_features_khr, required_device_extensions,
};

impl Gpu {
    /// A context over an engine's device. The crate destroys only what it creates (its
    /// images, buffers, pipelines, views, one command pool and, without a shared allocator,
    /// its own allocator); the engine's instance, device, queue and allocator stay the
    /// engine's. Support is checked ([`check_device_support`]); the enabled features cannot be.
    ///
    /// Validation is the engine's: its instance layers and debug messenger see the crate's
    /// calls like its own ([`crate::vk::attach_validation_monitor`] counts them for tests).
    ///
    /// # Safety
    /// - `instance`, `physical` and `device` are live and belong together, and `device` was
    ///   created with the extensions of [`required_device_extensions`] and every feature of
    ///   [`enable_required_features`] enabled, with a queue of `queue_family`;
    /// - `queue`, when given, is a queue of `queue_family` of `device`, and the engine does not
    ///   use it from another thread while a submitting call of the crate runs;
    /// - `allocator`, when given, was made for this instance, physical device and device;
    /// - all of them outlive the returned context and everything made from it, and before any
    ///   of the crate's objects is dropped the GPU has finished every command that uses it
    ///   (the crate does not wait on an engine's device).
    pub unsafe fn from_external(external: ExternalDevice) -> VkResult<Gpu> {
        let chosen = device::external_chosen(&external.instance, external.physical, external.queue_family)?;
        let instance = Instance::borrowed(external.instance, external.instance_api_version);
        Gpu::assemble(Parts {
            instance,
            chosen,
            device: external.device,
            owns_device: false,
            queue: external.queue,
            shared_allocator: external.allocator,
        })
    }
}
