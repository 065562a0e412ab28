//! The frame's resources as declarations. Every image and buffer a frame holds is declared
//! once, by name, with what it is, the pass that writes it and whether its contents outlive
//! the frame; [`Resources`] allocates exactly the declarations, and the frame plan prints
//! them, so the plan is what exists.
//!
//! When the declarations change (the scene grew a layer, dual resolution switched on), the
//! table keeps what is declared alike, creates what is new and retires what is gone: a retired
//! resource is freed only once the frames in flight that may still use it have finished.

use crate::vk::ash::vk;
use crate::vk::{texel_bytes, Buffer, Gpu, Image, ImageDesc, MemoryLocation, VkResult};

/// Whether a resource's contents matter past the frame that writes them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Lifetime {
    /// Written every frame before it is read (a G-buffer layer, an intermediate AO term).
    Frame,
    /// Read by a later frame or by the host afterwards (temporal history, coverage counts).
    Persistent,
}

/// One image of the frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageDecl {
    pub name: String,
    pub desc: ImageDesc,
    /// The pass that writes it.
    pub written_by: &'static str,
    pub lifetime: Lifetime,
}

impl ImageDecl {
    /// Texel bytes x extent x layers (what the allocator hands out on lavapipe; drivers may
    /// pad).
    pub fn bytes(&self) -> u64 {
        let d = &self.desc;
        texel_bytes(d.format).unwrap_or(4) as u64 * d.width as u64 * d.height as u64 * d.layers as u64
    }
}

/// One buffer of the frame.
#[derive(Clone, Debug, PartialEq)]
pub struct BufferDecl {
    pub name: String,
    pub size_bytes: u64,
    pub usage: vk::BufferUsageFlags,
    pub location: MemoryLocation,
    pub written_by: &'static str,
    pub lifetime: Lifetime,
}

/// An image of the frame, by its place in the declarations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImageId(usize);

/// A buffer of the frame, by its place in the declarations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BufferId(usize);

/// Every resource a frame holds, in declaration order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Declarations {
    pub images: Vec<ImageDecl>,
    pub buffers: Vec<BufferDecl>,
}

impl Declarations {
    pub fn image(
        &mut self,
        name: impl Into<String>,
        desc: ImageDesc,
        written_by: &'static str,
        lifetime: Lifetime,
    ) -> ImageId {
        self.images.push(ImageDecl {
            name: name.into(),
            desc,
            written_by,
            lifetime,
        });
        ImageId(self.images.len() - 1)
    }

    pub fn buffer(
        &mut self,
        name: impl Into<String>,
        size_bytes: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
        written_by: &'static str,
        lifetime: Lifetime,
    ) -> BufferId {
        self.buffers.push(BufferDecl {
            name: name.into(),
            size_bytes,
            usage,
            location,
            written_by,
            lifetime,
        });
        BufferId(self.buffers.len() - 1)
    }

    /// Bytes of every declared image and buffer.
    #[cfg(test)]
    fn total_bytes(&self) -> u64 {
        self.images.iter().map(ImageDecl::bytes).sum::<u64>()
            + self.buffers.iter().map(|b| b.size_bytes).sum::<u64>()
    }
}

fn same_image(a: &ImageDesc, b: &ImageDesc) -> bool {
    (a.format, a.width, a.height, a.layers, a.usage) == (b.format, b.width, b.height, b.layers, b.usage)
}

fn same_buffer(a: &BufferDecl, b: &BufferDecl) -> bool {
    (a.size_bytes, a.usage, a.location) == (b.size_bytes, b.usage, b.location)
}

/// Resources no longer declared, kept until the frames that may use them have finished.
struct Retired {
    /// The frame whose recording retired them (the last frame that used them is the one
    /// before).
    at_frame: u64,
    /// Held only to be dropped later.
    _held: (Vec<Image>, Vec<Buffer>),
}

/// The allocated resources of the current declarations, indexed by [`ImageId`] and
/// [`BufferId`].
#[derive(Default)]
pub struct Resources {
    decls: Declarations,
    images: Vec<Image>,
    buffers: Vec<Buffer>,
    retired: Vec<Retired>,
}

impl Resources {
    pub fn image(&self, id: ImageId) -> &Image {
        &self.images[id.0]
    }

    pub fn buffer(&self, id: BufferId) -> &Buffer {
        &self.buffers[id.0]
    }

    /// The image declared under `name`, if any.
    pub fn image_named(&self, name: &str) -> Option<&Image> {
        let i = self.decls.images.iter().position(|d| d.name == name)?;
        self.images.get(i)
    }

    /// The buffer declared under `name`, if any.
    pub fn buffer_named(&self, name: &str) -> Option<&Buffer> {
        let i = self.decls.buffers.iter().position(|d| d.name == name)?;
        self.buffers.get(i)
    }

    /// Bytes of the live (declared) resources, as the allocator sized them.
    pub fn bytes(&self) -> u64 {
        self.images.iter().map(Image::size_bytes).sum::<u64>()
            + self.buffers.iter().map(Buffer::size_bytes).sum::<u64>()
    }

    /// Makes the resources those of `decls` before frame `frame` is recorded, with
    /// `frames_in_flight` frames possibly still executing: what is declared alike (same name
    /// and description) is kept with its contents and synchronisation state, the rest is made
    /// anew, and what is no longer declared is retired. Retired resources older than the
    /// frames in flight are freed. On failure nothing changes.
    pub fn sync(
        &mut self,
        gpu: &Gpu,
        decls: &Declarations,
        frame: u64,
        frames_in_flight: u32,
    ) -> VkResult<()> {
        // The frame after the retiring one's predecessor finished is `at_frame - 1 +
        // frames_in_flight`: frame n is recorded only once frame n - frames_in_flight is done.
        self.retired
            .retain(|r| frame < r.at_frame.saturating_sub(1) + frames_in_flight as u64);
        if *decls == self.decls && self.images.len() == decls.images.len() {
            return Ok(());
        }
        // Which old resource each declaration keeps, if any.
        let mut image_claims = vec![None; decls.images.len()];
        let mut old_taken = vec![false; self.images.len()];
        for (i, d) in decls.images.iter().enumerate() {
            let found = self
                .decls
                .images
                .iter()
                .enumerate()
                .find(|(j, o)| !old_taken[*j] && o.name == d.name && same_image(&o.desc, &d.desc));
            if let Some((j, _)) = found {
                old_taken[j] = true;
                image_claims[i] = Some(j);
            }
        }
        let mut buffer_claims = vec![None; decls.buffers.len()];
        let mut old_buffer_taken = vec![false; self.buffers.len()];
        for (i, d) in decls.buffers.iter().enumerate() {
            let found = self
                .decls
                .buffers
                .iter()
                .enumerate()
                .find(|(j, o)| !old_buffer_taken[*j] && o.name == d.name && same_buffer(o, d));
            if let Some((j, _)) = found {
                old_buffer_taken[j] = true;
                buffer_claims[i] = Some(j);
            }
        }
        // Make what is new first, so that a failure leaves the old set whole.
        let mut made_images = Vec::with_capacity(decls.images.len());
        for (d, claim) in decls.images.iter().zip(&image_claims) {
            made_images.push(match claim {
                Some(_) => None,
                None => Some(Image::new(gpu, &d.desc, &d.name)?),
            });
        }
        let mut made_buffers = Vec::with_capacity(decls.buffers.len());
        for (d, claim) in decls.buffers.iter().zip(&buffer_claims) {
            made_buffers.push(match claim {
                Some(_) => None,
                None => Some(Buffer::new(gpu, d.size_bytes, d.usage, d.location, &d.name)?),
            });
        }
        let mut old_images: Vec<Option<Image>> =
            std::mem::take(&mut self.images).into_iter().map(Some).collect();
        let mut old_buffers: Vec<Option<Buffer>> =
            std::mem::take(&mut self.buffers).into_iter().map(Some).collect();
        for (made, claim) in made_images.into_iter().zip(&image_claims) {
            let image = made.or_else(|| claim.and_then(|j| old_images[j].take()));
            self.images.extend(image);
        }
        for (made, claim) in made_buffers.into_iter().zip(&buffer_claims) {
            let buffer = made.or_else(|| claim.and_then(|j| old_buffers[j].take()));
            self.buffers.extend(buffer);
        }
        self.decls = decls.clone();
        let images: Vec<Image> = old_images.into_iter().flatten().collect();
        let buffers: Vec<Buffer> = old_buffers.into_iter().flatten().collect();
        if !images.is_empty() || !buffers.is_empty() {
            self.retired.push(Retired {
                at_frame: frame,
                _held: (images, buffers),
            });
        }
        Ok(())
    }

    /// Frees the retired resources now: the GPU has finished every frame that used them.
    pub fn free_retired(&mut self) {
        self.retired.clear();
    }

    /// Frees everything, retired resources included (the GPU must be done with every frame
    /// that used them).
    pub fn clear(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn declarations_count_their_bytes() {
        let mut d = Declarations::default();
        let desc = ImageDesc::single_layer(vk::Format::R16G16_SFLOAT, 10, 3, vk::ImageUsageFlags::SAMPLED);
        d.image("normal", desc, "peel", Lifetime::Frame);
        d.buffer(
            "counts",
            32,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuToCpu,
            "peel",
            Lifetime::Persistent,
        );
        assert_eq!(d.total_bytes(), 4 * 10 * 3 + 32);
    }
}
