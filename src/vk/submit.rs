//! One-shot submission (record, submit, wait on a fence) and host readback.

use super::error::{Check, VkError, VkResult};
use super::gpu::Gpu;
use super::memory::{texel_bytes, Buffer, Image};
use super::recorder::{Recorder, Use};
use super::sync::Access;
use ash::vk;
use gpu_allocator::MemoryLocation;

impl Gpu {
    /// Records commands with `record`, submits them to the queue and waits for completion.
    /// Used by the crate's own front ends and tests; engines record into their own command
    /// buffers instead and submit nothing through the crate. A context made from an engine's
    /// device without a queue refuses with [`VkError::NoQueue`] before recording anything.
    /// [`Gpu::submit_with`] is the same for a `record` with an error type of its own.
    pub fn submit_once<T>(&self, record: impl FnOnce(&mut Recorder<'_>) -> VkResult<T>) -> VkResult<T> {
        self.submit_with(record)
    }

    /// As [`Gpu::submit_once`], for a `record` that fails with an error of its own (anything a
    /// [`VkError`] converts into).
    ///
    /// When `record` fails, what it recorded up to then is still submitted and waited for
    /// before its error is returned: every use it declared has moved the tracked state of its
    /// resources, and only executing those commands makes the state true.
    pub fn submit_with<T, E: From<VkError>>(
        &self,
        record: impl FnOnce(&mut Recorder<'_>) -> Result<T, E>,
    ) -> Result<T, E> {
        let shared = &self.shared;
        if shared.queue().is_none() {
            // Checked before anything is recorded, so the refusal has no side effects.
            return Err(VkError::NoQueue.into());
        }
        let d = &shared.device;
        let pool = shared.one_shot_pool.lock().unwrap_or_else(|p| p.into_inner());
        let info = vk::CommandBufferAllocateInfo::default()
            .command_pool(*pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is locked for the whole recording and submission.
        let cmd = unsafe { d.allocate_command_buffers(&info) }.check("vkAllocateCommandBuffers")?[0];
        let free = |cmd| {
            // SAFETY: the command buffer is not pending (never submitted, or its fence signalled).
            unsafe { d.free_command_buffers(*pool, &[cmd]) }
        };
        let begin = vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: freshly allocated command buffer.
        if let Err(result) = unsafe { d.begin_command_buffer(cmd, &begin) } {
            free(cmd);
            return Err(VkError::Api {
                call: "vkBeginCommandBuffer",
                result,
            }
            .into());
        }
        let mut rec = Recorder::new(shared, cmd);
        let recorded = record(&mut rec);
        rec.flush();
        // SAFETY: the command buffer is recording; ending it is required even on error.
        if let Err(e) = unsafe { d.end_command_buffer(cmd) }.check("vkEndCommandBuffer") {
            free(cmd);
            return Err(e.into());
        }
        // SAFETY: valid device; the fence is destroyed below on every path.
        let fence = match unsafe { d.create_fence(&vk::FenceCreateInfo::default(), None) } {
            Ok(f) => f,
            Err(result) => {
                free(cmd);
                return Err(VkError::Api {
                    call: "vkCreateFence",
                    result,
                }
                .into());
            }
        };
        let cmds = [cmd];
        let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
        let result = {
            let queue = shared.queue_guard();
            let q = (*queue).ok_or(VkError::NoQueue);
            // SAFETY: the queue lock is held (an engine's queue: the engine promised not to use
            // it concurrently, see Gpu::from_external); the command buffer is executable.
            q.and_then(|q| unsafe { d.queue_submit(q, &submit, fence) }.check("vkQueueSubmit"))
        }
        // SAFETY: the fence belongs to this device.
        .and_then(|()| unsafe { d.wait_for_fences(&[fence], true, u64::MAX) }.check("vkWaitForFences"));
        if result.is_err() {
            // A failed submit or wait (device lost) leaves the buffer's state unknown: wait for
            // the device so that freeing it below is safe.
            let _ = self.wait_idle();
        }
        // SAFETY: the fence has signalled (or the device is idle), so neither object is in use.
        unsafe { d.destroy_fence(fence, None) };
        free(cmd);
        result?;
        recorded
    }

    /// Reads one array layer of an image back to the host, tightly packed rows, row 0 first.
    pub fn read_image_layer(&self, image: &Image, layer: u32) -> VkResult<Vec<u8>> {
        let texel = texel_bytes(image.format).ok_or_else(|| {
            VkError::InvalidArgument(format!("readback of format {:?} is not supported", image.format))
        })?;
        if layer >= image.layers {
            return Err(VkError::InvalidArgument(format!(
                "layer {layer} of an image with {} layers",
                image.layers
            )));
        }
        if !image.usage.contains(vk::ImageUsageFlags::TRANSFER_SRC) {
            return Err(VkError::InvalidArgument(
                "image lacks TRANSFER_SRC usage for readback".into(),
            ));
        }
        let bytes = image.width as u64 * image.height as u64 * texel as u64;
        let staging = Buffer::new(
            self,
            bytes,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
            "readback",
        )?;
        self.submit_once(|rec| {
            rec.copy_image_to_buffer(image, layer, &staging);
            rec.declare(&[Use::Buffer(&staging, Access::HOST_READ)]);
            Ok(())
        })?;
        let mapped = staging
            .mapped()
            .ok_or_else(|| VkError::InvalidArgument("readback buffer is not host-visible".into()))?;
        Ok(mapped[..bytes as usize].to_vec())
    }

    /// Reads an R32_SFLOAT (or other 4-byte) layer as f32 values.
    pub fn read_image_f32(&self, image: &Image, layer: u32) -> VkResult<Vec<f32>> {
        if texel_bytes(image.format) != Some(4) {
            return Err(VkError::InvalidArgument(format!(
                "{:?} is not a 32-bit format",
                image.format
            )));
        }
        let bytes = self.read_image_layer(image, layer)?;
        Ok(bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    /// Creates an R32_SFLOAT image holding `values` (row 0 first), with `usage` plus
    /// TRANSFER_DST.
    pub fn upload_image_f32(
        &self,
        values: &[f32],
        width: u32,
        height: u32,
        usage: vk::ImageUsageFlags,
        name: &str,
    ) -> VkResult<Image> {
        if values.len() as u64 != width as u64 * height as u64 {
            return Err(VkError::InvalidArgument(format!(
                "{} values for a {width}x{height} image",
                values.len()
            )));
        }
        let image = Image::new(
            self,
            &super::memory::ImageDesc {
                format: vk::Format::R32_SFLOAT,
                width,
                height,
                layers: 1,
                usage: usage | vk::ImageUsageFlags::TRANSFER_DST,
            },
            name,
        )?;
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut staging = Buffer::new(
            self,
            bytes.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
            name,
        )?;
        staging.write_bytes(&bytes)?;
        self.submit_once(|rec| {
            rec.copy_buffer_to_image(&staging, &image);
            Ok(())
        })?;
        Ok(image)
    }

    /// Reads a whole buffer back (via a staging copy when it is not host-visible).
    pub fn read_buffer(&self, buffer: &Buffer) -> VkResult<Vec<u8>> {
        let staging = Buffer::new(
            self,
            buffer.size_bytes(),
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
            "readback",
        )?;
        self.submit_once(|rec| {
            rec.copy_buffer(buffer, &staging);
            rec.declare(&[Use::Buffer(&staging, Access::HOST_READ)]);
            Ok(())
        })?;
        let mapped = staging
            .mapped()
            .ok_or_else(|| VkError::InvalidArgument("readback buffer is not host-visible".into()))?;
        Ok(mapped.to_vec())
    }

    /// Creates a device-local buffer holding `data` (uploaded through a staging buffer, so it
    /// works on GPUs whose device-local memory is not host-visible).
    pub fn upload_buffer(&self, data: &[u8], usage: vk::BufferUsageFlags, name: &str) -> VkResult<Buffer> {
        let mut staging = Buffer::new(
            self,
            data.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
            name,
        )?;
        staging.write_bytes(data)?;
        let buffer = Buffer::new(
            self,
            data.len() as u64,
            usage | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuOnly,
            name,
        )?;
        self.submit_once(|rec| {
            rec.copy_buffer(&staging, &buffer);
            Ok(())
        })?;
        Ok(buffer)
    }
}
