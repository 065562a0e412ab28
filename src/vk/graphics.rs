//! Graphics pipelines for dynamic rendering (no render pass objects), and the recorder's
//! indexed draw into colour and depth attachments.

use super::block::GpuBlock;
use super::error::{Check, VkError, VkResult};
use super::gpu::Gpu;
use super::memory::{Buffer, Image};
use super::pipeline::{Bound, DescriptorSet, ShaderInterface};
use super::recorder::{Recorder, Use};
use super::sync::Access;
use ash::vk;

/// How a graphics pipeline rasterises: vertex layout, attachments, depth test.
#[derive(Clone, Debug)]
pub struct GraphicsDesc {
    pub vertex_shader: &'static str,
    pub fragment_shader: &'static str,
    /// Bytes per vertex.
    pub vertex_stride_bytes: u32,
    /// Shader input locations 0, 1, ... in order: each attribute's format and byte offset
    /// inside a vertex.
    pub vertex_attributes: Vec<(vk::Format, u32)>,
    pub color_formats: Vec<vk::Format>,
    pub depth_format: vk::Format,
    /// LESS for standard depth, GREATER for reversed depth.
    pub depth_compare: vk::CompareOp,
}

/// A graphics pipeline; culling is off (depth peeling needs both facings).
pub struct GraphicsPipeline {
    pub(crate) iface: ShaderInterface,
    pub(crate) raw: vk::Pipeline,
    desc: GraphicsDesc,
}

impl GraphicsPipeline {
    /// The pipeline of `desc`; its layout is reflected from the two shaders, each draw's push
    /// constants are a `P`.
    pub fn new<P: GpuBlock>(gpu: &Gpu, desc: &GraphicsDesc) -> VkResult<Self> {
        let iface = ShaderInterface::new::<P>(
            gpu,
            desc.fragment_shader,
            &[desc.vertex_shader, desc.fragment_shader],
        )?;
        let vs = iface.module(desc.vertex_shader)?;
        let fs = match iface.module(desc.fragment_shader) {
            Ok(m) => m,
            Err(e) => {
                iface.destroy_module(vs);
                return Err(e);
            }
        };
        let stage_infos = [
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(vs)
                .name(c"main"),
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(fs)
                .name(c"main"),
        ];
        let vertex_bindings = [vk::VertexInputBindingDescription {
            binding: 0,
            stride: desc.vertex_stride_bytes,
            input_rate: vk::VertexInputRate::VERTEX,
        }];
        let attributes: Vec<_> = (0u32..)
            .zip(&desc.vertex_attributes)
            .map(
                |(location, &(format, offset))| vk::VertexInputAttributeDescription {
                    location,
                    binding: 0,
                    format,
                    offset,
                },
            )
            .collect();
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&vertex_bindings)
            .vertex_attribute_descriptions(&attributes);
        let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
            .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
        let viewport = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        let raster = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(vk::CullModeFlags::NONE)
            .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
            .line_width(1.0);
        let multisample = vk::PipelineMultisampleStateCreateInfo::default()
            .rasterization_samples(vk::SampleCountFlags::TYPE_1);
        let depth = vk::PipelineDepthStencilStateCreateInfo::default()
            .depth_test_enable(true)
            .depth_write_enable(true)
            .depth_compare_op(desc.depth_compare);
        let blend_attachments: Vec<_> = desc
            .color_formats
            .iter()
            .map(|_| {
                vk::PipelineColorBlendAttachmentState::default()
                    .color_write_mask(vk::ColorComponentFlags::RGBA)
            })
            .collect();
        let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
        let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let mut rendering = vk::PipelineRenderingCreateInfo::default()
            .color_attachment_formats(&desc.color_formats)
            .depth_attachment_format(desc.depth_format);
        let info = [vk::GraphicsPipelineCreateInfo::default()
            .stages(&stage_infos)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&assembly)
            .viewport_state(&viewport)
            .rasterization_state(&raster)
            .multisample_state(&multisample)
            .depth_stencil_state(&depth)
            .color_blend_state(&blend)
            .dynamic_state(&dynamic)
            .layout(iface.layout)
            .push_next(&mut rendering)];
        // SAFETY: every pointer in `info` refers to locals that outlive the call.
        let result = unsafe {
            iface
                .device()
                .create_graphics_pipelines(vk::PipelineCache::null(), &info, None)
        };
        iface.destroy_module(vs);
        iface.destroy_module(fs);
        let raw = result.map_err(|(_, r)| r).check("vkCreateGraphicsPipelines")?[0];
        Ok(Self {
            iface,
            raw,
            desc: desc.clone(),
        })
    }

    /// Checks `resources` (one per binding slot) against the layout and collects them for the
    /// push-descriptor write of the command that uses them.
    pub fn descriptor_set<'r>(&self, resources: &[Bound<'r>]) -> VkResult<DescriptorSet<'r>> {
        self.iface.descriptor_set(resources)
    }
}

impl Drop for GraphicsPipeline {
    fn drop(&mut self) {
        // SAFETY: the crate waits for its submissions, so the pipeline is idle.
        unsafe { self.iface.device().destroy_pipeline(self.raw, None) };
    }
}

/// Indexed draws from one vertex and index buffer into attachments that are cleared first.
pub struct Draw<'r> {
    pub pipeline: &'r GraphicsPipeline,
    pub set: &'r DescriptorSet<'r>,
    /// Colour attachments with their clear values, in the pipeline's format order.
    pub colors: &'r [(&'r Image, [f32; 4])],
    pub depth: (&'r Image, f32),
    pub vertices: &'r Buffer,
    pub indices: &'r Buffer,
    /// UINT16 or UINT32.
    pub index_type: vk::IndexType,
    /// Drawn in order inside one rendering pass, each with its own push constants.
    pub items: &'r [DrawItem<'r>],
}

/// One vkCmdDrawIndexed of a [`Draw`].
#[derive(Clone, Copy, Debug)]
pub struct DrawItem<'r> {
    pub push: &'r [u8],
    /// Position of the first index in the index buffer, in indices.
    pub first_index: u32,
    pub index_count: u32,
    /// Added to every index before the vertex is fetched.
    pub vertex_offset: i32,
}

/// Bytes of one index of `index_type`; `None` for index types the crate does not draw with.
pub fn index_bytes(index_type: vk::IndexType) -> Option<u64> {
    match index_type {
        vk::IndexType::UINT16 => Some(2),
        vk::IndexType::UINT32 => Some(4),
        _ => None,
    }
}

/// Whether `gpu` can fetch vertex attributes of `format` from a vertex buffer.
pub fn vertex_format_supported(gpu: &Gpu, format: vk::Format) -> bool {
    let shared = &gpu.shared;
    // SAFETY: the physical device belongs to this instance; the call has no other requirement.
    let props = unsafe {
        shared
            .instance
            .raw
            .get_physical_device_format_properties(shared.physical, format)
    };
    props
        .buffer_features
        .contains(vk::FormatFeatureFlags::VERTEX_BUFFER)
}

impl Recorder<'_> {
    /// Clears the attachments, draws, and leaves them in attachment layouts (the next declared
    /// use transitions them). The set's resources are declared with the attachments.
    pub fn draw_indexed(&mut self, draw: &Draw<'_>) -> VkResult<()> {
        let p = draw.pipeline;
        for item in draw.items {
            p.iface.check_push_size(item.push.len())?;
        }
        check_buffers(draw)?;
        if !p.iface.owns(draw.set) {
            return Err(VkError::InvalidArgument(format!(
                "{}: descriptor set from another pipeline",
                p.iface.name
            )));
        }
        if draw.colors.len() != p.desc.color_formats.len()
            || draw
                .colors
                .iter()
                .zip(&p.desc.color_formats)
                .any(|((img, _), f)| img.format != *f)
            || draw.depth.0.format != p.desc.depth_format
        {
            return Err(VkError::InvalidArgument(format!(
                "{}: attachments do not match the pipeline",
                p.iface.name
            )));
        }
        let (width, height) = (draw.depth.0.width, draw.depth.0.height);
        if draw
            .colors
            .iter()
            .any(|(img, _)| img.width != width || img.height != height)
        {
            return Err(VkError::InvalidArgument(format!(
                "{}: attachments differ in size",
                p.iface.name
            )));
        }
        self.declare(&draw.set.uses);
        for (img, _) in draw.colors {
            self.declare(&[Use::Image(img, Access::COLOR_ATTACHMENT_WRITE)]);
        }
        self.declare(&[
            Use::Image(draw.depth.0, Access::DEPTH_ATTACHMENT_WRITE),
            Use::Buffer(draw.vertices, Access::VERTEX_INPUT_READ),
            Use::Buffer(draw.indices, Access::VERTEX_INPUT_READ),
        ]);
        self.flush();
        let color_infos: Vec<_> = draw
            .colors
            .iter()
            .map(|(img, clear)| {
                vk::RenderingAttachmentInfo::default()
                    .image_view(img.view)
                    .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                    .load_op(vk::AttachmentLoadOp::CLEAR)
                    .store_op(vk::AttachmentStoreOp::STORE)
                    .clear_value(vk::ClearValue {
                        color: vk::ClearColorValue { float32: *clear },
                    })
            })
            .collect();
        let depth_info = vk::RenderingAttachmentInfo::default()
            .image_view(draw.depth.0.view)
            .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .clear_value(vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: draw.depth.1,
                    stencil: 0,
                },
            });
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent: vk::Extent2D { width, height },
        };
        let rendering = vk::RenderingInfo::default()
            .render_area(area)
            .layer_count(1)
            .color_attachments(&color_infos)
            .depth_attachment(&depth_info);
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: width as f32,
            height: height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        let d = &self.gpu.device;
        let ext = self.gpu.dynamic_rendering_ext.as_ref();
        // SAFETY: `cmd` is recording; attachments are in the layouts named above (declared);
        // pipeline, set, buffers belong to this device; every index range lies inside the index
        // buffer (`check_buffers`), and the indices name vertices inside the vertex buffer
        // (`GpuMesh::upload` checks its own; `Buffer::from_external`'s contract covers an
        // engine's).
        unsafe {
            match ext {
                Some(e) => e.cmd_begin_rendering(self.cmd, &rendering),
                None => d.cmd_begin_rendering(self.cmd, &rendering),
            }
            d.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::GRAPHICS, p.raw);
            self.gpu.push_descriptor_ext.cmd_push_descriptor_set(
                self.cmd,
                vk::PipelineBindPoint::GRAPHICS,
                p.iface.layout,
                0,
                &draw.set.writes(),
            );
            d.cmd_set_viewport(self.cmd, 0, &[viewport]);
            d.cmd_set_scissor(self.cmd, 0, &[area]);
            d.cmd_bind_vertex_buffers(self.cmd, 0, &[draw.vertices.raw], &[0]);
            d.cmd_bind_index_buffer(self.cmd, draw.indices.raw, 0, draw.index_type);
            for item in draw.items.iter().filter(|i| i.index_count > 0) {
                if !item.push.is_empty() {
                    d.cmd_push_constants(self.cmd, p.iface.layout, p.iface.stages, 0, item.push);
                }
                d.cmd_draw_indexed(
                    self.cmd,
                    item.index_count,
                    1,
                    item.first_index,
                    item.vertex_offset,
                    0,
                );
            }
            match ext {
                Some(e) => e.cmd_end_rendering(self.cmd),
                None => d.cmd_end_rendering(self.cmd),
            }
        }
        Ok(())
    }
}

/// The buffer checks of a draw: usages, index type, and every index range inside the index
/// buffer (a range past its end would read memory the draw does not own).
fn check_buffers(draw: &Draw<'_>) -> VkResult<()> {
    let name = draw.pipeline.iface.name;
    if !draw.vertices.usage.contains(vk::BufferUsageFlags::VERTEX_BUFFER)
        || !draw.indices.usage.contains(vk::BufferUsageFlags::INDEX_BUFFER)
    {
        return Err(VkError::InvalidArgument(format!(
            "{name}: vertex buffer usage {:?}, index buffer usage {:?}",
            draw.vertices.usage, draw.indices.usage
        )));
    }
    let size = index_bytes(draw.index_type)
        .ok_or_else(|| VkError::InvalidArgument(format!("{name}: index type {:?}", draw.index_type)))?;
    let capacity = draw.indices.size_bytes() / size;
    for item in draw.items {
        let end = item.first_index as u64 + item.index_count as u64;
        if end > capacity {
            return Err(VkError::InvalidArgument(format!(
                "{name}: indices {}..{end} of a buffer holding {capacity}",
                item.first_index
            )));
        }
    }
    Ok(())
}
