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
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

/// How to create a [`Gpu`].
#[derive(Clone, Debug, Default)]
pub struct GpuOptions {
    /// Enable the Khronos validation layer with synchronization validation. Also turned on by
    /// the environment variable `LAYERED_AO_VALIDATION=1`.
    pub validation: bool,
    pub device: DeviceChoice,
}

/// A Vulkan device with one graphics+compute queue and a memory allocator: either the crate's
/// own ([`Gpu::new`]) or an engine's, borrowed ([`Gpu::from_external`]).
#[derive(Clone)]
pub struct Gpu {
    pub(crate) shared: Arc<GpuShared>,
}

pub(crate) struct GpuShared {
    pub instance: Instance,
    pub physical: vk::PhysicalDevice,
    pub device: ash::Device,
    /// False for an engine's device: never waited on as a whole, never destroyed.
    pub owns_device: bool,
    /// `None` for an engine's device given without a queue: recording only.
    pub queue: Mutex<Option<vk::Queue>>,
    pub queue_family: u32,
    pub name: String,
    pub properties: vk::PhysicalDeviceProperties,
    pub timestamp_valid_bits: u32,
    /// `None` on devices whose core version has synchronization2 and dynamic rendering (1.3).
    pub sync2_ext: Option<ash::khr::synchronization2::Device>,
    pub dynamic_rendering_ext: Option<ash::khr::dynamic_rendering::Device>,
    pub push_descriptor_ext: ash::khr::push_descriptor::Device,
    pub allocator: AllocatorSlot,
    /// Device-memory allocations the crate made and has not freed yet (a shared allocator's
    /// report also lists the engine's own).
    pub live_allocations: AtomicUsize,
    /// A pool for one-shot command buffers (guarded: command pools are externally synchronised).
    pub one_shot_pool: Mutex<vk::CommandPool>,
    pub budget: DeviceBudget,
}

/// The crate's own allocator (dropped before the device), or an engine's shared one.
pub(crate) enum AllocatorSlot {
    /// Boxed: the allocator is large and the shared variant a pointer.
    Own(ManuallyDrop<Box<Mutex<Allocator>>>),
    Shared(Arc<Mutex<Allocator>>),
}

impl Gpu {
    pub fn new(options: &GpuOptions) -> VkResult<Self> {
        let validation = options.validation || instance::validation_requested_by_env();
        let instance = Instance::new(c"layered-ao", validation)?;
        let chosen = device::choose(&instance.raw, &options.device)?;
        let (device, queue) = device::create(&instance.raw, &chosen)?;
        let parts = Parts {
            instance,
            chosen,
            device,
            owns_device: true,
            queue: Some(queue),
            shared_allocator: None,
        };
        Self::assemble(parts)
    }

    /// Builds the context; on failure destroys the device if it is the crate's own.
    pub(crate) fn assemble(parts: Parts) -> VkResult<Self> {
        let Parts {
            instance,
            chosen,
            device,
            owns_device,
            queue,
            shared_allocator,
        } = parts;
        let destroy_own_device = |device: &ash::Device| {
            if owns_device {
                // SAFETY: nothing the crate created from the device is left.
                unsafe { device.destroy_device(None) };
            }
        };
        let allocator = match shared_allocator {
            Some(shared) => AllocatorSlot::Shared(shared),
            None => {
                let own = Allocator::new(&AllocatorCreateDesc {
                    instance: instance.raw.clone(),
                    device: device.clone(),
                    physical_device: chosen.physical,
                    debug_settings: Default::default(),
                    buffer_device_address: false,
                    allocation_sizes: Default::default(),
                });
                match own {
                    Ok(a) => AllocatorSlot::Own(ManuallyDrop::new(Box::new(Mutex::new(a)))),
                    Err(e) => {
                        destroy_own_device(&device);
                        return Err(e.into());
                    }
                }
            }
        };
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(chosen.queue_family)
            .flags(vk::CommandPoolCreateFlags::TRANSIENT | vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid device; the pool is destroyed in GpuShared::drop.
        let pool = match unsafe { device.create_command_pool(&pool_info, None) } {
            Ok(p) => p,
            Err(result) => {
                if let AllocatorSlot::Own(mut own) = allocator {
                    // SAFETY: dropped once, here, before the device it allocates from.
                    unsafe { ManuallyDrop::drop(&mut own) };
                }
                destroy_own_device(&device);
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
                owns_device,
                queue: Mutex::new(queue),
                queue_family: chosen.queue_family,
                name: chosen.name,
                properties: chosen.properties,
                timestamp_valid_bits: chosen.timestamp_valid_bits,
                sync2_ext,
                dynamic_rendering_ext,
                allocator,
                live_allocations: AtomicUsize::new(0),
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

    /// The driver as it names itself (`VkPhysicalDeviceDriverProperties`: e.g. "llvmpipe, Mesa
    /// 22.3.6 (LLVM 15.0.6)"), for reports that say which driver measured; `None` where the
    /// instance is older than Vulkan 1.1 and cannot ask.
    pub fn driver_info(&self) -> Option<String> {
        let instance = &self.shared.instance;
        if instance.api_version < vk::API_VERSION_1_1 {
            return None;
        }
        let mut driver = vk::PhysicalDeviceDriverProperties::default();
        let mut properties = vk::PhysicalDeviceProperties2::default().push_next(&mut driver);
        // SAFETY: a valid physical device of this instance, queried through core 1.1 (checked
        // above); the chained struct outlives the call.
        unsafe {
            instance
                .raw
                .get_physical_device_properties2(self.shared.physical, &mut properties)
        };
        let name = driver.driver_name_as_c_str().ok()?.to_string_lossy();
        let info = driver.driver_info_as_c_str().ok()?.to_string_lossy();
        Some(format!("{name}, {info}"))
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

    /// Number of live device-memory allocations the crate made (through its own allocator or a
    /// shared one) and has not freed.
    pub fn live_allocations(&self) -> usize {
        self.shared.live_allocations.load(Ordering::SeqCst)
    }

    /// Whether the context allocates through an engine's shared allocator.
    pub fn uses_shared_allocator(&self) -> bool {
        matches!(self.shared.allocator, AllocatorSlot::Shared(_))
    }

    /// Name and size in bytes of every live allocation of the allocator (for leak reports);
    /// with a shared allocator this includes the engine's own allocations.
    pub fn live_allocation_list(&self) -> Vec<(String, u64)> {
        self.shared
            .allocator()
            .generate_report()
            .allocations
            .into_iter()
            .map(|a| (a.name, a.size))
            .collect()
    }

    /// Bytes of live allocations of the allocator (the engine's included when it is shared).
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

    /// Waits until the GPU is idle: the whole device for the crate's own, the queue it was
    /// given for an engine's ([`VkError::NoQueue`] without one; the engine waits on its own
    /// fences then).
    pub fn wait_idle(&self) -> VkResult<()> {
        let queue = self.shared.queue_guard();
        if self.shared.owns_device {
            // SAFETY: the queue lock is held and the device has no other queue, so no
            // submission races the wait.
            return unsafe { self.shared.device.device_wait_idle() }.check("vkDeviceWaitIdle");
        }
        let q = (*queue).ok_or(VkError::NoQueue)?;
        // SAFETY: the engine promised (Gpu::from_external) not to use this queue from another
        // thread while the crate does; the lock serialises the crate's own uses.
        unsafe { self.shared.device.queue_wait_idle(q) }.check("vkQueueWaitIdle")
    }

    /// Whether the device, instance and queue are an engine's (see [`Gpu::from_external`]).
    pub fn is_external(&self) -> bool {
        !self.shared.owns_device
    }

    /// The queue family the context records for.
    pub fn queue_family(&self) -> u32 {
        self.shared.queue_family
    }

    /// The raw device (for engines and tests that record their own commands).
    pub fn device(&self) -> &ash::Device {
        &self.shared.device
    }
}

/// What [`Gpu::assemble`] is built from.
pub(crate) struct Parts {
    pub instance: Instance,
    pub chosen: Chosen,
    pub device: ash::Device,
    pub owns_device: bool,
    pub queue: Option<vk::Queue>,
    pub shared_allocator: Option<Arc<Mutex<Allocator>>>,
}

impl GpuShared {
    pub fn allocator(&self) -> MutexGuard<'_, Allocator> {
        let mutex: &Mutex<Allocator> = match &self.allocator {
            AllocatorSlot::Own(own) => own,
            AllocatorSlot::Shared(shared) => shared,
        };
        // A panic while holding the lock leaves the allocator consistent (its operations are
        // not interrupted halfway by our code), so a poisoned lock is still usable.
        mutex.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn queue(&self) -> Option<vk::Queue> {
        *self.queue_guard()
    }

    /// Held around every use of the queue.
    pub fn queue_guard(&self) -> MutexGuard<'_, Option<vk::Queue>> {
        self.queue.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn allocation_made(&self) {
        self.live_allocations.fetch_add(1, Ordering::SeqCst);
    }

    pub fn allocation_freed(&self) {
        self.live_allocations.fetch_sub(1, Ordering::SeqCst);
    }
}

impl Drop for GpuShared {
    fn drop(&mut self) {
        // SAFETY: this is the last reference: every resource holding an Arc<GpuShared> is gone,
        // so after the idle wait nothing uses the device (an engine's device is not waited on:
        // the engine promised in Gpu::from_external that its GPU work with the crate's objects
        // is complete, and only the pool, which the crate alone used, is destroyed); the own
        // allocator is dropped before the device it allocates from, and the instance (a field)
        // after the device. An engine's device and instance are left alive.
        unsafe {
            if self.owns_device {
                let _ = self.device.device_wait_idle();
            }
            let pool = *self.one_shot_pool.lock().unwrap_or_else(|p| p.into_inner());
            self.device.destroy_command_pool(pool, None);
            if let AllocatorSlot::Own(own) = &mut self.allocator {
                ManuallyDrop::drop(own);
            }
            if self.owns_device {
                self.device.destroy_device(None);
            }
        }
    }
}
