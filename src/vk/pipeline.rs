//! Compute pipelines from the embedded SPIR-V, their descriptor layouts and descriptor sets.

use super::error::{Check, VkError, VkResult};
use super::gpu::{Gpu, GpuShared};
use super::memory::{Buffer, Image};
use ash::vk;
use std::marker::PhantomData;
use std::sync::Arc;

/// What a binding slot holds. The slot number is the position in the list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BindingKind {
    StorageImage,
    /// A sampled image with the pipeline's immutable nearest-filter sampler.
    SampledImage,
    /// An array of that many sampled images (GLSL `sampler2D name[N]`). Shaders index it with
    /// constants only: dynamic indexing is an optional feature lavapipe lacks.
    SampledImageArray(u32),
    StorageBuffer,
    UniformBuffer,
}

impl BindingKind {
    fn count(self) -> u32 {
        match self {
            BindingKind::SampledImageArray(n) => n,
            _ => 1,
        }
    }

    fn descriptor_type(self) -> vk::DescriptorType {
        match self {
            BindingKind::StorageImage => vk::DescriptorType::STORAGE_IMAGE,
            BindingKind::SampledImage | BindingKind::SampledImageArray(_) => {
                vk::DescriptorType::COMBINED_IMAGE_SAMPLER
            }
            BindingKind::StorageBuffer => vk::DescriptorType::STORAGE_BUFFER,
            BindingKind::UniformBuffer => vk::DescriptorType::UNIFORM_BUFFER,
        }
    }
}

/// A resource for one binding slot.
pub enum Bound<'r> {
    StorageImage(&'r Image),
    /// Read in the layout SHADER_READ_ONLY_OPTIMAL.
    SampledImage(&'r Image),
    /// One image per array element; the count must equal the binding's.
    SampledImages(&'r [&'r Image]),
    StorageBuffer(&'r Buffer),
    UniformBuffer(&'r Buffer),
}

/// The layout side of a pipeline: a push-descriptor set layout, the pipeline layout and the
/// immutable sampler for sampled images. Shared by compute and graphics pipelines.
///
/// Resources are bound with push descriptors, written into the command buffer at record time:
/// there is no descriptor pool to exhaust or reset, and a recorded command buffer stays valid
/// while later frames record their own bindings (engines keep several frames in flight).
pub struct ShaderInterface {
    gpu: Arc<GpuShared>,
    pub layout: vk::PipelineLayout,
    set_layout: vk::DescriptorSetLayout,
    sampler: vk::Sampler,
    bindings: Vec<BindingKind>,
    pub stages: vk::ShaderStageFlags,
    push_constant_bytes: u32,
    pub name: &'static str,
}

/// A compute pipeline with its layout.
pub struct ComputePipeline {
    pub(crate) iface: ShaderInterface,
    pub(crate) raw: vk::Pipeline,
    pub name: &'static str,
}

/// The resources for every binding slot of one pipeline, checked against its layout and pushed
/// into the command buffer by the dispatch or draw that uses them. It borrows the resources, so
/// none can be dropped while a binding to it is pending.
pub struct DescriptorSet<'r> {
    layout: vk::PipelineLayout,
    types: Vec<vk::DescriptorType>,
    images: Vec<Vec<vk::DescriptorImageInfo>>,
    buffers: Vec<[vk::DescriptorBufferInfo; 1]>,
    _resources: PhantomData<&'r ()>,
}

impl DescriptorSet<'_> {
    /// The writes for `vkCmdPushDescriptorSetKHR`; they point into `self`.
    pub(crate) fn writes(&self) -> Vec<vk::WriteDescriptorSet<'_>> {
        self.types
            .iter()
            .enumerate()
            .map(|(slot, ty)| {
                let w = vk::WriteDescriptorSet::default()
                    .dst_binding(slot as u32)
                    .descriptor_type(*ty);
                match *ty {
                    vk::DescriptorType::STORAGE_BUFFER | vk::DescriptorType::UNIFORM_BUFFER => {
                        w.buffer_info(&self.buffers[slot])
                    }
                    _ => w.image_info(&self.images[slot]),
                }
            })
            .collect()
    }
}

impl ShaderInterface {
    pub fn new(
        gpu: &Gpu,
        name: &'static str,
        stages: vk::ShaderStageFlags,
        bindings: &[BindingKind],
        push_constant_bytes: u32,
    ) -> VkResult<Self> {
        if push_constant_bytes > gpu.shared.properties.limits.max_push_constants_size
            || !push_constant_bytes.is_multiple_of(4)
        {
            return Err(VkError::InvalidArgument(format!(
                "{name}: push constants of {push_constant_bytes} bytes"
            )));
        }
        let mut iface = Self {
            gpu: gpu.shared.clone(),
            layout: vk::PipelineLayout::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            sampler: vk::Sampler::null(),
            bindings: bindings.to_vec(),
            stages,
            push_constant_bytes,
            name,
        };
        // Every handle is created into `iface`, so an early return drops it and frees what exists.
        iface.create()?;
        Ok(iface)
    }

    fn create(&mut self) -> VkResult<()> {
        let d = &self.gpu.device;
        let sampler_info = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::NEAREST)
            .min_filter(vk::Filter::NEAREST)
            .mipmap_mode(vk::SamplerMipmapMode::NEAREST)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .max_lod(0.0);
        // SAFETY: valid device; destroyed in Drop.
        self.sampler = unsafe { d.create_sampler(&sampler_info, None) }.check("vkCreateSampler")?;
        // Immutable samplers need one entry per array element.
        let max_count = self.bindings.iter().map(|k| k.count()).max().unwrap_or(1) as usize;
        let samplers = vec![self.sampler; max_count];
        let layout_bindings: Vec<_> = self
            .bindings
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let b = vk::DescriptorSetLayoutBinding::default()
                    .binding(i as u32)
                    .descriptor_type(k.descriptor_type())
                    .descriptor_count(k.count())
                    .stage_flags(self.stages);
                if k.descriptor_type() == vk::DescriptorType::COMBINED_IMAGE_SAMPLER {
                    b.immutable_samplers(&samplers[..k.count() as usize])
                } else {
                    b
                }
            })
            .collect();
        let info = vk::DescriptorSetLayoutCreateInfo::default()
            .flags(vk::DescriptorSetLayoutCreateFlags::PUSH_DESCRIPTOR_KHR)
            .bindings(&layout_bindings);
        // SAFETY: valid device and create info; destroyed in Drop.
        self.set_layout =
            unsafe { d.create_descriptor_set_layout(&info, None) }.check("vkCreateDescriptorSetLayout")?;

        let ranges = [vk::PushConstantRange {
            stage_flags: self.stages,
            offset: 0,
            size: self.push_constant_bytes,
        }];
        let set_layouts = [self.set_layout];
        let mut layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        if self.push_constant_bytes > 0 {
            layout_info = layout_info.push_constant_ranges(&ranges);
        }
        // SAFETY: as above.
        self.layout =
            unsafe { d.create_pipeline_layout(&layout_info, None) }.check("vkCreatePipelineLayout")?;

        Ok(())
    }

    /// A shader module from the embedded SPIR-V; the caller destroys it after pipeline creation.
    pub fn module(&self, shader: &'static str) -> VkResult<vk::ShaderModule> {
        let words =
            crate::shaders::by_name(shader).ok_or_else(|| VkError::UnknownShader(shader.to_string()))?;
        let info = vk::ShaderModuleCreateInfo::default().code(words);
        // SAFETY: `words` is SPIR-V compiled by build.rs.
        unsafe { self.gpu.device.create_shader_module(&info, None) }.check("vkCreateShaderModule")
    }

    pub fn destroy_module(&self, module: vk::ShaderModule) {
        // SAFETY: modules are only needed during pipeline creation, which has returned.
        unsafe { self.gpu.device.destroy_shader_module(module, None) };
    }

    pub fn device(&self) -> &ash::Device {
        &self.gpu.device
    }

    /// Checks `resources` (one per binding slot) against the layout and collects them for the
    /// push-descriptor write of the command that uses them.
    pub fn descriptor_set<'r>(&self, resources: &[Bound<'r>]) -> VkResult<DescriptorSet<'r>> {
        if resources.len() != self.bindings.len() {
            return Err(VkError::InvalidArgument(format!(
                "{}: {} resources for {} bindings",
                self.name,
                resources.len(),
                self.bindings.len()
            )));
        }
        for (slot, (r, k)) in resources.iter().zip(&self.bindings).enumerate() {
            let ok = matches!(
                (r, k),
                (Bound::StorageImage(i), BindingKind::StorageImage) if i.usage.contains(vk::ImageUsageFlags::STORAGE)
            ) || matches!(
                (r, k),
                (Bound::SampledImage(i), BindingKind::SampledImage) if i.usage.contains(vk::ImageUsageFlags::SAMPLED)
            ) || matches!(
                (r, k),
                (Bound::SampledImages(list), BindingKind::SampledImageArray(n))
                    if list.len() as u32 == *n && list.iter().all(|i| i.usage.contains(vk::ImageUsageFlags::SAMPLED))
            ) || matches!(
                (r, k),
                (Bound::StorageBuffer(_), BindingKind::StorageBuffer)
                    | (Bound::UniformBuffer(_), BindingKind::UniformBuffer)
            );
            if !ok {
                return Err(VkError::InvalidArgument(format!(
                    "{}: binding {slot} expects {k:?}, got a resource of another kind or without that usage",
                    self.name
                )));
            }
        }
        let sampled = |i: &Image| {
            vk::DescriptorImageInfo::default()
                .image_view(i.view)
                .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)
        };
        let image_infos: Vec<Vec<vk::DescriptorImageInfo>> = resources
            .iter()
            .map(|r| match r {
                Bound::StorageImage(i) => vec![vk::DescriptorImageInfo::default()
                    .image_view(i.view)
                    .image_layout(vk::ImageLayout::GENERAL)],
                Bound::SampledImage(i) => vec![sampled(i)],
                Bound::SampledImages(list) => list.iter().map(|i| sampled(i)).collect(),
                _ => Vec::new(),
            })
            .collect();
        let buffer_infos: Vec<[vk::DescriptorBufferInfo; 1]> = resources
            .iter()
            .map(|r| match r {
                Bound::StorageBuffer(b) | Bound::UniformBuffer(b) => [vk::DescriptorBufferInfo {
                    buffer: b.raw,
                    offset: 0,
                    range: vk::WHOLE_SIZE,
                }],
                _ => [vk::DescriptorBufferInfo::default()],
            })
            .collect();
        Ok(DescriptorSet {
            layout: self.layout,
            types: self.bindings.iter().map(|k| k.descriptor_type()).collect(),
            images: image_infos,
            buffers: buffer_infos,
            _resources: PhantomData,
        })
    }

    pub(crate) fn check_push_size(&self, bytes: usize) -> VkResult<()> {
        if bytes as u32 != self.push_constant_bytes {
            return Err(VkError::InvalidArgument(format!(
                "{}: {} bytes of push constants, the layout has {}",
                self.name, bytes, self.push_constant_bytes
            )));
        }
        Ok(())
    }

    pub(crate) fn owns(&self, set: &DescriptorSet<'_>) -> bool {
        set.layout == self.layout
    }
}

impl Drop for ShaderInterface {
    fn drop(&mut self) {
        let d = &self.gpu.device;
        // SAFETY: the crate waits for its submissions, so nothing uses these any more; null
        // handles (from a failed creation) are ignored by the destroy calls.
        unsafe {
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
            d.destroy_sampler(self.sampler, None);
        }
    }
}

impl ComputePipeline {
    /// `shader`: the file name under `shaders-glsl/` (e.g. `"roundtrip.comp"`).
    pub fn new(
        gpu: &Gpu,
        shader: &'static str,
        bindings: &[BindingKind],
        push_constant_bytes: u32,
    ) -> VkResult<Self> {
        let iface = ShaderInterface::new(
            gpu,
            shader,
            vk::ShaderStageFlags::COMPUTE,
            bindings,
            push_constant_bytes,
        )?;
        let module = iface.module(shader)?;
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main");
        let info = [vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(iface.layout)];
        // SAFETY: module and layout are valid.
        let result = unsafe {
            iface
                .device()
                .create_compute_pipelines(vk::PipelineCache::null(), &info, None)
        };
        iface.destroy_module(module);
        let raw = result.map_err(|(_, r)| r).check("vkCreateComputePipelines")?[0];
        Ok(Self {
            iface,
            raw,
            name: shader,
        })
    }

    /// Checks `resources` (one per binding slot) against the layout and collects them for the
    /// push-descriptor write of the command that uses them.
    pub fn descriptor_set<'r>(&self, resources: &[Bound<'r>]) -> VkResult<DescriptorSet<'r>> {
        self.iface.descriptor_set(resources)
    }

    pub(crate) fn check_push_size(&self, bytes: usize) -> VkResult<()> {
        self.iface.check_push_size(bytes)
    }

    pub(crate) fn owns(&self, set: &DescriptorSet<'_>) -> bool {
        self.iface.owns(set)
    }
}

impl Drop for ComputePipeline {
    fn drop(&mut self) {
        // SAFETY: the crate waits for its submissions, so the pipeline is idle; the interface
        // (a field) is dropped after it.
        unsafe { self.iface.device().destroy_pipeline(self.raw, None) };
    }
}
