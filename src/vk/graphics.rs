//! Graphics pipelines for dynamic rendering (no render pass objects), and the recorder's
//! indexed draw into colour and depth attachments.

use super::error::{Check, VkError, VkResult};
use super::gpu::Gpu;
use super::memory::{Buffer, Image};
use super::pipeline::{BindingKind, Bound, DescriptorSet, ShaderInterface};
use super::recorder::{Recorder, Use};
use super::sync::Access;
use ash::vk;

/// How a graphics pipeline rasterises: vertex layout, attachments, depth test.
#[derive(Clone, Debug)]
pub struct GraphicsDesc {
    pub vertex_shader: &'static str,
    pub fragment_shader: &'static str,
    /// Bytes per vertex; attributes are consecutive `vec3`s at offsets 0, 12, ...
    pub vertex_stride_bytes: u32,
    pub vec3_attributes: u32,
    pub color_formats: Vec<vk::Format>,
    pub depth_format: vk::Format,
    /// LESS for standard depth, GREATER for reversed depth.
    pub depth_compare: vk::CompareOp,
    pub bindings: Vec<BindingKind>,
    pub push_constant_bytes: u32,
}

/// A graphics pipeline; culling is off (depth peeling needs both facings).
pub struct GraphicsPipeline {
    pub(crate) iface: ShaderInterface,
    pub(crate) raw: vk::Pipeline,
    desc: GraphicsDesc,
}

impl GraphicsPipeline {
    pub fn new(gpu: &Gpu, desc: &GraphicsDesc) -> VkResult<Self> {
        let stages = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT;
        let iface = ShaderInterface::new(
            gpu,
            desc.fragment_shader,
            stages,
            &desc.bindings,
            desc.push_constant_bytes,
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
        let attributes: Vec<_> = (0..desc.vec3_attributes)
            .map(|i| vk::VertexInputAttributeDescription {
                location: i,
                binding: 0,
                format: vk::Format::R32G32B32_SFLOAT,
                offset: 12 * i,
            })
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

/// One indexed draw into attachments that are cleared first.
pub struct Draw<'r> {
    pub pipeline: &'r GraphicsPipeline,
    pub set: &'r DescriptorSet<'r>,
    pub push: &'r [u8],
    /// Colour attachments with their clear values, in the pipeline's format order.
    pub colors: &'r [(&'r Image, [f32; 4])],
    pub depth: (&'r Image, f32),
    pub vertices: &'r Buffer,
    pub indices: &'r Buffer,
    pub index_count: u32,
}

impl Recorder<'_> {
    /// Clears the attachments, draws, and leaves them in attachment layouts (the next declared
    /// use transitions them). Sampled inputs must be declared by the caller beforehand.
    pub fn draw_indexed(&mut self, draw: &Draw<'_>) -> VkResult<()> {
        let p = draw.pipeline;
        p.iface.check_push_size(draw.push.len())?;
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
        // pipeline, set, buffers belong to this device; the index count is the caller's promise
        // that it lies inside the index buffer (GpuMesh guarantees it).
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
            if !draw.push.is_empty() {
                d.cmd_push_constants(self.cmd, p.iface.layout, p.iface.stages, 0, draw.push);
            }
            d.cmd_set_viewport(self.cmd, 0, &[viewport]);
            d.cmd_set_scissor(self.cmd, 0, &[area]);
            d.cmd_bind_vertex_buffers(self.cmd, 0, &[draw.vertices.raw], &[0]);
            d.cmd_bind_index_buffer(self.cmd, draw.indices.raw, 0, vk::IndexType::UINT32);
            if draw.index_count > 0 {
                d.cmd_draw_indexed(self.cmd, draw.index_count, 1, 0, 0, 0);
            }
            match ext {
                Some(e) => e.cmd_end_rendering(self.cmd),
                None => d.cmd_end_rendering(self.cmd),
            }
        }
        Ok(())
    }
}
