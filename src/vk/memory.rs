//! Owned buffers and images. Each frees its memory and handles on drop and remembers its last
//! synchronisation state, which the recorder uses to derive barriers.

use super::error::{Check, VkError, VkResult};
use super::gpu::{Gpu, GpuShared};
use super::sync::{Access, State};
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
    /// Made by [`Buffer::from_external`]: the handle belongs to the engine and is never
    /// destroyed here.
    external: bool,
}

/// A 2-D image (optionally layered) with one view over all its array layers: the crate's own
/// ([`Image::new`]) or an engine's, wrapped without taking ownership ([`Image::from_external`]).
pub struct Image {
    gpu: Arc<GpuShared>,
    pub(crate) raw: vk::Image,
    pub(crate) view: vk::ImageView,
    allocation: Option<Allocation>,
    /// False for an engine's image: only the view is the crate's to destroy.
    owns_image: bool,
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    pub usage: vk::ImageUsageFlags,
    /// The aspect the view and copies use (depth only for depth/stencil formats).
    pub(crate) aspect: vk::ImageAspectFlags,
    size_bytes: u64,
    /// Bytes taken from the device budget, returned on drop.
    budget_bytes: u64,
    pub(crate) state: Mutex<State>,
}

/// What an image is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImageDesc {
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    pub usage: vk::ImageUsageFlags,
}

impl ImageDesc {
    /// A 2D image of one layer: what every target but a G-buffer's layer array is.
    pub fn single_layer(format: vk::Format, width: u32, height: u32, usage: vk::ImageUsageFlags) -> Self {
        Self {
            format,
            width,
            height,
            layers: 1,
            usage,
        }
    }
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
        shared.allocation_made();
        Ok(Self {
            gpu: shared,
            raw,
            allocation: Some(allocation),
            size_bytes,
            usage,
            budget_bytes,
            state: Mutex::new(State::FRESH),
            external: false,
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

    /// Whether the buffer belongs to an engine ([`Buffer::from_external`]).
    pub fn is_external(&self) -> bool {
        self.external
    }
}

/// The usages an engine's buffer may be wrapped for: the depth peel reads vertices and indices
/// and nothing else of an engine's buffers.
const EXTERNAL_BUFFER_USAGES: vk::BufferUsageFlags = vk::BufferUsageFlags::from_raw(
    vk::BufferUsageFlags::VERTEX_BUFFER.as_raw() | vk::BufferUsageFlags::INDEX_BUFFER.as_raw(),
);

impl Buffer {
    /// Wraps a buffer the engine created and owns, so that crate passes can read it (the depth
    /// peel's vertex and index input). The wrapper never destroys the buffer nor frees its
    /// memory; dropping it only forgets the handle.
    ///
    /// `usage` is what the engine created the buffer with; it must contain `VERTEX_BUFFER` or
    /// `INDEX_BUFFER` (the crate reads nothing else of an engine's buffers), which passes check
    /// again for the role they use the buffer in. The wrapper starts with no recorded use: the
    /// engine makes its own writes (uploads) available to the vertex-input stage before the
    /// crate's commands run, with a barrier or by waiting for the upload's submission.
    ///
    /// # Safety
    /// The caller promises what the crate cannot check:
    /// - `raw` is a live buffer created on this [`Gpu`]'s device, bound to memory, at least
    ///   `size_bytes` long, with (at least) the usage flags `usage` names;
    /// - it stays alive, bound, and unwritten by the engine while any command buffer recorded
    ///   with this wrapper may execute, and until the wrapper is dropped;
    /// - for an index buffer: every index a draw reads, plus the draw's vertex offset, names a
    ///   vertex inside the vertex buffer it is drawn with (the crate never reads the indices on
    ///   the host, and the device need not check them).
    pub unsafe fn from_external(
        gpu: &Gpu,
        raw: vk::Buffer,
        size_bytes: u64,
        usage: vk::BufferUsageFlags,
    ) -> VkResult<Self> {
        if raw == vk::Buffer::null() {
            return Err(VkError::InvalidArgument("external buffer: null handle".into()));
        }
        if size_bytes == 0 {
            return Err(VkError::InvalidArgument("external buffer: size 0".into()));
        }
        if !usage.intersects(EXTERNAL_BUFFER_USAGES) {
            return Err(VkError::InvalidArgument(format!(
                "external buffer: usage {usage:?} has neither VERTEX_BUFFER nor INDEX_BUFFER"
            )));
        }
        Ok(Self {
            gpu: gpu.shared.clone(),
            raw,
            allocation: None,
            size_bytes,
            usage,
            // The engine's memory: not the crate's to account for.
            budget_bytes: 0,
            state: Mutex::new(State::FRESH),
            external: true,
        })
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        if self.external {
            // The engine owns the handle and its memory (see `from_external`).
            return;
        }
        if let Some(a) = self.allocation.take() {
            let _ = self.gpu.allocator().free(a);
            self.gpu.allocation_freed();
        }
        self.gpu.budget.release(self.budget_bytes);
        // SAFETY: the owner guarantees the GPU no longer uses the buffer (every submission of
        // the crate waits on its fence before returning).
        unsafe { self.gpu.device.destroy_buffer(self.raw, None) };
    }
}

impl Image {
    pub fn new(gpu: &Gpu, desc: &ImageDesc, name: &str) -> VkResult<Self> {
        check_extent(gpu, desc, name)?;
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
        shared.allocation_made();
        Ok(Self {
            gpu: shared,
            raw,
            view,
            allocation: Some(allocation),
            owns_image: true,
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

    /// The range barriers cover: every aspect of the format. Without
    /// `separateDepthStencilLayouts` a layout transition of a depth/stencil image must name
    /// both aspects, even where only depth is read.
    pub(crate) fn range(&self) -> vk::ImageSubresourceRange {
        full_range(barrier_aspect_of(self.format), self.layers)
    }

    /// Whether this wraps an engine's image ([`Image::from_external`]).
    pub fn is_external(&self) -> bool {
        !self.owns_image
    }

    /// Tells the tracker how the image was last used outside the crate: the next use the crate
    /// declares waits for `state.stage`/`state.access` and transitions from `state.layout`. An
    /// engine calls it (or lets [`crate::engine`] call it) whenever its own commands touched
    /// the image since the crate last did. A wrong state gives wrong barriers, which the
    /// validation layer reports as hazards or layout mismatches.
    pub fn set_external_state(&self, state: ExternalState) {
        *self.state.lock().unwrap_or_else(|p| p.into_inner()) = state.tracked();
    }

    /// The layout the tracker believes the image is in now (after the commands recorded so far).
    pub fn tracked_layout(&self) -> vk::ImageLayout {
        self.state.lock().unwrap_or_else(|p| p.into_inner()).layout
    }

    /// Wraps an engine's image without taking ownership: the crate creates (and on drop
    /// destroys) only a view over it, with the depth aspect for depth and depth/stencil formats
    /// (so `D24_UNORM_S8_UINT` can be sampled as depth), over every array layer.
    ///
    /// `desc` must describe the image as the engine created it (format, extent, layers, usage):
    /// Vulkan cannot be asked for these. `state` is how the engine last used it, see
    /// [`Image::set_external_state`]. Refused with typed errors: a zero or too large extent
    /// ([`VkError::InvalidArgument`]), an undefined format or one whose format features on
    /// this device do not allow the declared usage ([`VkError::UnsupportedFormat`]).
    ///
    /// # Safety
    /// `raw` must be a live 2-D, single-sample, single-mip, optimal-tiling image of the
    /// context's device (one made with [`Gpu::from_external`] from the engine's device),
    /// created with exactly `desc`, bound to memory, with exclusive sharing on the context's
    /// queue family; it must outlive the returned wrapper, and the GPU must be done with every
    /// command the crate recorded against it before the wrapper is dropped.
    pub unsafe fn from_external(
        gpu: &Gpu,
        raw: vk::Image,
        desc: &ImageDesc,
        state: ExternalState,
        name: &str,
    ) -> VkResult<Self> {
        check_extent(gpu, desc, name)?;
        check_format_features(gpu, desc, name)?;
        let aspect = aspect_of(desc.format);
        let view_info = vk::ImageViewCreateInfo::default()
            .image(raw)
            .view_type(if desc.layers > 1 {
                vk::ImageViewType::TYPE_2D_ARRAY
            } else {
                vk::ImageViewType::TYPE_2D
            })
            .format(desc.format)
            .subresource_range(full_range(aspect, desc.layers));
        // SAFETY: the caller promises `raw` is a live image of this device matching `desc`; the
        // range lies inside it. The view is destroyed in Drop.
        let view =
            unsafe { gpu.shared.device.create_image_view(&view_info, None) }.check("vkCreateImageView")?;
        Ok(Self {
            gpu: gpu.shared.clone(),
            raw,
            view,
            allocation: None,
            owns_image: false,
            format: desc.format,
            width: desc.width,
            height: desc.height,
            layers: desc.layers,
            usage: desc.usage,
            aspect,
            size_bytes: 0,
            // The engine's memory: not the crate's to account for.
            budget_bytes: 0,
            state: Mutex::new(state.tracked()),
        })
    }
}

/// How an engine's image was last used (before the crate's commands), or is to be left (after
/// them): its layout and the pipeline stage and access of that use. For example a depth buffer
/// just rendered is `ExternalState::new(DEPTH_ATTACHMENT_OPTIMAL, LATE_FRAGMENT_TESTS,
/// DEPTH_STENCIL_ATTACHMENT_WRITE)`; an image nobody has touched is [`ExternalState::UNDEFINED`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExternalState {
    /// The image layout of that use.
    pub layout: vk::ImageLayout,
    /// The pipeline stages of that use (synchronization2 flags).
    pub stage: vk::PipelineStageFlags2,
    /// The memory accesses of that use (synchronization2 flags).
    pub access: vk::AccessFlags2,
}

impl ExternalState {
    /// Contents undefined (never used, or the engine does not need them kept).
    pub const UNDEFINED: ExternalState = ExternalState {
        layout: vk::ImageLayout::UNDEFINED,
        stage: vk::PipelineStageFlags2::NONE,
        access: vk::AccessFlags2::NONE,
    };

    /// A use in `layout` by `stage` with `access`.
    pub const fn new(
        layout: vk::ImageLayout,
        stage: vk::PipelineStageFlags2,
        access: vk::AccessFlags2,
    ) -> Self {
        Self {
            layout,
            stage,
            access,
        }
    }

    /// The tracker's state after such a use: a write is the last write; a read leaves the
    /// stage to wait for (a later write waits for it) and nothing to make available.
    pub(crate) fn tracked(self) -> State {
        let access = Access::new(self.stage, self.access, self.layout);
        if access.writes() {
            State {
                last_write: access,
                read_stages: vk::PipelineStageFlags2::NONE,
                read_access: vk::AccessFlags2::NONE,
                layout: self.layout,
            }
        } else {
            State {
                last_write: Access::new(self.stage, vk::AccessFlags2::NONE, self.layout),
                read_stages: self.stage,
                read_access: self.access,
                layout: self.layout,
            }
        }
    }

    /// The same use as a declared [`Access`] (for [`crate::vk::Recorder::release`]).
    pub fn access(self) -> Access {
        Access::new(self.stage, self.access, self.layout)
    }
}

fn check_extent(gpu: &Gpu, desc: &ImageDesc, name: &str) -> VkResult<()> {
    let limits = &gpu.shared.properties.limits;
    if desc.width == 0 || desc.height == 0 || desc.layers == 0 {
        return Err(VkError::InvalidArgument(format!(
            "image {name}: extent {}x{}x{} has a zero dimension",
            desc.width, desc.height, desc.layers
        )));
    }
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
    Ok(())
}

/// Refuses an undefined format, or one whose optimal-tiling features do not cover `desc.usage`
/// (an image with such usage could not have been created validly).
fn check_format_features(gpu: &Gpu, desc: &ImageDesc, name: &str) -> VkResult<()> {
    let unsupported = |reason: String| VkError::UnsupportedFormat {
        image: name.to_string(),
        format: desc.format,
        reason,
    };
    if desc.format == vk::Format::UNDEFINED {
        return Err(unsupported("is undefined".into()));
    }
    let have = format_features(gpu, desc.format);
    let needs = [
        (
            vk::ImageUsageFlags::SAMPLED,
            vk::FormatFeatureFlags::SAMPLED_IMAGE,
        ),
        (
            vk::ImageUsageFlags::STORAGE,
            vk::FormatFeatureFlags::STORAGE_IMAGE,
        ),
        (
            vk::ImageUsageFlags::COLOR_ATTACHMENT,
            vk::FormatFeatureFlags::COLOR_ATTACHMENT,
        ),
        (
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
            vk::FormatFeatureFlags::DEPTH_STENCIL_ATTACHMENT,
        ),
        (
            vk::ImageUsageFlags::TRANSFER_SRC,
            vk::FormatFeatureFlags::TRANSFER_SRC,
        ),
        (
            vk::ImageUsageFlags::TRANSFER_DST,
            vk::FormatFeatureFlags::TRANSFER_DST,
        ),
    ];
    for (usage, feature) in needs {
        if desc.usage.contains(usage) && !have.contains(feature) {
            return Err(unsupported(format!(
                "lacks {feature:?} on this device (optimal tiling), needed for usage {usage:?}"
            )));
        }
    }
    Ok(())
}

/// The optimal-tiling format features of `format` on the context's device.
pub fn format_features(gpu: &Gpu, format: vk::Format) -> vk::FormatFeatureFlags {
    let shared = &gpu.shared;
    // SAFETY: plain query on the context's physical device.
    unsafe {
        shared
            .instance
            .raw
            .get_physical_device_format_properties(shared.physical, format)
    }
    .optimal_tiling_features
}

impl Drop for Image {
    fn drop(&mut self) {
        // SAFETY: as for Buffer: the crate waits for its submissions, so the GPU is done (for an
        // engine's image, the engine promised so in Image::from_external).
        unsafe { self.gpu.device.destroy_image_view(self.view, None) };
        if let Some(a) = self.allocation.take() {
            let _ = self.gpu.allocator().free(a);
            self.gpu.allocation_freed();
        }
        self.gpu.budget.release(self.budget_bytes);
        if self.owns_image {
            // SAFETY: the view over it was destroyed above; the image is the crate's own.
            unsafe { self.gpu.device.destroy_image(self.raw, None) };
        }
    }
}

/// Every aspect of a format, for barriers.
fn barrier_aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    match format {
        vk::Format::D24_UNORM_S8_UINT | vk::Format::D32_SFLOAT_S8_UINT | vk::Format::D16_UNORM_S8_UINT => {
            vk::ImageAspectFlags::DEPTH | vk::ImageAspectFlags::STENCIL
        }
        f => aspect_of(f),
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
