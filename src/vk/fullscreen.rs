//! Fullscreen draws into one colour attachment (dynamic rendering, no vertex input): how the
//! crate writes into an engine's colour targets of any colour-attachment format.

use super::error::{Check, VkError, VkResult};
use super::gpu::Gpu;
use super::memory::Image;
use super::pipeline::{Bound, DescriptorSet, ShaderInterface};
use super::recorder::{Recorder, Use};
use super::sync::Access;
use ash::vk;

/// How the fragment colour meets the target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Blend {
    /// The target's contents are replaced (and not loaded).
    Replace,
    /// target.rgb = target.rgb x fragment.rgb (alpha kept): fixed-function blending, so it
    /// works on every format with the COLOR_ATTACHMENT_BLEND feature.
    Multiply,
    /// target.rgb = target.rgb + fragment.rgb (alpha kept): light added into a lighting target
    /// (formats with COLOR_ATTACHMENT_BLEND).
    Add,
}

/// The channels a blending draw writes: alpha is the target's own.
const RGB: vk::ColorComponentFlags = vk::ColorComponentFlags::from_raw(
    vk::ColorComponentFlags::R.as_raw()
        | vk::ColorComponentFlags::G.as_raw()
        | vk::ColorComponentFlags::B.as_raw(),
);

/// A pipeline that draws one triangle covering the target.
pub struct FullscreenPipeline {
    iface: ShaderInterface,
    raw: vk::Pipeline,
    format: vk::Format,
    blend: Blend,
}

impl FullscreenPipeline {
    /// `vertex_shader` emits the covering triangle from `gl_VertexIndex` (3 vertices).
    pub fn new(
        gpu: &Gpu,
        vertex_shader: &'static str,
        fragment_shader: &'static str,
        format: vk::Format,
        blend: Blend,
    ) -> VkResult<Self> {
        let iface = ShaderInterface::new::<()>(gpu, fragment_shader, &[vertex_shader, fragment_shader])?;
        let vs = iface.module(vertex_shader)?;
        let fs = match iface.module(fragment_shader) {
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
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default();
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
        let attachment = match blend {
            Blend::Replace => vk::PipelineColorBlendAttachmentState::default()
                .color_write_mask(vk::ColorComponentFlags::RGBA),
            Blend::Multiply => vk::PipelineColorBlendAttachmentState::default()
                .blend_enable(true)
                .src_color_blend_factor(vk::BlendFactor::DST_COLOR)
                .dst_color_blend_factor(vk::BlendFactor::ZERO)
                .color_blend_op(vk::BlendOp::ADD)
                .src_alpha_blend_factor(vk::BlendFactor::ZERO)
                .dst_alpha_blend_factor(vk::BlendFactor::ONE)
                .alpha_blend_op(vk::BlendOp::ADD)
                .color_write_mask(RGB),
            Blend::Add => vk::PipelineColorBlendAttachmentState::default()
                .blend_enable(true)
                .src_color_blend_factor(vk::BlendFactor::ONE)
                .dst_color_blend_factor(vk::BlendFactor::ONE)
                .color_blend_op(vk::BlendOp::ADD)
                .src_alpha_blend_factor(vk::BlendFactor::ZERO)
                .dst_alpha_blend_factor(vk::BlendFactor::ONE)
                .alpha_blend_op(vk::BlendOp::ADD)
                .color_write_mask(RGB),
        };
        let attachments = [attachment];
        let blend_state = vk::PipelineColorBlendStateCreateInfo::default().attachments(&attachments);
        let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let formats = [format];
        let mut rendering = vk::PipelineRenderingCreateInfo::default().color_attachment_formats(&formats);
        let info = [vk::GraphicsPipelineCreateInfo::default()
            .stages(&stage_infos)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&assembly)
            .viewport_state(&viewport)
            .rasterization_state(&raster)
            .multisample_state(&multisample)
            .color_blend_state(&blend_state)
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
            format,
            blend,
        })
    }

    /// The colour-attachment format the pipeline draws into.
    pub fn format(&self) -> vk::Format {
        self.format
    }

    /// How the pipeline meets the target's contents.
    pub fn blend(&self) -> Blend {
        self.blend
    }

    /// Checks `resources` (one per binding slot) against the layout and collects them for the
    /// push-descriptor write of the draw that uses them.
    pub fn descriptor_set<'r>(&self, resources: &[Bound<'r>]) -> VkResult<DescriptorSet<'r>> {
        self.iface.descriptor_set(resources)
    }
}

impl Drop for FullscreenPipeline {
    fn drop(&mut self) {
        // SAFETY: the GPU is done with the pipeline (the crate waits for its own submissions,
        // engines promised so in Gpu::from_external); the interface (a field) goes after it.
        unsafe { self.iface.device().destroy_pipeline(self.raw, None) };
    }
}

impl Recorder<'_> {
    /// Draws the covering triangle into `target` (all of it), declaring the set's resources;
    /// the target is left in COLOR_ATTACHMENT_OPTIMAL.
    pub fn draw_fullscreen(
        &mut self,
        pipeline: &FullscreenPipeline,
        set: &DescriptorSet<'_>,
        target: &Image,
    ) -> VkResult<()> {
        if !pipeline.iface.owns(set) {
            return Err(VkError::InvalidArgument(format!(
                "{}: descriptor set from another pipeline",
                pipeline.iface.name
            )));
        }
        if target.format != pipeline.format || target.layers != 1 {
            return Err(VkError::InvalidArgument(format!(
                "{}: target {:?} x {} layers, the pipeline draws {:?}",
                pipeline.iface.name, target.format, target.layers, pipeline.format
            )));
        }
        if !target.usage.contains(vk::ImageUsageFlags::COLOR_ATTACHMENT) {
            return Err(VkError::MissingUsage {
                image: pipeline.iface.name.to_string(),
                needed: vk::ImageUsageFlags::COLOR_ATTACHMENT,
                has: target.usage,
            });
        }
        self.declare(&set.uses);
        self.declare(&[Use::Image(target, Access::COLOR_ATTACHMENT_WRITE)]);
        self.flush();
        let load = match pipeline.blend {
            // Every pixel is overwritten, so the old contents need not be read.
            Blend::Replace => vk::AttachmentLoadOp::DONT_CARE,
            Blend::Multiply | Blend::Add => vk::AttachmentLoadOp::LOAD,
        };
        let color = [vk::RenderingAttachmentInfo::default()
            .image_view(target.view)
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(load)
            .store_op(vk::AttachmentStoreOp::STORE)];
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent: vk::Extent2D {
                width: target.width,
                height: target.height,
            },
        };
        let rendering = vk::RenderingInfo::default()
            .render_area(area)
            .layer_count(1)
            .color_attachments(&color);
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: target.width as f32,
            height: target.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        let d = &self.gpu.device;
        let ext = self.gpu.dynamic_rendering_ext.as_ref();
        // SAFETY: `cmd` is recording outside a rendering instance; the target is in
        // COLOR_ATTACHMENT_OPTIMAL (declared above) and has the pipeline's format; pipeline and
        // set belong to this device; the draw reads no vertex buffer.
        unsafe {
            match ext {
                Some(e) => e.cmd_begin_rendering(self.cmd, &rendering),
                None => d.cmd_begin_rendering(self.cmd, &rendering),
            }
            d.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::GRAPHICS, pipeline.raw);
            self.gpu.push_descriptor_ext.cmd_push_descriptor_set(
                self.cmd,
                vk::PipelineBindPoint::GRAPHICS,
                pipeline.iface.layout,
                0,
                &set.writes(),
            );
            d.cmd_set_viewport(self.cmd, 0, &[viewport]);
            d.cmd_set_scissor(self.cmd, 0, &[area]);
            d.cmd_draw(self.cmd, 3, 1, 0, 0);
            match ext {
                Some(e) => e.cmd_end_rendering(self.cmd),
                None => d.cmd_end_rendering(self.cmd),
            }
        }
        Ok(())
    }
}
