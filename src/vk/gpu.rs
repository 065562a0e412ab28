//! The GPU context: instance, device, queue and allocator, shared by everything created from it.
//!
//! Resources hold an `Arc<GpuShared>`, so the device outlives every buffer, image and pipeline
//! made from it no matter in which order the user drops them.

use super::budget::DeviceBudget;
use super::device::{self, Chosen, DeviceChoice};
use super::error::{Check, VkError, VkResult};
use super::instance::{self, Instance};
use super::validation::ValidationMonitor;
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex, MutexGuard};

/// How to create a [`Gpu`].
#[derive(Clone, Debug, Default)]
pub struct GpuOptions {
    /// Enable the Khronos validation layer with synchronization validation. Also turned on by
    /// the environment variable `LAYERED_AO_VALIDATION=1`.
    pub validation: bool,
    pub device: DeviceChoice,
}

/// A Vulkan device with one graphics+compute queue and a memory allocator.
#[derive(Clone)]
pub struct Gpu {
    pub(crate) shared: Arc<GpuShared>,
}

pub(crate) struct GpuShared {
    pub instance: Instance,
    pub physical: vk::PhysicalDevice,
    pub device: ash::Device,
    pub queue: Mutex<vk::Queue>,
    pub queue_family: u32,
    pub name: String,
    pub properties: vk::PhysicalDeviceProperties,
    pub timestamp_valid_bits: u32,
    /// `None` on devices whose core version has synchronization2 and dynamic rendering (1.3).
    pub sync2_ext: Option<ash::khr::synchronization2::Device>,
    pub dynamic_rendering_ext: Option<ash::khr::dynamic_rendering::Device>,
    pub push_descriptor_ext: ash::khr::push_descriptor::Device,
    pub allocator: ManuallyDrop<Mutex<Allocator>>,
    /// A pool for one-shot command buffers (guarded: command pools are externally synchronised).
    pub one_shot_pool: Mutex<vk::CommandPool>,
    pub budget: DeviceBudget,
}

impl Gpu {
    pub fn new(options: &GpuOptions) -> VkResult<Self> {
        let validation = options.validation || instance::validation_requested_by_env();
        let instance = Instance::new(c"layered-ao", validation)?;
        let chosen = device::choose(&instance.raw, &options.device)?;
        let (device, queue) = device::create(&instance.raw, &chosen)?;
        Self::assemble(instance, chosen, device, queue)
    }

    fn assemble(instance: Instance, chosen: Chosen, device: ash::Device, queue: vk::Queue) -> VkResult<Self> {
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.raw.clone(),
            device: device.clone(),
            physical_device: chosen.physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        });
        let allocator = match allocator {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: nothing was created from the device yet.
                unsafe { device.destroy_device(None) };
                return Err(e.into());
            }
        };
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(chosen.queue_family)
            .flags(vk::CommandPoolCreateFlags::TRANSIENT | vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid device; the pool is destroyed in GpuShared::drop.
        let pool = match unsafe { device.create_command_pool(&pool_info, None) } {
            Ok(p) => p,
            Err(result) => {
                drop(allocator);
                // SAFETY: nothing else was created from the device.
                unsafe { device.destroy_device(None) };
                return Err(VkError::Api {
                    call: "vkCreateCommandPool",
                    result,
                });
            }
        };
        let core13 = chosen.api_version >= vk::API_VERSION_1_3 && instance.api_version >= vk::API_VERSION_1_3;
        let (sync2_ext, dynamic_rendering_ext) = if core13 {
            (None, None)
        } else {
            (
                Some(ash::khr::synchronization2::Device::new(&instance.raw, &device)),
                Some(ash::khr::dynamic_rendering::Device::new(&instance.raw, &device)),
            )
        };
        let push_descriptor_ext = ash::khr::push_descriptor::Device::new(&instance.raw, &device);
        // SAFETY: plain query of a valid physical device.
        let memory = unsafe {
            instance
                .raw
                .get_physical_device_memory_properties(chosen.physical)
        };
        Ok(Self {
            shared: Arc::new(GpuShared {
                push_descriptor_ext,
                physical: chosen.physical,
                device,
                queue: Mutex::new(queue),
                queue_family: chosen.queue_family,
                name: chosen.name,
                properties: chosen.properties,
                timestamp_valid_bits: chosen.timestamp_valid_bits,
                sync2_ext,
                dynamic_rendering_ext,
                allocator: ManuallyDrop::new(Mutex::new(allocator)),
                one_shot_pool: Mutex::new(pool),
                budget: DeviceBudget::new(&memory),
                instance,
            }),
        })
    }

    /// The device's name as the driver reports it (e.g. "llvmpipe (LLVM 15.0.6, 256 bits)").
    pub fn device_name(&self) -> &str {
        &self.shared.name
    }

    /// The validation monitor, when validation is on.
    pub fn validation(&self) -> Option<Arc<ValidationMonitor>> {
        self.shared.instance.monitor.clone()
    }

    pub fn properties(&self) -> &vk::PhysicalDeviceProperties {
        &self.shared.properties
    }

    /// Nanoseconds per timestamp tick.
    pub fn timestamp_period_ns(&self) -> f64 {
        self.shared.properties.limits.timestamp_period as f64
    }

    /// Refuses with [`VkError::MissingFeature`] unless the device has every named feature.
    /// The crate's own requirements are checked at creation; this lets callers (and tests)
    /// check more.
    pub fn require_features(&self, names: &[&'static str]) -> VkResult<()> {
        let chosen = Chosen {
            physical: self.shared.physical,
            name: self.shared.name.clone(),
            api_version: self.shared.properties.api_version,
            queue_family: self.shared.queue_family,
            properties: self.shared.properties,
            timestamp_valid_bits: self.shared.timestamp_valid_bits,
        };
        device::check_feature_names(&self.shared.instance.raw, &chosen, names)
    }

    /// Number of live device-memory allocations made through the crate's allocator.
    pub fn live_allocations(&self) -> usize {
        self.shared.allocator().generate_report().allocations.len()
    }

    /// Name and size in bytes of every live allocation (for leak reports).
    pub fn live_allocation_list(&self) -> Vec<(String, u64)> {
        self.shared
            .allocator()
            .generate_report()
            .allocations
            .into_iter()
            .map(|a| (a.name, a.size))
            .collect()
    }

    /// Bytes of live allocations made through the crate's allocator.
    pub fn live_allocation_bytes(&self) -> u64 {
        self.shared
            .allocator()
            .generate_report()
            .allocations
            .iter()
            .map(|a| a.size)
            .sum()
    }

    /// Size in bytes of the device-local memory heap the crate allocates its images from.
    pub fn device_heap_bytes(&self) -> u64 {
        self.shared.budget.heap_bytes()
    }

    /// Bytes of device-local memory the crate holds now (its account against
    /// [`Gpu::device_heap_bytes`]; see `VkError::OutOfDeviceMemory`).
    pub fn device_bytes_held(&self) -> u64 {
        self.shared.budget.live_bytes()
    }

    pub fn wait_idle(&self) -> VkResult<()> {
        let _queue = self.shared.queue();
        // SAFETY: the queue lock is held, so no submission races the wait.
        unsafe { self.shared.device.device_wait_idle() }.check("vkDeviceWaitIdle")
    }
}

impl GpuShared {
    pub fn allocator(&self) -> MutexGuard<'_, Allocator> {
        // A panic while holding the lock leaves the allocator consistent (its operations are
        // not interrupted halfway by our code), so a poisoned lock is still usable.
        self.allocator.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn queue(&self) -> MutexGuard<'_, vk::Queue> {
        self.queue.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl Drop for GpuShared {
    fn drop(&mut self) {
        // SAFETY: this is the last reference: every resource holding an Arc<GpuShared> is gone,
        // so after the idle wait nothing uses the device; the allocator is dropped before the
        // device it allocates from, and the instance (a field) after the device.
        unsafe {
            let _ = self.device.device_wait_idle();
            let pool = *self.one_shot_pool.lock().unwrap_or_else(|p| p.into_inner());
            self.device.destroy_command_pool(pool, None);
            ManuallyDrop::drop(&mut self.allocator);
            self.device.destroy_device(None);
        }
    }
}
