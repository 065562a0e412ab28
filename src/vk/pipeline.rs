//! Compute pipelines from the embedded SPIR-V, their descriptor layouts and descriptor sets.
//!
//! A pass names each resource it binds exactly once, in a [`Bound`] list in binding order.
//! Everything else follows from that list and the shader: the descriptor layout is reflected
//! from the SPIR-V (`reflect`), each resource's kind is checked against it, and each one's
//! access (stage, read/write from the GLSL `readonly`/`writeonly` qualifiers, layout) is
//! recorded in the [`DescriptorSet`], which the dispatch or draw that binds it declares to the
//! recorder. Binding a resource is declaring its use: there is no way to do one without the
//! other.

use super::block::{check_block, GpuBlock};
use super::error::{Check, VkError, VkResult};
use super::gpu::{Gpu, GpuShared};
use super::memory::{Buffer, Image};
use super::recorder::Use;
use super::reflect::{reflect, DescriptorKind, ReflectedBinding, ShaderReflection};
use super::sync::Access;
use ash::vk;
use std::marker::PhantomData;
use std::sync::Arc;

/// A resource for one binding slot; the slots are the shader's bindings in order.
pub enum Bound<'r> {
    StorageImage(&'r Image),
    /// Read in the layout SHADER_READ_ONLY_OPTIMAL.
    SampledImage(&'r Image),
    /// One image per array element; the count must equal the binding's.
    SampledImages(&'r [&'r Image]),
    StorageBuffer(&'r Buffer),
    UniformBuffer(&'r Buffer),
}

impl Bound<'_> {
    fn kind(&self) -> DescriptorKind {
        match self {
            Bound::StorageImage(_) => DescriptorKind::StorageImage,
            Bound::SampledImage(_) | Bound::SampledImages(_) => DescriptorKind::SampledImage,
            Bound::StorageBuffer(_) => DescriptorKind::StorageBuffer,
            Bound::UniformBuffer(_) => DescriptorKind::UniformBuffer,
        }
    }
}

/// One binding of a pipeline layout: the reflected binding (merged over the pipeline's stages)
/// and the access its resource gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LayoutBinding {
    pub binding: u32,
    pub kind: DescriptorKind,
    pub count: u32,
    pub stages: vk::ShaderStageFlags,
    pub access: Access,
}

fn pipeline_stages(stages: vk::ShaderStageFlags) -> vk::PipelineStageFlags2 {
    let mut out = vk::PipelineStageFlags2::NONE;
    for (shader, pipeline) in [
        (
            vk::ShaderStageFlags::COMPUTE,
            vk::PipelineStageFlags2::COMPUTE_SHADER,
        ),
        (
            vk::ShaderStageFlags::VERTEX,
            vk::PipelineStageFlags2::VERTEX_SHADER,
        ),
        (
            vk::ShaderStageFlags::FRAGMENT,
            vk::PipelineStageFlags2::FRAGMENT_SHADER,
        ),
    ] {
        if stages.contains(shader) {
            out |= pipeline;
        }
    }
    out
}

impl LayoutBinding {
    fn from_reflected(b: &ReflectedBinding, stages: vk::ShaderStageFlags) -> Self {
        let stage = pipeline_stages(stages);
        let mut access_bits = vk::AccessFlags2::NONE;
        let storage = |read, write| {
            let mut a = vk::AccessFlags2::NONE;
            if read {
                a |= vk::AccessFlags2::SHADER_STORAGE_READ;
            }
            if write {
                a |= vk::AccessFlags2::SHADER_STORAGE_WRITE;
            }
            a
        };
        let layout = match b.kind {
            DescriptorKind::UniformBuffer => {
                access_bits |= vk::AccessFlags2::UNIFORM_READ;
                vk::ImageLayout::UNDEFINED
            }
            DescriptorKind::StorageBuffer => {
                access_bits |= storage(b.reads, b.writes);
                vk::ImageLayout::UNDEFINED
            }
            DescriptorKind::SampledImage => {
                access_bits |= vk::AccessFlags2::SHADER_SAMPLED_READ;
                vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL
            }
            DescriptorKind::StorageImage => {
                access_bits |= storage(b.reads, b.writes);
                vk::ImageLayout::GENERAL
            }
        };
        Self {
            binding: b.binding,
            kind: b.kind,
            count: b.count,
            stages,
            access: Access::new(stage, access_bits, layout),
        }
    }
}

/// The bindings of several stages' modules as one layout: a binding both stages declare must
/// agree in kind and count, and gets both stages and both accesses.
fn merged_layout(name: &str, modules: &[(&str, &ShaderReflection)]) -> VkResult<Vec<LayoutBinding>> {
    let mut out: Vec<LayoutBinding> = Vec::new();
    for (module, r) in modules {
        for b in &r.bindings {
            let next = LayoutBinding::from_reflected(b, r.stage);
            match out.iter_mut().find(|o| o.binding == b.binding) {
                Some(o) if (o.kind, o.count) == (next.kind, next.count) => {
                    o.stages |= next.stages;
                    o.access = Access::new(
                        o.access.stage | next.access.stage,
                        o.access.access | next.access.access,
                        o.access.layout,
                    );
                }
                Some(o) => {
                    return Err(VkError::InvalidArgument(format!(
                        "{name}: binding {} is {:?} x {} in one stage and {:?} x {} in {module}",
                        b.binding, o.kind, o.count, next.kind, next.count
                    )))
                }
                None => out.push(next),
            }
        }
    }
    out.sort_by_key(|b| b.binding);
    // Resources are given in binding order, so the bindings must be 0, 1, 2, ...
    if let Some((i, b)) = out.iter().enumerate().find(|(i, b)| b.binding != *i as u32) {
        return Err(VkError::InvalidArgument(format!(
            "{name}: bindings are not numbered 0..{}: slot {i} holds binding {}",
            out.len(),
            b.binding
        )));
    }
    Ok(out)
}

/// The layout side of a pipeline: a push-descriptor set layout reflected from the shaders, the
/// pipeline layout and the immutable sampler for sampled images. Shared by compute and
/// graphics pipelines.
///
/// Resources are bound with push descriptors, written into the command buffer at record time:
/// there is no descriptor pool to exhaust or reset, and a recorded command buffer stays valid
/// while later frames record their own bindings (engines keep several frames in flight).
pub struct ShaderInterface {
    gpu: Arc<GpuShared>,
    pub layout: vk::PipelineLayout,
    set_layout: vk::DescriptorSetLayout,
    sampler: vk::Sampler,
    bindings: Vec<LayoutBinding>,
    pub stages: vk::ShaderStageFlags,
    push_constant_bytes: u32,
    /// `local_size` of a compute shader.
    pub(crate) local_size: Option<[u32; 3]>,
    pub name: &'static str,
}

/// A compute pipeline with its layout; `P` is its push-constant block (`()` for none).
pub struct ComputePipeline<P: GpuBlock = ()> {
    pub(crate) iface: ShaderInterface,
    pub(crate) raw: vk::Pipeline,
    pub name: &'static str,
    _push: PhantomData<P>,
}

/// The resources for every binding slot of one pipeline, checked against its layout and pushed
/// into the command buffer by the dispatch or draw that uses them, with the uses that command
/// declares. It borrows the resources, so none can be dropped while a binding to it is
/// pending.
pub struct DescriptorSet<'r> {
    layout: vk::PipelineLayout,
    types: Vec<vk::DescriptorType>,
    images: Vec<Vec<vk::DescriptorImageInfo>>,
    buffers: Vec<[vk::DescriptorBufferInfo; 1]>,
    /// One use per distinct resource (a resource bound twice has its accesses merged).
    pub(crate) uses: Vec<Use<'r>>,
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

/// Adds `next` to the uses, merging it with an earlier use of the same resource. An image
/// bound twice in different layouts cannot be both in one command.
fn add_use<'r>(uses: &mut Vec<Use<'r>>, next: Use<'r>, name: &str) -> VkResult<()> {
    let merged = |a: Access, b: Access| Access::new(a.stage | b.stage, a.access | b.access, a.layout);
    for u in uses.iter_mut() {
        match (u, &next) {
            (Use::Image(img, a), Use::Image(other, b)) if img.raw == other.raw => {
                if a.layout != b.layout {
                    return Err(VkError::InvalidArgument(format!(
                        "{name}: one image bound in layouts {:?} and {:?}",
                        a.layout, b.layout
                    )));
                }
                *a = merged(*a, *b);
                return Ok(());
            }
            (Use::Buffer(buf, a), Use::Buffer(other, b)) if buf.raw == other.raw => {
                *a = merged(*a, *b);
                return Ok(());
            }
            _ => {}
        }
    }
    uses.push(next);
    Ok(())
}

/// The host push-constant block against a stage's: the same members where the stage has
/// them, and large enough.
fn check_push<P: GpuBlock>(shader: &str, r: &ShaderReflection) -> VkResult<()> {
    match &r.push_constants {
        None => Ok(()),
        Some(block) => check_block(P::MEMBERS, std::mem::size_of::<P>(), block)
            .map(|_| ())
            .map_err(|e| VkError::InvalidArgument(format!("{shader}: push constants: {e}"))),
    }
}

impl ShaderInterface {
    /// The interface of the modules `shaders` (one per stage), each a file name under
    /// `shaders-glsl/`, with push constants mirrored by the host block `P` (checked against
    /// each stage's block). `name` labels errors.
    pub fn new<P: GpuBlock>(gpu: &Gpu, name: &'static str, shaders: &[&'static str]) -> VkResult<Self> {
        let push_constant_bytes = std::mem::size_of::<P>() as u32;
        let mut reflections = Vec::with_capacity(shaders.len());
        for shader in shaders {
            let words =
                crate::shaders::by_name(shader).ok_or_else(|| VkError::UnknownShader(shader.to_string()))?;
            let r = reflect(words).map_err(|e| VkError::InvalidArgument(format!("{shader}: {e}")))?;
            check_push::<P>(shader, &r)?;
            reflections.push((*shader, r));
        }
        let refs: Vec<(&str, &ShaderReflection)> = reflections.iter().map(|(s, r)| (*s, r)).collect();
        let bindings = merged_layout(name, &refs)?;
        let stages = reflections
            .iter()
            .fold(vk::ShaderStageFlags::empty(), |s, (_, r)| s | r.stage);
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
            bindings,
            stages,
            push_constant_bytes,
            local_size: reflections.iter().find_map(|(_, r)| r.local_size),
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
        let max_count = self.bindings.iter().map(|b| b.count).max().unwrap_or(1) as usize;
        let samplers = vec![self.sampler; max_count];
        let layout_bindings: Vec<_> = self
            .bindings
            .iter()
            .map(|b| {
                let lb = vk::DescriptorSetLayoutBinding::default()
                    .binding(b.binding)
                    .descriptor_type(b.kind.descriptor_type())
                    .descriptor_count(b.count)
                    .stage_flags(b.stages);
                if b.kind == DescriptorKind::SampledImage {
                    lb.immutable_samplers(&samplers[..b.count as usize])
                } else {
                    lb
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

    /// The layout's bindings in slot order, as reflected from the shaders.
    pub fn bindings(&self) -> &[LayoutBinding] {
        &self.bindings
    }

    /// Checks `resources` (one per binding slot) against the reflected layout and collects them
    /// for the push-descriptor write of the command that uses them, with each one's access.
    pub fn descriptor_set<'r>(&self, resources: &[Bound<'r>]) -> VkResult<DescriptorSet<'r>> {
        if resources.len() != self.bindings.len() {
            return Err(VkError::InvalidArgument(format!(
                "{}: {} resources for {} bindings",
                self.name,
                resources.len(),
                self.bindings.len()
            )));
        }
        let mut uses = Vec::with_capacity(resources.len());
        for (slot, (r, b)) in resources.iter().zip(&self.bindings).enumerate() {
            let usage_ok = match r {
                Bound::StorageImage(i) => i.usage.contains(vk::ImageUsageFlags::STORAGE),
                Bound::SampledImage(i) => i.usage.contains(vk::ImageUsageFlags::SAMPLED),
                Bound::SampledImages(list) => {
                    list.len() as u32 == b.count
                        && list
                            .iter()
                            .all(|i| i.usage.contains(vk::ImageUsageFlags::SAMPLED))
                }
                Bound::StorageBuffer(_) | Bound::UniformBuffer(_) => true,
            };
            let plain = !matches!(r, Bound::SampledImages(_));
            if r.kind() != b.kind || !usage_ok || (plain && b.count != 1) {
                return Err(VkError::InvalidArgument(format!(
                    "{}: binding {slot} is {:?} x {} in the shader, got a resource of another kind, \
                     count or without that usage",
                    self.name, b.kind, b.count
                )));
            }
            match r {
                Bound::StorageImage(i) | Bound::SampledImage(i) => {
                    add_use(&mut uses, Use::Image(i, b.access), self.name)?
                }
                Bound::SampledImages(list) => {
                    for i in list.iter() {
                        add_use(&mut uses, Use::Image(i, b.access), self.name)?;
                    }
                }
                Bound::StorageBuffer(buf) | Bound::UniformBuffer(buf) => {
                    add_use(&mut uses, Use::Buffer(buf, b.access), self.name)?
                }
            }
        }
        let sampled = |i: &Image| {
            vk::DescriptorImageInfo::default()
                .image_view(i.view)
                .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)
        };
        let images: Vec<Vec<vk::DescriptorImageInfo>> = resources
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
        let buffers: Vec<[vk::DescriptorBufferInfo; 1]> = resources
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
            types: self.bindings.iter().map(|b| b.kind.descriptor_type()).collect(),
            images,
            buffers,
            uses,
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

impl<P: GpuBlock> ComputePipeline<P> {
    /// The pipeline of `shader` (a file name under `shaders-glsl/`, e.g. `"blur.comp"`): its
    /// layout is reflected from the SPIR-V, its push constants are a `P`.
    pub fn new(gpu: &Gpu, shader: &'static str) -> VkResult<Self> {
        let iface = ShaderInterface::new::<P>(gpu, shader, &[shader])?;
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
            _push: PhantomData,
        })
    }

    /// Checks `resources` (one per binding slot) against the layout and collects them for the
    /// push-descriptor write of the command that uses them.
    pub fn descriptor_set<'r>(&self, resources: &[Bound<'r>]) -> VkResult<DescriptorSet<'r>> {
        self.iface.descriptor_set(resources)
    }

    /// The workgroups that cover `extent` invocations in x and y (one invocation per pixel,
    /// or per tile), from the shader's own `local_size`.
    pub fn groups_for(&self, extent: [u32; 2]) -> [u32; 3] {
        let [x, y, _] = self.iface.local_size.unwrap_or([1, 1, 1]);
        [extent[0].div_ceil(x.max(1)), extent[1].div_ceil(y.max(1)), 1]
    }

    /// The layout's bindings in slot order.
    pub fn bindings(&self) -> &[LayoutBinding] {
        self.iface.bindings()
    }

    pub(crate) fn owns(&self, set: &DescriptorSet<'_>) -> bool {
        self.iface.owns(set)
    }
}

impl<P: GpuBlock> Drop for ComputePipeline<P> {
    fn drop(&mut self) {
        // SAFETY: the crate waits for its submissions, so the pipeline is idle; the interface
        // (a field) is dropped after it.
        unsafe { self.iface.device().destroy_pipeline(self.raw, None) };
    }
}
