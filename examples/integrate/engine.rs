//! A minimal engine written with plain `ash` and `gpu-allocator`: its own instance (with the
//! validation layer and synchronization validation when asked), device, queue, allocator,
//! command buffers, images and a depth pre-pass with its own shaders. It knows layered-ao only
//! where it hands the crate its objects. `tests/engine.rs` uses it as the engine under test.
#![allow(dead_code)] // the example and the test use different parts

use ash::vk;
use glam::Mat4;
use gpu_allocator::vulkan::{
    Allocation, AllocationCreateDesc, AllocationScheme, Allocator, AllocatorCreateDesc,
};
use gpu_allocator::MemoryLocation;
use layered_ao::peel::VertexLayout;
use layered_ao::scene::FlatMesh;
use layered_ao::vk::{ExternalDevice, Gpu, ValidationAttachment};
use std::error::Error;
use std::sync::{Arc, Mutex};

pub type EngineResult<T> = Result<T, Box<dyn Error>>;

/// The engine's G-buffer normal format (view-space xyz in [-1, 1]).
pub const NORMAL_FORMAT: vk::Format = vk::Format::R16G16B16A16_SFLOAT;

/// The engine's G-buffer albedo format (linear rgb, alpha 1 on surfaces).
pub const ALBEDO_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;

/// The engine's vertex: position and normal as f32 vec3s, then the linear albedo as RGBA8
/// (a compact colour, as engines store it), 28 bytes. The crate's peel reads it as declared.
pub const VERTEX_LAYOUT: VertexLayout = VertexLayout {
    position_format: vk::Format::R32G32B32_SFLOAT,
    stride_bytes: 28,
    position_offset_bytes: 0,
    normal: Some(NORMAL_ATTRIBUTE),
    albedo: Some(ALBEDO_ATTRIBUTE),
};
const NORMAL_ATTRIBUTE: (vk::Format, u32) = (vk::Format::R32G32B32_SFLOAT, 12);
const ALBEDO_ATTRIBUTE: (vk::Format, u32) = (vk::Format::R8G8B8A8_UNORM, 24);

pub struct Engine {
    pub entry: ash::Entry,
    pub instance: ash::Instance,
    pub api_version: u32,
    /// Counts validation messages; dropped after the device (see `destroy`).
    pub validation: Option<ValidationAttachment>,
    pub physical: vk::PhysicalDevice,
    pub device: ash::Device,
    pub queue_family: u32,
    pub queue: vk::Queue,
    /// `Option` so that it can be dropped before the device.
    pub allocator: Option<Arc<Mutex<Allocator>>>,
    pub pool: vk::CommandPool,
}

/// An image the engine owns, with the engine's own view.
pub struct EngineImage {
    pub raw: vk::Image,
    pub view: vk::ImageView,
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
    pub usage: vk::ImageUsageFlags,
    allocation: Option<Allocation>,
}

impl EngineImage {
    /// The crate's wrapper of the image (a view of its own; the engine keeps the image).
    pub fn wrap(&self, gpu: &Gpu, name: &str) -> Result<layered_ao::vk::Image, layered_ao::vk::VkError> {
        let desc = layered_ao::vk::ImageDesc {
            format: self.format,
            width: self.width,
            height: self.height,
            layers: 1,
            usage: self.usage,
        };
        // SAFETY: the engine created the image with exactly `desc` on the context's device and
        // destroys it only after the wrapper is gone and the GPU is idle.
        unsafe {
            layered_ao::vk::Image::from_external(
                gpu,
                self.raw,
                &desc,
                layered_ao::vk::ExternalState::UNDEFINED,
                name,
            )
        }
    }
}

pub struct EngineBuffer {
    pub raw: vk::Buffer,
    pub size_bytes: u64,
    pub usage: vk::BufferUsageFlags,
    allocation: Option<Allocation>,
}

/// The engine's frames in flight: one command buffer and fence per slot.
pub struct FrameRing {
    commands: Vec<vk::CommandBuffer>,
    fences: Vec<vk::Fence>,
}

impl FrameRing {
    pub fn len(&self) -> usize {
        self.commands.len()
    }

    fn slot(&self, slot: usize) -> EngineResult<(vk::CommandBuffer, vk::Fence)> {
        match (self.commands.get(slot), self.fences.get(slot)) {
            (Some(&cmd), Some(&fence)) => Ok((cmd, fence)),
            _ => Err(format!("frame slot {slot} of {}", self.commands.len()).into()),
        }
    }
}

/// The depth pre-pass: depth (reversed-infinite, GREATER) plus view-space normals and, when
/// made with one, the albedo target.
pub struct DepthPass {
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    pub depth_format: vk::Format,
    /// [`ALBEDO_FORMAT`] when the pass writes albedo.
    pub albedo_format: Option<vk::Format>,
}

/// The images one depth pre-pass writes.
pub struct GBufferTargets<'a> {
    pub depth: &'a EngineImage,
    pub normals: &'a EngineImage,
    /// Exactly when the pass was made with an albedo target.
    pub albedo: Option<&'a EngineImage>,
}

pub struct Mesh {
    pub vertices: EngineBuffer,
    pub indices: EngineBuffer,
    pub index_count: u32,
}

fn aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    match format {
        vk::Format::D24_UNORM_S8_UINT => vk::ImageAspectFlags::DEPTH | vk::ImageAspectFlags::STENCIL,
        vk::Format::D32_SFLOAT | vk::Format::D16_UNORM => vk::ImageAspectFlags::DEPTH,
        _ => vk::ImageAspectFlags::COLOR,
    }
}

fn range(aspect: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: aspect,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

impl Engine {
    pub fn new(validation: bool) -> EngineResult<Self> {
        // SAFETY: loading libvulkan; the entry lives as long as the engine.
        let entry = unsafe { ash::Entry::load() }?;
        let api_version = vk::API_VERSION_1_3;
        let app = vk::ApplicationInfo::default()
            .application_name(c"integrate")
            .api_version(api_version);
        let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
        let extensions = [
            ash::ext::debug_utils::NAME.as_ptr(),
            ash::ext::validation_features::NAME.as_ptr(),
        ];
        let sync_validation = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut features = vk::ValidationFeaturesEXT::default().enabled_validation_features(&sync_validation);
        let mut info = vk::InstanceCreateInfo::default().application_info(&app);
        if validation {
            info = info
                .enabled_layer_names(&layers)
                .enabled_extension_names(&extensions)
                .push_next(&mut features);
        }
        // SAFETY: every pointer in `info` outlives the call.
        let instance = unsafe { entry.create_instance(&info, None) }?;
        let validation = if validation {
            // SAFETY: debug_utils was enabled; the attachment is dropped before the instance.
            Some(unsafe { layered_ao::vk::attach_validation_monitor(&entry, &instance) }?)
        } else {
            None
        };
        // SAFETY: plain queries on a live instance.
        let physicals = unsafe { instance.enumerate_physical_devices() }?;
        let (physical, queue_family) = physicals
            .iter()
            .find_map(|&pd| {
                // SAFETY: plain query.
                let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
                let family = families.iter().position(|f| {
                    f.queue_flags
                        .contains(vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE)
                })? as u32;
                layered_ao::vk::check_device_support(&instance, pd, family)
                    .ok()
                    .map(|()| (pd, family))
            })
            .ok_or("no Vulkan device can run layered-ao")?;
        // SAFETY: plain query.
        let device_version = unsafe { instance.get_physical_device_properties(physical) }.api_version;
        let extensions: Vec<_> = layered_ao::vk::required_device_extensions(device_version.min(api_version))
            .iter()
            .map(|e| e.as_ptr())
            .collect();
        // What the crate needs, added to what this engine needs (nothing more here).
        let mut core = vk::PhysicalDeviceFeatures::default();
        let mut v12 = vk::PhysicalDeviceVulkan12Features::default();
        let mut v13 = vk::PhysicalDeviceVulkan13Features::default();
        layered_ao::vk::enable_required_features(&mut core, &mut v12, &mut v13);
        let priorities = [1.0f32];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let device_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queues)
            .enabled_extension_names(&extensions)
            .enabled_features(&core)
            .push_next(&mut v12)
            .push_next(&mut v13);
        // SAFETY: the device supports all of it (check_device_support); pointers outlive the call.
        let device = unsafe { instance.create_device(physical, &device_info, None) }?;
        // SAFETY: one queue of this family was requested.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        })?;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: live device.
        let pool = unsafe { device.create_command_pool(&pool_info, None) }?;
        Ok(Self {
            entry,
            instance,
            api_version,
            validation,
            physical,
            device,
            queue_family,
            queue,
            allocator: Some(Arc::new(Mutex::new(allocator))),
            pool,
        })
    }

    /// The crate's context over this engine's device: sharing the engine's allocator, or with
    /// an allocator of its own.
    pub fn layered_ao(&self, share_allocator: bool) -> EngineResult<Gpu> {
        self.layered_ao_with(share_allocator, true)
    }

    /// As [`Engine::layered_ao`]; without the queue the context only records.
    pub fn layered_ao_with(&self, share_allocator: bool, give_queue: bool) -> EngineResult<Gpu> {
        let external = ExternalDevice {
            instance: self.instance.clone(),
            instance_api_version: self.api_version,
            physical: self.physical,
            device: self.device.clone(),
            queue_family: self.queue_family,
            queue: give_queue.then_some(self.queue),
            allocator: if share_allocator {
                self.allocator.clone()
            } else {
                None
            },
        };
        // SAFETY: the device was made with the crate's extensions and features; this engine
        // submits from one thread only, and drops the context before destroying its device.
        Ok(unsafe { Gpu::from_external(external) }?)
    }

    fn allocator(&self) -> EngineResult<std::sync::MutexGuard<'_, Allocator>> {
        let a = self.allocator.as_ref().ok_or("allocator already dropped")?;
        Ok(a.lock().map_err(|_| "allocator lock poisoned")?)
    }

    pub fn create_image(
        &self,
        format: vk::Format,
        width: u32,
        height: u32,
        usage: vk::ImageUsageFlags,
    ) -> EngineResult<EngineImage> {
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D {
                width,
                height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: live device, valid create info.
        let raw = unsafe { self.device.create_image(&info, None) }?;
        // SAFETY: `raw` is an image of this device.
        let requirements = unsafe { self.device.get_image_memory_requirements(raw) };
        let allocation = self.allocator()?.allocate(&AllocationCreateDesc {
            name: "engine image",
            requirements,
            location: MemoryLocation::GpuOnly,
            linear: false,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        })?;
        // SAFETY: memory made for these requirements.
        unsafe {
            self.device
                .bind_image_memory(raw, allocation.memory(), allocation.offset())
        }?;
        let aspect = match format {
            vk::Format::D24_UNORM_S8_UINT => vk::ImageAspectFlags::DEPTH,
            f => aspect_of(f),
        };
        let view_info = vk::ImageViewCreateInfo::default()
            .image(raw)
            .view_type(vk::ImageViewType::TYPE_2D)
            .format(format)
            .subresource_range(range(aspect));
        // SAFETY: bound image, range inside it.
        let view = unsafe { self.device.create_image_view(&view_info, None) }?;
        Ok(EngineImage {
            raw,
            view,
            format,
            width,
            height,
            usage,
            allocation: Some(allocation),
        })
    }

    pub fn destroy_image(&self, mut image: EngineImage) -> EngineResult<()> {
        // SAFETY: the caller waited for the GPU; the crate's wrapper of it is gone.
        unsafe {
            self.device.destroy_image_view(image.view, None);
            self.device.destroy_image(image.raw, None);
        }
        if let Some(a) = image.allocation.take() {
            self.allocator()?.free(a)?;
        }
        Ok(())
    }

    fn create_buffer(&self, bytes: &[u8], usage: vk::BufferUsageFlags) -> EngineResult<EngineBuffer> {
        let size_bytes = bytes.len().max(4) as u64;
        let info = vk::BufferCreateInfo::default()
            .size(size_bytes)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: live device.
        let raw = unsafe { self.device.create_buffer(&info, None) }?;
        // SAFETY: `raw` is a buffer of this device.
        let requirements = unsafe { self.device.get_buffer_memory_requirements(raw) };
        // Host-visible: a real engine would stage into device-local memory; the mini engine
        // keeps its upload to one memcpy.
        let mut allocation = self.allocator()?.allocate(&AllocationCreateDesc {
            name: "engine buffer",
            requirements,
            location: MemoryLocation::CpuToGpu,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        })?;
        allocation
            .mapped_slice_mut()
            .ok_or("buffer memory is not mapped")?
            .get_mut(..bytes.len())
            .ok_or("allocation smaller than the data")?
            .copy_from_slice(bytes);
        // SAFETY: memory made for these requirements.
        unsafe {
            self.device
                .bind_buffer_memory(raw, allocation.memory(), allocation.offset())
        }?;
        Ok(EngineBuffer {
            raw,
            size_bytes,
            usage,
            allocation: Some(allocation),
        })
    }

    fn destroy_buffer(&self, mut buffer: EngineBuffer) -> EngineResult<()> {
        // SAFETY: the caller waited for the GPU.
        unsafe { self.device.destroy_buffer(buffer.raw, None) };
        if let Some(a) = buffer.allocation.take() {
            self.allocator()?.free(a)?;
        }
        Ok(())
    }

    /// Interleaved vertices of [`VERTEX_LAYOUT`] and u32 indices.
    pub fn upload_mesh(&self, mesh: &FlatMesh) -> EngineResult<Mesh> {
        let stride = VERTEX_LAYOUT.stride_bytes as usize;
        let mut vertex_bytes = Vec::with_capacity(mesh.positions.len() * stride);
        for (i, (p, n)) in mesh.positions.iter().zip(&mesh.normals).enumerate() {
            for c in p.to_array().into_iter().chain(n.to_array()) {
                vertex_bytes.extend_from_slice(&c.to_le_bytes());
            }
            let albedo = mesh.albedo_at(i).clamp(glam::Vec3::ZERO, glam::Vec3::ONE);
            for c in albedo.to_array() {
                vertex_bytes.push((c * 255.0).round() as u8);
            }
            vertex_bytes.push(u8::MAX);
        }
        let index_bytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        Ok(Mesh {
            vertices: self.create_buffer(&vertex_bytes, vk::BufferUsageFlags::VERTEX_BUFFER)?,
            indices: self.create_buffer(&index_bytes, vk::BufferUsageFlags::INDEX_BUFFER)?,
            index_count: mesh.indices.len() as u32,
        })
    }

    pub fn destroy_mesh(&self, mesh: Mesh) -> EngineResult<()> {
        self.destroy_buffer(mesh.vertices)?;
        self.destroy_buffer(mesh.indices)
    }

    /// The depth pre-pass without an albedo target.
    pub fn create_depth_pass(&self, depth_format: vk::Format) -> EngineResult<DepthPass> {
        self.create_gbuffer_pass(depth_format, false)
    }

    /// The depth pre-pass, writing [`ALBEDO_FORMAT`] albedo too when `with_albedo`.
    pub fn create_gbuffer_pass(
        &self,
        depth_format: vk::Format,
        with_albedo: bool,
    ) -> EngineResult<DepthPass> {
        let module = |bytes: &[u8]| -> EngineResult<vk::ShaderModule> {
            let words = ash::util::read_spv(&mut std::io::Cursor::new(bytes))?;
            let info = vk::ShaderModuleCreateInfo::default().code(&words);
            // SAFETY: SPIR-V that the crate's build checks against shaders-glsl/examples/.
            Ok(unsafe { self.device.create_shader_module(&info, None) }?)
        };
        let vs = module(include_bytes!(
            "../../shaders-spirv/examples/integrate_depth.vert.spv"
        ))?;
        let fs = module(include_bytes!(
            "../../shaders-spirv/examples/integrate_depth.frag.spv"
        ))?;
        let push = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::VERTEX,
            offset: 0,
            size: 128,
        }];
        let layout_info = vk::PipelineLayoutCreateInfo::default().push_constant_ranges(&push);
        // SAFETY: live device.
        let layout = unsafe { self.device.create_pipeline_layout(&layout_info, None) }?;
        let stages = [
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(vs)
                .name(c"main"),
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(fs)
                .name(c"main"),
        ];
        let bindings = [vk::VertexInputBindingDescription {
            binding: 0,
            stride: VERTEX_LAYOUT.stride_bytes,
            input_rate: vk::VertexInputRate::VERTEX,
        }];
        let attributes = [
            (vk::Format::R32G32B32_SFLOAT, 0),
            NORMAL_ATTRIBUTE,
            ALBEDO_ATTRIBUTE,
        ]
        .iter()
        .zip(0u32..)
        .map(
            |(&(format, offset), location)| vk::VertexInputAttributeDescription {
                location,
                binding: 0,
                format,
                offset,
            },
        )
        .collect::<Vec<_>>();
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&bindings)
            .vertex_attribute_descriptions(&attributes);
        let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
            .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
        let viewport = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        let raster = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(vk::CullModeFlags::NONE)
            .line_width(1.0);
        let multisample = vk::PipelineMultisampleStateCreateInfo::default()
            .rasterization_samples(vk::SampleCountFlags::TYPE_1);
        // Reversed depth: nearer is greater.
        let depth = vk::PipelineDepthStencilStateCreateInfo::default()
            .depth_test_enable(true)
            .depth_write_enable(true)
            .depth_compare_op(vk::CompareOp::GREATER);
        // Without albedo there is no second attachment, and the shader's write to it is
        // discarded.
        let albedo_format = with_albedo.then_some(ALBEDO_FORMAT);
        let colors: Vec<vk::Format> = [Some(NORMAL_FORMAT), albedo_format]
            .into_iter()
            .flatten()
            .collect();
        let blend_attachments = vec![
            vk::PipelineColorBlendAttachmentState::default()
                .color_write_mask(vk::ColorComponentFlags::RGBA);
            colors.len()
        ];
        let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
        let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let stencil_format = if depth_format == vk::Format::D24_UNORM_S8_UINT {
            depth_format
        } else {
            vk::Format::UNDEFINED
        };
        let mut rendering = vk::PipelineRenderingCreateInfo::default()
            .color_attachment_formats(&colors)
            .depth_attachment_format(depth_format)
            .stencil_attachment_format(stencil_format);
        let info = [vk::GraphicsPipelineCreateInfo::default()
            .stages(&stages)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&assembly)
            .viewport_state(&viewport)
            .rasterization_state(&raster)
            .multisample_state(&multisample)
            .depth_stencil_state(&depth)
            .color_blend_state(&blend)
            .dynamic_state(&dynamic)
            .layout(layout)
            .push_next(&mut rendering)];
        // SAFETY: pointers outlive the call.
        let result = unsafe {
            self.device
                .create_graphics_pipelines(vk::PipelineCache::null(), &info, None)
        };
        // SAFETY: modules are not needed after pipeline creation.
        unsafe {
            self.device.destroy_shader_module(vs, None);
            self.device.destroy_shader_module(fs, None);
        }
        let pipeline = result.map_err(|(_, e)| e)?[0];
        Ok(DepthPass {
            layout,
            pipeline,
            depth_format,
            albedo_format,
        })
    }

    pub fn destroy_depth_pass(&self, pass: DepthPass) {
        // SAFETY: the caller waited for the GPU.
        unsafe {
            self.device.destroy_pipeline(pass.pipeline, None);
            self.device.destroy_pipeline_layout(pass.layout, None);
        }
    }

    /// Records the depth pre-pass of a pass without albedo (`create_depth_pass`): `depth`
    /// cleared to 0 (reversed) and `normals` to 0, then the mesh. Both images' previous contents
    /// are discarded; the overwrite waits for their last use as attachments (the state the crate
    /// was told to leave them in).
    #[allow(clippy::too_many_arguments)]
    pub fn record_depth_pass(
        &self,
        cmd: vk::CommandBuffer,
        pass: &DepthPass,
        mesh: &Mesh,
        depth: &EngineImage,
        normals: &EngineImage,
        clip_from_world: Mat4,
        view_from_world: Mat4,
    ) {
        debug_assert!(
            pass.albedo_format.is_none(),
            "an albedo pass needs its albedo target"
        );
        let targets = GBufferTargets {
            depth,
            normals,
            albedo: None,
        };
        self.record_targets(cmd, pass, mesh, &targets, clip_from_world, view_from_world);
    }

    /// Records the depth pre-pass into `targets`, the albedo (cleared to 0) as well where the
    /// pass writes it; refuses targets that do not match the pass.
    pub fn record_gbuffer_pass(
        &self,
        cmd: vk::CommandBuffer,
        pass: &DepthPass,
        mesh: &Mesh,
        targets: &GBufferTargets<'_>,
        clip_from_world: Mat4,
        view_from_world: Mat4,
    ) -> EngineResult<()> {
        let given = targets.albedo.map(|a| a.format);
        if given != pass.albedo_format {
            return Err(format!(
                "the depth pass writes albedo {:?}, the targets hold {given:?}",
                pass.albedo_format
            )
            .into());
        }
        self.record_targets(cmd, pass, mesh, targets, clip_from_world, view_from_world);
        Ok(())
    }

    fn record_targets(
        &self,
        cmd: vk::CommandBuffer,
        pass: &DepthPass,
        mesh: &Mesh,
        targets: &GBufferTargets<'_>,
        clip_from_world: Mat4,
        view_from_world: Mat4,
    ) {
        let GBufferTargets { depth, normals, .. } = *targets;
        // A colour attachment's contents are discarded: it waits for its last write as one.
        let colour_barrier = |image: &EngineImage| {
            vk::ImageMemoryBarrier2::default()
                .src_stage_mask(vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT)
                .src_access_mask(vk::AccessFlags2::COLOR_ATTACHMENT_WRITE)
                .dst_stage_mask(vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT)
                .dst_access_mask(vk::AccessFlags2::COLOR_ATTACHMENT_WRITE)
                .old_layout(vk::ImageLayout::UNDEFINED)
                .new_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                .image(image.raw)
                .subresource_range(range(vk::ImageAspectFlags::COLOR))
        };
        let depth_stages =
            vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS;
        let depth_access = vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ
            | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE;
        let depth_layout = attachment_layout(depth.format);
        let mut barriers = vec![
            vk::ImageMemoryBarrier2::default()
                .src_stage_mask(depth_stages)
                .src_access_mask(vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE)
                .dst_stage_mask(depth_stages)
                .dst_access_mask(depth_access)
                .old_layout(vk::ImageLayout::UNDEFINED)
                .new_layout(depth_layout)
                .image(depth.raw)
                .subresource_range(range(aspect_of(depth.format))),
            colour_barrier(normals),
        ];
        barriers.extend(targets.albedo.map(colour_barrier));
        let colour_attachment = |view: vk::ImageView| {
            vk::RenderingAttachmentInfo::default()
                .image_view(view)
                .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue {
                    color: vk::ClearColorValue { float32: [0.0; 4] },
                })
        };
        let color: Vec<_> = [Some(normals), targets.albedo]
            .into_iter()
            .flatten()
            .map(|image| colour_attachment(image.view))
            .collect();
        let depth_attachment = vk::RenderingAttachmentInfo::default()
            .image_view(depth.view)
            .image_layout(depth_layout)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 0.0,
                    stencil: 0,
                },
            });
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent: vk::Extent2D {
                width: depth.width,
                height: depth.height,
            },
        };
        let mut rendering = vk::RenderingInfo::default()
            .render_area(area)
            .layer_count(1)
            .color_attachments(&color)
            .depth_attachment(&depth_attachment);
        if depth.format == vk::Format::D24_UNORM_S8_UINT {
            rendering = rendering.stencil_attachment(&depth_attachment);
        }
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: depth.width as f32,
            height: depth.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        let mut push = Vec::with_capacity(128);
        for m in [clip_from_world, view_from_world] {
            for c in m.to_cols_array() {
                push.extend_from_slice(&c.to_le_bytes());
            }
        }
        let d = &self.device;
        // SAFETY: `cmd` is recording outside rendering; every handle belongs to this device.
        unsafe {
            d.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&barriers),
            );
            d.cmd_begin_rendering(cmd, &rendering);
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pass.pipeline);
            d.cmd_push_constants(cmd, pass.layout, vk::ShaderStageFlags::VERTEX, 0, &push);
            d.cmd_set_viewport(cmd, 0, &[viewport]);
            d.cmd_set_scissor(cmd, 0, &[area]);
            d.cmd_bind_vertex_buffers(cmd, 0, &[mesh.vertices.raw], &[0]);
            d.cmd_bind_index_buffer(cmd, mesh.indices.raw, 0, vk::IndexType::UINT32);
            d.cmd_draw_indexed(cmd, mesh.index_count, 1, 0, 0, 0);
            d.cmd_end_rendering(cmd);
        }
    }

    /// Records a clear of a colour image to `color`, leaving it in TRANSFER_DST_OPTIMAL after a
    /// CLEAR-stage TRANSFER_WRITE (contents before are discarded).
    pub fn record_clear(&self, cmd: vk::CommandBuffer, image: &EngineImage, color: [f32; 4]) {
        let barrier = [vk::ImageMemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            .dst_stage_mask(vk::PipelineStageFlags2::CLEAR)
            .dst_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
            .old_layout(vk::ImageLayout::UNDEFINED)
            .new_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
            .image(image.raw)
            .subresource_range(range(vk::ImageAspectFlags::COLOR))];
        let value = vk::ClearColorValue { float32: color };
        // SAFETY: `cmd` is recording outside rendering; the image is this device's.
        unsafe {
            self.device.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&barrier),
            );
            self.device.cmd_clear_color_image(
                cmd,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &value,
                &[range(vk::ImageAspectFlags::COLOR)],
            );
        }
    }

    /// `count` command buffers, each with a fence (made signalled, so the first wait on a slot
    /// returns at once): the engine's frames in flight.
    pub fn create_frames(&self, count: usize) -> EngineResult<FrameRing> {
        let info = vk::CommandBufferAllocateInfo::default()
            .command_pool(self.pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(count as u32);
        // SAFETY: live pool, used from this thread only.
        let commands = unsafe { self.device.allocate_command_buffers(&info) }?;
        let mut ring = FrameRing {
            commands,
            fences: Vec::with_capacity(count),
        };
        let signalled = vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED);
        for _ in 0..count {
            // SAFETY: live device; the fence is destroyed in destroy_frames.
            match unsafe { self.device.create_fence(&signalled, None) } {
                Ok(f) => ring.fences.push(f),
                Err(e) => {
                    self.destroy_frames(ring)?;
                    return Err(e.into());
                }
            }
        }
        Ok(ring)
    }

    /// Waits until slot `slot`'s last submission has finished, then begins its command buffer.
    pub fn begin_frame(&self, ring: &FrameRing, slot: usize) -> EngineResult<vk::CommandBuffer> {
        let (cmd, fence) = ring.slot(slot)?;
        // SAFETY: the fence and command buffer are this engine's; after the wait the command
        // buffer is no longer pending, so it may be reset.
        unsafe {
            self.device.wait_for_fences(&[fence], true, u64::MAX)?;
            self.device.reset_fences(&[fence])?;
            self.device
                .reset_command_buffer(cmd, vk::CommandBufferResetFlags::empty())?;
            self.device
                .begin_command_buffer(cmd, &vk::CommandBufferBeginInfo::default())?;
        }
        Ok(cmd)
    }

    /// Ends slot `slot`'s command buffer and submits it with its fence, without waiting.
    pub fn submit_frame(&self, ring: &FrameRing, slot: usize) -> EngineResult<()> {
        let (cmd, fence) = ring.slot(slot)?;
        let cmds = [cmd];
        let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
        // SAFETY: `cmd` is recording (begun in begin_frame); the queue is used from this thread
        // only.
        unsafe {
            self.device.end_command_buffer(cmd)?;
            self.device.queue_submit(self.queue, &submit, fence)?;
        }
        Ok(())
    }

    /// Waits for every frame in flight, then frees the ring.
    pub fn destroy_frames(&self, ring: FrameRing) -> EngineResult<()> {
        // SAFETY: after the idle wait no command buffer of the ring is pending.
        unsafe {
            self.device.device_wait_idle()?;
            for f in &ring.fences {
                self.device.destroy_fence(*f, None);
            }
            if !ring.commands.is_empty() {
                self.device.free_command_buffers(self.pool, &ring.commands);
            }
        }
        Ok(())
    }

    /// Allocates a command buffer, records it with `record`, submits it and waits.
    pub fn run_frame(&self, record: impl FnOnce(vk::CommandBuffer) -> EngineResult<()>) -> EngineResult<()> {
        let info = vk::CommandBufferAllocateInfo::default()
            .command_pool(self.pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: live pool, used from this thread only.
        let cmd = unsafe { self.device.allocate_command_buffers(&info) }?[0];
        let result = self.record_and_submit(cmd, record);
        // SAFETY: the fence wait in record_and_submit returned (or nothing was submitted).
        unsafe { self.device.free_command_buffers(self.pool, &[cmd]) };
        result
    }

    fn record_and_submit(
        &self,
        cmd: vk::CommandBuffer,
        record: impl FnOnce(vk::CommandBuffer) -> EngineResult<()>,
    ) -> EngineResult<()> {
        let begin = vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: fresh command buffer.
        unsafe { self.device.begin_command_buffer(cmd, &begin) }?;
        let recorded = record(cmd);
        // SAFETY: recording; ended even when `record` failed.
        unsafe { self.device.end_command_buffer(cmd) }?;
        recorded?;
        // SAFETY: live device.
        let fence = unsafe { self.device.create_fence(&vk::FenceCreateInfo::default(), None) }?;
        let cmds = [cmd];
        let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
        // SAFETY: the queue is used from this thread only; the fence is destroyed after the wait.
        let result = unsafe {
            self.device
                .queue_submit(self.queue, &submit, fence)
                .and_then(|()| self.device.wait_for_fences(&[fence], true, u64::MAX))
        };
        // SAFETY: signalled, or never submitted.
        unsafe { self.device.destroy_fence(fence, None) };
        Ok(result?)
    }

    /// The validation monitor (when validation is on); it stays readable after the engine is
    /// dropped, which is when the device's object-tracking report arrives.
    pub fn monitor(&self) -> Option<Arc<layered_ao::vk::ValidationMonitor>> {
        self.validation.as_ref().map(|v| v.monitor().clone())
    }
}

impl Drop for Engine {
    /// Tears the engine down: pool, allocator and device first, then (after the device, so
    /// that its object-tracking report is counted) the validation messenger, then the instance.
    fn drop(&mut self) {
        // SAFETY: every object made from the device (the crate's included) is gone by now:
        // they are dropped before the engine; the wait makes the queue idle.
        unsafe {
            let _ = self.device.device_wait_idle();
            self.device.destroy_command_pool(self.pool, None);
        }
        drop(self.allocator.take());
        // SAFETY: as above.
        unsafe { self.device.destroy_device(None) };
        drop(self.validation.take());
        // SAFETY: nothing made from the instance is left.
        unsafe { self.instance.destroy_instance(None) };
    }
}

/// The layout the engine renders depth in.
pub fn attachment_layout(format: vk::Format) -> vk::ImageLayout {
    if format == vk::Format::D24_UNORM_S8_UINT {
        vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL
    } else {
        vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL
    }
}

/// The engine's reversed-infinite projection, written the engine's way: right-handed view
/// space, clip depth = near / view depth (1 at the near plane, 0 at infinity), clip y negated
/// because Vulkan's framebuffer y points down.
pub fn reversed_infinite(fov_y_rad: f32, aspect: f32, near: f32) -> Mat4 {
    let f = 1.0 / (0.5 * fov_y_rad).tan();
    Mat4::from_cols(
        glam::Vec4::new(f / aspect, 0.0, 0.0, 0.0),
        glam::Vec4::new(0.0, -f, 0.0, 0.0),
        glam::Vec4::new(0.0, 0.0, 0.0, -1.0),
        glam::Vec4::new(0.0, 0.0, near, 0.0),
    )
}
