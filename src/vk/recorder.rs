//! Recording into a command buffer. Passes declare what they use; the recorder turns the
//! declarations into synchronization2 barriers (see `sync`) and records the work.

use super::block::GpuBlock;
use super::error::VkResult;
use super::gpu::GpuShared;
use super::memory::{Buffer, Image};
use super::pipeline::{ComputePipeline, DescriptorSet};
use super::sync::{self, Access};
use super::timestamp::GpuTimer;
use ash::vk;
use std::sync::Arc;

/// One declared use of a resource by the next command.
#[derive(Clone, Copy)]
pub enum Use<'r> {
    Image(&'r Image, Access),
    Buffer(&'r Buffer, Access),
}

/// Records into a command buffer that is in the recording state.
pub struct Recorder<'g> {
    pub(crate) gpu: &'g Arc<GpuShared>,
    pub(crate) cmd: vk::CommandBuffer,
    image_barriers: Vec<vk::ImageMemoryBarrier2<'static>>,
    buffer_barriers: Vec<vk::BufferMemoryBarrier2<'static>>,
    dispatches: u32,
}

impl<'g> Recorder<'g> {
    pub(crate) fn new(gpu: &'g Arc<GpuShared>, cmd: vk::CommandBuffer) -> Self {
        Self {
            gpu,
            cmd,
            image_barriers: Vec::new(),
            buffer_barriers: Vec::new(),
            dispatches: 0,
        }
    }

    /// Records into an engine's command buffer. Nothing is submitted: the crate's commands
    /// run when the engine submits `cmd`. Barriers the crate derives are placed before the
    /// command that needs them; call [`Recorder::flush`] (or [`Recorder::release`] for the
    /// engine's images) before recording your own commands after the crate's.
    ///
    /// # Safety
    /// `cmd` must be a primary command buffer of `gpu`'s device, from a pool of `gpu`'s queue
    /// family, in the recording state, outside a render pass or dynamic rendering instance, and
    /// not recorded into by another thread while the recorder lives. Resources the crate
    /// records against must stay alive until the GPU has finished executing `cmd`.
    pub unsafe fn external(gpu: &'g crate::vk::Gpu, cmd: vk::CommandBuffer) -> Self {
        Self::new(&gpu.shared, cmd)
    }

    /// Leaves `image` (typically an engine's) in `after`: places the barrier from the crate's
    /// last use of it to the engine's next use (stage, access, layout) and records it now.
    /// An `after` layout of `UNDEFINED` means "keep the layout the crate left" (a transition
    /// to UNDEFINED is not allowed).
    pub fn release(&mut self, image: &Image, after: crate::vk::ExternalState) {
        let mut next = after.access();
        if next.layout == vk::ImageLayout::UNDEFINED {
            next.layout = image.tracked_layout();
        }
        self.declare(&[Use::Image(image, next)]);
        self.flush();
    }

    /// The command buffer being recorded (for engines that record their own commands between
    /// the crate's; the recorder's tracked states stay correct as long as those commands do not
    /// touch the crate's resources).
    pub fn command_buffer(&self) -> vk::CommandBuffer {
        self.cmd
    }

    /// How many compute dispatches this recorder has recorded (tests use it to show that a pass
    /// left work out).
    pub fn dispatches_recorded(&self) -> u32 {
        self.dispatches
    }

    /// Declares the uses of the next command; the barriers they need are placed before it.
    pub fn declare(&mut self, uses: &[Use<'_>]) {
        for u in uses {
            match u {
                Use::Image(image, access) => self.use_image(image, *access),
                Use::Buffer(buffer, access) => self.use_buffer(buffer, *access),
            }
        }
    }

    fn use_image(&mut self, image: &Image, next: Access) {
        let mut state = image.state.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(t) = sync::transition(&mut state, next, true) {
            self.image_barriers.push(
                vk::ImageMemoryBarrier2::default()
                    .src_stage_mask(t.src_stage)
                    .src_access_mask(t.src_access)
                    .dst_stage_mask(t.dst_stage)
                    .dst_access_mask(t.dst_access)
                    .old_layout(t.old_layout)
                    .new_layout(t.new_layout)
                    .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                    .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                    .image(image.raw)
                    .subresource_range(image.range()),
            );
        }
    }

    fn use_buffer(&mut self, buffer: &Buffer, next: Access) {
        let mut state = buffer.state.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(t) = sync::transition(&mut state, next, false) {
            self.buffer_barriers.push(
                vk::BufferMemoryBarrier2::default()
                    .src_stage_mask(t.src_stage)
                    .src_access_mask(t.src_access)
                    .dst_stage_mask(t.dst_stage)
                    .dst_access_mask(t.dst_access)
                    .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                    .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                    .buffer(buffer.raw)
                    .offset(0)
                    .size(vk::WHOLE_SIZE),
            );
        }
    }

    /// vkCmdPipelineBarrier2 through the core entry point or the KHR extension (Vulkan 1.2).
    fn pipeline_barrier(&self, dep: &vk::DependencyInfo<'_>) {
        // SAFETY: `cmd` is recording; every barrier in `dep` names live resources of this
        // device (or none, for execution-only barriers).
        unsafe {
            match &self.gpu.sync2_ext {
                Some(ext) => ext.cmd_pipeline_barrier2(self.cmd, dep),
                None => self.gpu.device.cmd_pipeline_barrier2(self.cmd, dep),
            }
        }
    }

    /// Places every pending barrier in one vkCmdPipelineBarrier2 (the crate's own commands do
    /// this before each command; engines call it before recording their own commands after a
    /// declaration).
    pub fn flush(&mut self) {
        if self.image_barriers.is_empty() && self.buffer_barriers.is_empty() {
            return;
        }
        let dep = vk::DependencyInfo::default()
            .image_memory_barriers(&self.image_barriers)
            .buffer_memory_barriers(&self.buffer_barriers);
        self.pipeline_barrier(&dep);
        self.image_barriers.clear();
        self.buffer_barriers.clear();
    }

    /// Dispatches a compute pipeline over `invocations` (x, y: one invocation per pixel, or per
    /// tile; the workgroup count follows from the shader's `local_size`), with the set's
    /// resources and push constants, after the barriers of the set's uses and of everything
    /// declared since the last command.
    pub fn dispatch<P: GpuBlock>(
        &mut self,
        pipeline: &ComputePipeline<P>,
        set: &DescriptorSet<'_>,
        push: &P,
        invocations: [u32; 2],
    ) -> VkResult<()> {
        let groups = pipeline.groups_for(invocations);
        self.bind_compute(pipeline, set, bytemuck::bytes_of(push))?;
        // SAFETY: `cmd` is recording with a compute pipeline bound by `bind_compute`.
        unsafe {
            self.gpu
                .device
                .cmd_dispatch(self.cmd, groups[0], groups[1], groups[2]);
        }
        Ok(())
    }

    /// Dispatches a compute pipeline with the workgroup counts read by the device from
    /// `args` at `offset_bytes` (a `VkDispatchIndirectCommand`: three u32), after the barriers
    /// of the set's uses, of the read of `args` and of everything declared since the last
    /// command.
    pub fn dispatch_indirect<P: GpuBlock>(
        &mut self,
        pipeline: &ComputePipeline<P>,
        set: &DescriptorSet<'_>,
        push: &P,
        args: &Buffer,
        offset_bytes: u64,
    ) -> VkResult<()> {
        // The command's rules: INDIRECT_BUFFER usage, a 4-byte aligned offset and 12 bytes of
        // arguments inside the buffer.
        let command_bytes = std::mem::size_of::<vk::DispatchIndirectCommand>() as u64;
        let inside = offset_bytes
            .checked_add(command_bytes)
            .is_some_and(|end| end <= args.size_bytes());
        if !args.usage.contains(vk::BufferUsageFlags::INDIRECT_BUFFER)
            || !offset_bytes.is_multiple_of(4)
            || !inside
        {
            return Err(crate::vk::VkError::InvalidArgument(format!(
                "{}: indirect arguments at byte {offset_bytes} of a buffer of {} with usage {:?}",
                pipeline.name,
                args.size_bytes(),
                args.usage
            )));
        }
        self.declare(&[Use::Buffer(args, Access::INDIRECT_READ)]);
        self.bind_compute(pipeline, set, bytemuck::bytes_of(push))?;
        // SAFETY: `cmd` is recording with a compute pipeline bound by `bind_compute`; buffer
        // usage, alignment and bounds were checked above.
        unsafe {
            self.gpu
                .device
                .cmd_dispatch_indirect(self.cmd, args.raw, offset_bytes);
        }
        Ok(())
    }

    /// What every dispatch does first: checks the push-constant size and that the set was made
    /// for this pipeline, declares the set's uses and places the pending barriers, and binds
    /// the pipeline, its descriptors and push constants.
    fn bind_compute<P: GpuBlock>(
        &mut self,
        pipeline: &ComputePipeline<P>,
        set: &DescriptorSet<'_>,
        push: &[u8],
    ) -> VkResult<()> {
        pipeline.iface.check_push_size(push.len())?;
        if !pipeline.owns(set) {
            return Err(crate::vk::VkError::InvalidArgument(format!(
                "{}: descriptor set from another pipeline",
                pipeline.name
            )));
        }
        self.declare(&set.uses);
        self.flush();
        self.dispatches += 1;
        let d = &self.gpu.device;
        // SAFETY: `cmd` is recording; pipeline, layout and set belong to this device and the set
        // was made for the pipeline's layout; the push-constant size was checked above.
        unsafe {
            d.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::COMPUTE, pipeline.raw);
            self.gpu.push_descriptor_ext.cmd_push_descriptor_set(
                self.cmd,
                vk::PipelineBindPoint::COMPUTE,
                pipeline.iface.layout,
                0,
                &set.writes(),
            );
            if !push.is_empty() {
                d.cmd_push_constants(
                    self.cmd,
                    pipeline.iface.layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    push,
                );
            }
        }
        Ok(())
    }

    /// Copies one array layer of a colour image into a buffer, tightly packed.
    pub fn copy_image_to_buffer(&mut self, image: &Image, layer: u32, buffer: &Buffer) {
        self.declare(&[
            Use::Image(image, Access::TRANSFER_READ),
            Use::Buffer(buffer, Access::TRANSFER_WRITE),
        ]);
        self.flush();
        let region = buffer_image_region(image, layer);
        // SAFETY: `cmd` is recording, the image is in TRANSFER_SRC_OPTIMAL and the buffer was
        // sized by the caller (checked in `Gpu::read_image_layer`).
        unsafe {
            self.gpu.device.cmd_copy_image_to_buffer(
                self.cmd,
                image.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                buffer.raw,
                &[region],
            );
        }
    }

    /// Copies a whole single-layer colour image into another of the same format and size.
    pub fn copy_image(&mut self, src: &Image, dst: &Image) -> VkResult<()> {
        if (src.format, src.width, src.height, src.layers) != (dst.format, dst.width, dst.height, dst.layers)
        {
            return Err(crate::vk::VkError::InvalidArgument(
                "copy_image: images differ in format or size".into(),
            ));
        }
        self.declare(&[
            Use::Image(src, Access::TRANSFER_READ),
            Use::Image(dst, Access::TRANSFER_WRITE),
        ]);
        self.flush();
        let layers = vk::ImageSubresourceLayers {
            aspect_mask: src.aspect,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: src.layers,
        };
        let region = vk::ImageCopy::default()
            .src_subresource(layers)
            .dst_subresource(layers)
            .extent(vk::Extent3D {
                width: src.width,
                height: src.height,
                depth: 1,
            });
        // SAFETY: `cmd` is recording; both images are in the transfer layouts declared above and
        // have the same format and extent (checked).
        unsafe {
            self.gpu.device.cmd_copy_image(
                self.cmd,
                src.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                dst.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[region],
            )
        };
        Ok(())
    }

    /// Copies tightly packed texels from a buffer into layer 0 of an image.
    pub fn copy_buffer_to_image(&mut self, buffer: &Buffer, image: &Image) {
        self.declare(&[
            Use::Buffer(buffer, Access::TRANSFER_READ),
            Use::Image(image, Access::TRANSFER_WRITE),
        ]);
        self.flush();
        let region = buffer_image_region(image, 0);
        // SAFETY: `cmd` is recording; the image is in TRANSFER_DST_OPTIMAL; the caller sized the
        // buffer (checked in `Gpu::upload_image_f32`).
        unsafe {
            self.gpu.device.cmd_copy_buffer_to_image(
                self.cmd,
                buffer.raw,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[region],
            )
        };
    }

    /// Copies `src` into `dst` (whole of `src`).
    pub fn copy_buffer(&mut self, src: &Buffer, dst: &Buffer) {
        self.declare(&[
            Use::Buffer(src, Access::TRANSFER_READ),
            Use::Buffer(dst, Access::TRANSFER_WRITE),
        ]);
        self.flush();
        let region = vk::BufferCopy {
            src_offset: 0,
            dst_offset: 0,
            size: src.size_bytes().min(dst.size_bytes()),
        };
        // SAFETY: both buffers are live, the region lies inside both.
        unsafe {
            self.gpu
                .device
                .cmd_copy_buffer(self.cmd, src.raw, dst.raw, &[region])
        };
    }

    /// Writes `data` at the start of `buffer` from inside the command buffer
    /// (`vkCmdUpdateBuffer`): the write is ordered with the commands around it, so per-frame
    /// parameters need no host-visible memory and no fence before they are rewritten.
    pub fn update_buffer(&mut self, buffer: &Buffer, data: &[u8]) -> VkResult<()> {
        // The command's limits: at most 65536 bytes, a multiple of 4, inside the buffer.
        let fits = !data.is_empty()
            && data.len() <= 65536
            && data.len().is_multiple_of(4)
            && data.len() as u64 <= buffer.size_bytes();
        if !fits || !buffer.usage.contains(vk::BufferUsageFlags::TRANSFER_DST) {
            return Err(crate::vk::VkError::InvalidArgument(format!(
                "update_buffer: {} bytes into a buffer of {} with usage {:?}",
                data.len(),
                buffer.size_bytes(),
                buffer.usage
            )));
        }
        self.declare(&[Use::Buffer(buffer, Access::TRANSFER_WRITE)]);
        self.flush();
        // SAFETY: `cmd` is recording; size, alignment and TRANSFER_DST usage were checked above.
        unsafe { self.gpu.device.cmd_update_buffer(self.cmd, buffer.raw, 0, data) };
        Ok(())
    }

    /// Fills a buffer with a repeated 32-bit word.
    pub fn fill_buffer(&mut self, buffer: &Buffer, word: u32) {
        self.declare(&[Use::Buffer(buffer, Access::TRANSFER_WRITE)]);
        self.flush();
        // SAFETY: `cmd` is recording; WHOLE_SIZE rounds down to a multiple of 4 as required.
        unsafe {
            self.gpu
                .device
                .cmd_fill_buffer(self.cmd, buffer.raw, 0, vk::WHOLE_SIZE, word)
        };
    }

    /// Clears a colour image (all layers) to `value`.
    pub fn clear_color(&mut self, image: &Image, value: [f32; 4]) {
        self.declare(&[Use::Image(image, Access::TRANSFER_WRITE)]);
        self.flush();
        let color = vk::ClearColorValue { float32: value };
        // SAFETY: `cmd` is recording, the image is in TRANSFER_DST_OPTIMAL.
        unsafe {
            self.gpu.device.cmd_clear_color_image(
                self.cmd,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &color,
                &[image.range()],
            );
        }
    }

    /// Clears the depth aspect of a depth (or depth/stencil) image to `depth`, stencil to 0.
    pub fn clear_depth(&mut self, image: &Image, depth: f32) {
        self.declare(&[Use::Image(image, Access::TRANSFER_WRITE)]);
        self.flush();
        let value = vk::ClearDepthStencilValue { depth, stencil: 0 };
        // SAFETY: `cmd` is recording, the image is in TRANSFER_DST_OPTIMAL; the range is the
        // image's (every aspect of its format).
        unsafe {
            self.gpu.device.cmd_clear_depth_stencil_image(
                self.cmd,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &value,
                &[image.range()],
            );
        }
    }

    /// Marks the start of a named timing region.
    pub fn begin_region(&mut self, timer: &GpuTimer, name: &str) -> VkResult<()> {
        let query = timer.open(name)?;
        self.write_timestamp(timer, query);
        Ok(())
    }

    /// Marks the end of the innermost open region of that name.
    ///
    /// An execution barrier (all commands before -> all commands after) precedes the end
    /// timestamp. The spec already has a timestamp at ALL_COMMANDS wait for earlier commands, but
    /// lavapipe (Mesa 22.3) writes it while a compute dispatch may still be running on its worker
    /// threads: without the barrier, regions around a dispatch measured 0.004-0.14 ms for work of
    /// about 1.5 ms.
    pub fn end_region(&mut self, timer: &GpuTimer, name: &str) -> VkResult<()> {
        let query = timer.close(name)?;
        self.flush();
        let barrier = [vk::MemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            .dst_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)];
        self.pipeline_barrier(&vk::DependencyInfo::default().memory_barriers(&barrier));
        self.write_timestamp(timer, query);
        Ok(())
    }

    fn write_timestamp(&mut self, timer: &GpuTimer, query: u32) {
        self.flush();
        // ALL_COMMANDS: the timestamp is written once every earlier command has finished, so a
        // region measures the work recorded inside it.
        // SAFETY: `cmd` is recording; the query index is inside the pool and was reset on the host.
        unsafe {
            match &self.gpu.sync2_ext {
                Some(ext) => ext.cmd_write_timestamp2(
                    self.cmd,
                    vk::PipelineStageFlags2::ALL_COMMANDS,
                    timer.pool,
                    query,
                ),
                None => self.gpu.device.cmd_write_timestamp2(
                    self.cmd,
                    vk::PipelineStageFlags2::ALL_COMMANDS,
                    timer.pool,
                    query,
                ),
            }
        }
    }
}

/// One whole array layer of `image` against tightly packed texels at the start of a buffer.
fn buffer_image_region(image: &Image, layer: u32) -> vk::BufferImageCopy {
    vk::BufferImageCopy::default()
        .image_subresource(vk::ImageSubresourceLayers {
            aspect_mask: image.aspect,
            mip_level: 0,
            base_array_layer: layer,
            layer_count: 1,
        })
        .image_extent(vk::Extent3D {
            width: image.width,
            height: image.height,
            depth: 1,
        })
}
