//! A minimal engine for the tests: its own instance (validation and synchronization
//! validation on, with the crate's message counter attached), device, queue, command buffers
//! with fences for frames in flight, and host-visible buffers, all in plain `ash`.
#![allow(dead_code)] // each test binary uses a different subset
use layered_ao::peel::VertexLayout;
use layered_ao::vk::ash::{self, vk};
use layered_ao::vk::{
    attach_validation_monitor, enable_required_features, required_device_extensions, ExternalDevice, Gpu,
    ValidationAttachment,
};

/// An engine's interleaved vertex, unlike the crate's own: 8 bytes of something else (a
/// texture coordinate, say), the position, the normal; 32 bytes in all.
pub const ENGINE_LAYOUT: VertexLayout = VertexLayout {
    position_format: vk::Format::R32G32B32_SFLOAT,
    stride_bytes: 32,
    position_offset_bytes: 8,
    normal: Some((vk::Format::R32G32B32_SFLOAT, 20)),
};

pub struct Engine {
    _entry: ash::Entry,
    pub instance: ash::Instance,
    pub physical: vk::PhysicalDevice,
    pub device: ash::Device,
    pub family: u32,
    pub queue: vk::Queue,
    pool: vk::CommandPool,
    pub frames: Vec<(vk::CommandBuffer, vk::Fence)>,
    memory: Vec<(vk::Buffer, vk::DeviceMemory)>,
    pub validation: Option<ValidationAttachment>,
}

impl Engine {
    pub fn new(frames_in_flight: usize) -> Engine {
        // SAFETY: loading the system's Vulkan loader; everything below follows the spec's
        // valid usage for instance, device and object creation, and `Drop` destroys in
        // reverse order after the device is idle.
        unsafe {
            let entry = ash::Entry::load().expect("Vulkan loader");
            let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
            let extensions = [
                ash::ext::debug_utils::NAME.as_ptr(),
                ash::ext::validation_features::NAME.as_ptr(),
            ];
            let enabled = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
            let mut features = vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled);
            let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_3);
            let info = vk::InstanceCreateInfo::default()
                .application_info(&app)
                .enabled_layer_names(&layers)
                .enabled_extension_names(&extensions)
                .push_next(&mut features);
            let instance = entry.create_instance(&info, None).expect("engine instance");
            let validation = Some(attach_validation_monitor(&entry, &instance).expect("messenger"));
            let physical = instance.enumerate_physical_devices().expect("devices")[0];
            let family = instance
                .get_physical_device_queue_family_properties(physical)
                .iter()
                .position(|q| {
                    q.queue_flags
                        .contains(vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE)
                })
                .expect("a graphics+compute family") as u32;
            let api = instance
                .get_physical_device_properties(physical)
                .api_version
                .min(vk::API_VERSION_1_3);
            assert!(
                api >= vk::API_VERSION_1_3,
                "the test engine is written for Vulkan 1.3"
            );
            let ext: Vec<_> = required_device_extensions(api)
                .iter()
                .map(|e| e.as_ptr())
                .collect();
            let mut core = vk::PhysicalDeviceFeatures::default();
            let mut v12 = vk::PhysicalDeviceVulkan12Features::default();
            let mut v13 = vk::PhysicalDeviceVulkan13Features::default();
            enable_required_features(&mut core, &mut v12, &mut v13);
            let priorities = [1.0];
            let queues = [vk::DeviceQueueCreateInfo::default()
                .queue_family_index(family)
                .queue_priorities(&priorities)];
            let info = vk::DeviceCreateInfo::default()
                .queue_create_infos(&queues)
                .enabled_extension_names(&ext)
                .enabled_features(&core)
                .push_next(&mut v12)
                .push_next(&mut v13);
            let device = instance
                .create_device(physical, &info, None)
                .expect("engine device");
            let queue = device.get_device_queue(family, 0);
            let pool = device
                .create_command_pool(
                    &vk::CommandPoolCreateInfo::default()
                        .queue_family_index(family)
                        .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER),
                    None,
                )
                .expect("pool");
            let cmds = device
                .allocate_command_buffers(
                    &vk::CommandBufferAllocateInfo::default()
                        .command_pool(pool)
                        .command_buffer_count(frames_in_flight as u32),
                )
                .expect("command buffers");
            let frames = cmds
                .into_iter()
                .map(|c| {
                    let signalled = vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED);
                    (c, device.create_fence(&signalled, None).expect("fence"))
                })
                .collect();
            Engine {
                _entry: entry,
                instance,
                physical,
                device,
                family,
                queue,
                pool,
                frames,
                memory: Vec::new(),
                validation,
            }
        }
    }

    /// The crate's context over this engine's instance, device and queue, with the crate's own
    /// allocator.
    ///
    /// # Safety
    /// The context and everything made with it are dropped before the engine, and the queue is
    /// used from one thread at a time.
    pub unsafe fn context(&self) -> Gpu {
        // SAFETY: the engine's objects belong together and were made with the crate's required
        // extensions and features; the caller keeps them alive longer than the context.
        unsafe {
            Gpu::from_external(ExternalDevice {
                instance: self.instance.clone(),
                instance_api_version: vk::API_VERSION_1_3,
                physical: self.physical,
                device: self.device.clone(),
                queue_family: self.family,
                queue: Some(self.queue),
                allocator: None,
            })
        }
        .expect("context over the engine's device")
    }

    /// A host-visible buffer holding `data`, as an engine's upload heap would give it.
    pub fn buffer(&mut self, data: &[u8], usage: vk::BufferUsageFlags) -> vk::Buffer {
        // SAFETY: valid create infos; the memory type is host-visible and coherent, so the
        // mapped write is visible to the device at the next submission.
        unsafe {
            let d = &self.device;
            let buffer = d
                .create_buffer(
                    &vk::BufferCreateInfo::default()
                        .size(data.len() as u64)
                        .usage(usage),
                    None,
                )
                .expect("buffer");
            let req = d.get_buffer_memory_requirements(buffer);
            let props = self.instance.get_physical_device_memory_properties(self.physical);
            let want = vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT;
            let index = (0..props.memory_type_count)
                .find(|&i| {
                    req.memory_type_bits & (1 << i) != 0
                        && props.memory_types[i as usize].property_flags.contains(want)
                })
                .expect("a host-visible memory type");
            let memory = d
                .allocate_memory(
                    &vk::MemoryAllocateInfo::default()
                        .allocation_size(req.size)
                        .memory_type_index(index),
                    None,
                )
                .expect("memory");
            d.bind_buffer_memory(buffer, memory, 0).expect("bind");
            let ptr = d
                .map_memory(memory, 0, req.size, vk::MemoryMapFlags::empty())
                .expect("map");
            std::ptr::copy_nonoverlapping(data.as_ptr(), ptr as *mut u8, data.len());
            d.unmap_memory(memory);
            self.memory.push((buffer, memory));
            buffer
        }
    }

    /// Waits for frame slot `i`'s previous submission and begins its command buffer.
    pub fn begin(&self, i: usize) -> vk::CommandBuffer {
        let (cmd, fence) = self.frames[i];
        // SAFETY: the fence and command buffer are this engine's; waiting on the fence
        // first means the command buffer is no longer pending when it is reset.
        unsafe {
            self.device
                .wait_for_fences(&[fence], true, u64::MAX)
                .expect("wait");
            self.device.reset_fences(&[fence]).expect("reset");
            self.device
                .reset_command_buffer(cmd, vk::CommandBufferResetFlags::empty())
                .expect("reset");
            self.device
                .begin_command_buffer(cmd, &vk::CommandBufferBeginInfo::default())
                .expect("begin");
        }
        cmd
    }

    /// Ends and submits frame slot `i`'s command buffer, without waiting.
    pub fn submit(&self, i: usize) {
        let (cmd, fence) = self.frames[i];
        // SAFETY: `cmd` is recording (begun in `begin`) and the queue is used from this
        // thread only.
        unsafe {
            self.device.end_command_buffer(cmd).expect("end");
            let cmds = [cmd];
            let submit = vk::SubmitInfo::default().command_buffers(&cmds);
            self.device
                .queue_submit(self.queue, &[submit], fence)
                .expect("submit");
        }
    }

    pub fn wait_idle(&self) {
        // SAFETY: no other thread uses the device.
        unsafe { self.device.device_wait_idle() }.expect("idle");
    }
}

impl Drop for Engine {
    fn drop(&mut self) {
        // SAFETY: the crate's context and objects were dropped by the test before the
        // engine; after the idle wait nothing is in use. The messenger goes after the
        // device (so leaks reported at device destruction are counted), before the instance.
        unsafe {
            let _ = self.device.device_wait_idle();
            for (b, m) in self.memory.drain(..) {
                self.device.destroy_buffer(b, None);
                self.device.free_memory(m, None);
            }
            for (_, f) in &self.frames {
                self.device.destroy_fence(*f, None);
            }
            self.device.destroy_command_pool(self.pool, None);
            self.device.destroy_device(None);
            self.validation = None;
            self.instance.destroy_instance(None);
        }
    }
}
