//! Owned buffers and images. Each frees its memory and handles on drop and remembers its last
//! synchronisation state, which the recorder uses to derive barriers.

use super::error::{Check, VkError, VkResult};
use super::gpu::{Gpu, GpuShared};
use super::sync::State;
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::{Arc, Mutex};

/// A buffer with its own allocation.
pub struct Buffer {
    gpu: Arc<GpuShared>,
    pub(crate) raw: vk::Buffer,
    allocation: Option<Allocation>,
    size_bytes: u64,
    pub usage: vk::BufferUsageFlags,
    /// Bytes taken from the device budget (device-local buffers only), returned on drop.
    budget_bytes: u64,
    pub(crate) state: Mutex<State>,
}

/// A 2-D image (optionally layered) with one view over all its array layers.
pub struct Image {
    gpu: Arc<GpuShared>,
    pub(crate) raw: vk::Image,
    pub(crate) view: vk::ImageView,
    allocation: Option<Allocation>,
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    pub usage: vk::ImageUsageFlags,
    pub(crate) aspect: vk::ImageAspectFlags,
    size_bytes: u64,
    /// Bytes taken from the device budget, returned on drop.
    budget_bytes: u64,
    pub(crate) state: Mutex<State>,
}

/// What an image is for.
#[derive(Clone, Copy, Debug)]
pub struct ImageDesc {
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    pub usage: vk::ImageUsageFlags,
}

impl Buffer {
    /// `location`: `GpuOnly` for device data, `CpuToGpu` for uploads, `GpuToCpu` for readback.
    pub fn new(
        gpu: &Gpu,
        size_bytes: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
        name: &str,
    ) -> VkResult<Self> {
        if size_bytes == 0 {
            return Err(VkError::InvalidArgument(format!("buffer {name}: size 0")));
        }
        let shared = gpu.shared.clone();
        let info = vk::BufferCreateInfo::default()
            .size(size_bytes)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid device and create info; destroyed in Drop or on the error path below.
        let raw = unsafe { shared.device.create_buffer(&info, None) }.check("vkCreateBuffer")?;
        // SAFETY: `raw` is a valid buffer of this device.
        let requirements = unsafe { shared.device.get_buffer_memory_requirements(raw) };
        // Host-visible buffers (staging, readback) may live in system memory on discrete GPUs,
        // so only device-local ones are held against the device heap.
        let budget_bytes = match location {
            MemoryLocation::GpuOnly => requirements.size,
            _ => 0,
        };
        if let Err(e) = shared.budget.reserve(budget_bytes, name) {
            // SAFETY: the buffer is unused and unbound.
            unsafe { shared.device.destroy_buffer(raw, None) };
            return Err(e);
        }
        let allocation = shared.allocator().allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(a) => a,
            Err(e) => {
                shared.budget.release(budget_bytes);
                // SAFETY: the buffer is unused and unbound.
                unsafe { shared.device.destroy_buffer(raw, None) };
                return Err(e.into());
            }
        };
        // SAFETY: memory and offset come from an allocation made for these requirements.
        if let Err(result) = unsafe {
            shared
                .device
                .bind_buffer_memory(raw, allocation.memory(), allocation.offset())
        } {
            let _ = shared.allocator().free(allocation);
            shared.budget.release(budget_bytes);
            // SAFETY: the buffer is unused.
            unsafe { shared.device.destroy_buffer(raw, None) };
            return Err(VkError::Api {
                call: "vkBindBufferMemory",
                result,
            });
        }
        Ok(Self {
            gpu: shared,
            raw,
            allocation: Some(allocation),
            size_bytes,
            usage,
            budget_bytes,
            state: Mutex::new(State::FRESH),
        })
    }

    pub fn size_bytes(&self) -> u64 {
        self.size_bytes
    }

    /// The mapped bytes of a host-visible buffer; `None` for device-local memory.
    pub fn mapped(&self) -> Option<&[u8]> {
        self.allocation.as_ref()?.mapped_slice()
    }

    pub fn mapped_mut(&mut self) -> Option<&mut [u8]> {
        self.allocation.as_mut()?.mapped_slice_mut()
    }

    /// Copies `data` to the start of a host-visible buffer.
    pub fn write_bytes(&mut self, data: &[u8]) -> VkResult<()> {
        let len = data.len();
        let size = self.size_bytes;
        let dst = self
            .mapped_mut()
            .ok_or_else(|| VkError::InvalidArgument("buffer is not host-visible".into()))?;
        if len > dst.len() {
            return Err(VkError::InvalidArgument(format!(
                "{len} bytes do not fit a {size}-byte buffer"
            )));
        }
        dst[..len].copy_from_slice(data);
        Ok(())
    }

    pub fn handle(&self) -> vk::Buffer {
        self.raw
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        if let Some(a) = self.allocation.take() {
            let _ = self.gpu.allocator().free(a);
        }
        self.gpu.budget.release(self.budget_bytes);
        // SAFETY: the owner guarantees the GPU no longer uses the buffer (every submission of
        // the crate waits on its fence before returning).
        unsafe { self.gpu.device.destroy_buffer(self.raw, None) };
    }
}

impl Image {
    pub fn new(gpu: &Gpu, desc: &ImageDesc, name: &str) -> VkResult<Self> {
        if desc.width == 0 || desc.height == 0 || desc.layers == 0 {
            return Err(VkError::InvalidArgument(format!(
                "image {name}: extent {}x{}x{} has a zero dimension",
                desc.width, desc.height, desc.layers
            )));
        }
        let limits = &gpu.shared.properties.limits;
        if desc.width > limits.max_image_dimension2_d
            || desc.height > limits.max_image_dimension2_d
            || desc.layers > limits.max_image_array_layers
        {
            return Err(VkError::InvalidArgument(format!(
                "image {name}: {}x{}x{} exceeds the device limits ({} px, {} layers)",
                desc.width,
                desc.height,
                desc.layers,
                limits.max_image_dimension2_d,
                limits.max_image_array_layers
            )));
        }
        let shared = gpu.shared.clone();
        let aspect = aspect_of(desc.format);
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(desc.format)
            .extent(vk::Extent3D {
                width: desc.width,
                height: desc.height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(desc.layers)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: valid device and create info; destroyed in Drop or on the error paths.
        let raw = unsafe { shared.device.create_image(&info, None) }.check("vkCreateImage")?;
        // SAFETY: `raw` is a valid image of this device.
        let requirements = unsafe { shared.device.get_image_memory_requirements(raw) };
        let budget_bytes = requirements.size;
        if let Err(e) = shared.budget.reserve(budget_bytes, name) {
            // SAFETY: the image is unused and unbound.
            unsafe { shared.device.destroy_image(raw, None) };
            return Err(e);
        }
        let allocation = match shared.allocator().allocate(&AllocationCreateDesc {
            name,
            requirements,
            location: MemoryLocation::GpuOnly,
            linear: false,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        }) {
            Ok(a) => a,
            Err(e) => {
                shared.budget.release(budget_bytes);
                // SAFETY: the image is unused and unbound.
                unsafe { shared.device.destroy_image(raw, None) };
                return Err(e.into());
            }
        };
        let size_bytes = allocation.size();
        // SAFETY: memory and offset come from an allocation made for these requirements.
        let bound = unsafe {
            shared
                .device
                .bind_image_memory(raw, allocation.memory(), allocation.offset())
        };
        let view = bound.check("vkBindImageMemory").and_then(|()| {
            let view_info = vk::ImageViewCreateInfo::default()
                .image(raw)
                .view_type(if desc.layers > 1 {
                    vk::ImageViewType::TYPE_2D_ARRAY
                } else {
                    vk::ImageViewType::TYPE_2D
                })
                .format(desc.format)
                .subresource_range(full_range(aspect, desc.layers));
            // SAFETY: the image is bound to memory and the range lies inside it.
            unsafe { shared.device.create_image_view(&view_info, None) }.check("vkCreateImageView")
        });
        let view = match view {
            Ok(v) => v,
            Err(e) => {
                let _ = shared.allocator().free(allocation);
                shared.budget.release(budget_bytes);
                // SAFETY: the image is unused.
                unsafe { shared.device.destroy_image(raw, None) };
                return Err(e);
            }
        };
        Ok(Self {
            gpu: shared,
            raw,
            view,
            allocation: Some(allocation),
            format: desc.format,
            width: desc.width,
            height: desc.height,
            layers: desc.layers,
            usage: desc.usage,
            aspect,
            size_bytes,
            budget_bytes,
            state: Mutex::new(State::FRESH),
        })
    }

    /// Bytes of device memory the image occupies (what the allocator handed out for it).
    pub fn size_bytes(&self) -> u64 {
        self.size_bytes
    }

    pub fn handle(&self) -> vk::Image {
        self.raw
    }

    pub fn view(&self) -> vk::ImageView {
        self.view
    }

    pub(crate) fn range(&self) -> vk::ImageSubresourceRange {
        full_range(self.aspect, self.layers)
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        // SAFETY: as for Buffer: the crate waits for its submissions, so the GPU is done.
        unsafe { self.gpu.device.destroy_image_view(self.view, None) };
        if let Some(a) = self.allocation.take() {
            let _ = self.gpu.allocator().free(a);
        }
        self.gpu.budget.release(self.budget_bytes);
        // SAFETY: the view over it was destroyed above.
        unsafe { self.gpu.device.destroy_image(self.raw, None) };
    }
}

pub(crate) fn aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    match format {
        vk::Format::D16_UNORM | vk::Format::D32_SFLOAT | vk::Format::X8_D24_UNORM_PACK32 => {
            vk::ImageAspectFlags::DEPTH
        }
        vk::Format::D24_UNORM_S8_UINT | vk::Format::D32_SFLOAT_S8_UINT | vk::Format::D16_UNORM_S8_UINT => {
            vk::ImageAspectFlags::DEPTH
        }
        _ => vk::ImageAspectFlags::COLOR,
    }
}

pub(crate) fn full_range(aspect: vk::ImageAspectFlags, layers: u32) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: aspect,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: layers,
    }
}

/// Bytes per texel of the formats the crate reads back.
pub fn texel_bytes(format: vk::Format) -> Option<u32> {
    Some(match format {
        vk::Format::R8_UNORM | vk::Format::R8_UINT => 1,
        vk::Format::R16_SFLOAT | vk::Format::R8G8_UNORM | vk::Format::D16_UNORM => 2,
        vk::Format::R32_SFLOAT
        | vk::Format::R32_UINT
        | vk::Format::R16G16_SFLOAT
        | vk::Format::R8G8B8A8_UNORM
        | vk::Format::D32_SFLOAT => 4,
        vk::Format::R32G32_SFLOAT | vk::Format::R16G16B16A16_SFLOAT => 8,
        vk::Format::R32G32B32A32_SFLOAT => 16,
        _ => return None,
    })
}
