//! The record form of the peel: K layers into a command buffer with no host round trip, into
//! persistent targets, with each layer's covered pixels written to a buffer the host reads
//! when the slot comes round again (one frame later with one frame in flight).
//!
//! The frame plan's layer rule (DESIGN §4/§6, `plan::SceneFacts`) decides how many layers are
//! recorded: with nothing known, all `max_layers`; afterwards the layers that had coverage
//! plus one probe layer, growing by one layer per frame while the probe finds surfaces and
//! shrinking at once when layers empty. Layers that are recorded but turn out empty in the
//! same frame still cost their draws: the GPU cannot skip them without the host.

use super::{
    check_size, placeholder_image, read_counts, DepthPeeler, Layer, LayeredGBuffer, PeelError, PeelGeometry,
    PeelSettings, DEPTH_FORMAT, LAYER_USAGE, MAX_LAYERS, NORMAL_FORMAT, ZBUFFER_FORMAT,
};
use crate::camera::Camera;
use crate::vk::ash::vk;
use crate::vk::{Access, Buffer, Gpu, Image, ImageDesc, MemoryLocation, Recorder, Use};

/// The most frames an engine may have in flight with one set of targets: beyond this an
/// engine has a queue far deeper than the usual 2-3 frames, and the layer count would follow
/// the scene more than 8 frames late.
pub const MAX_FRAMES_IN_FLIGHT: u32 = 8;

/// One frame in flight's coverage counters: `MAX_LAYERS` u32s the count pass adds to, and how
/// many layers the frame that last used the slot recorded.
struct CoverageSlot {
    buffer: Buffer,
    recorded: Option<u32>,
}

/// The G-buffer of the record form, created once per size, layer count and number of frames
/// in flight, and reused by every frame.
pub struct PeelTargets {
    /// Exactly the layers the latest frame recorded, so that every consumer of a
    /// [`LayeredGBuffer`] (kernels, dual resolution, temporal filtering) reads only this
    /// frame's surfaces.
    gbuffer: LayeredGBuffer,
    /// The other allocated layers, kept for frames that record more.
    spare: Vec<Layer>,
    zbuffer: Image,
    placeholder: Image,
    slots: Vec<CoverageSlot>,
    frames_recorded: u64,
    settings: PeelSettings,
    /// Layers the next frame records, from the newest coverage read back.
    layers_next: u32,
    coverage_px: Option<Vec<u64>>,
}

/// What one [`DepthPeeler::record`] recorded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordedPeel {
    /// The layers of [`PeelTargets::gbuffer`] after this record: this frame's surfaces, the
    /// last of them possibly an empty probe.
    pub layers_recorded: u32,
    /// Frame number (0 for the first record into these targets).
    pub frame: u64,
}

impl PeelTargets {
    /// `settings.max_layers` layers of `width` x `height` (depth, and normals when
    /// `settings.normals`), a scratch z-buffer, and one coverage buffer per frame in flight.
    pub fn new(
        gpu: &Gpu,
        width: u32,
        height: u32,
        settings: &PeelSettings,
        frames_in_flight: u32,
    ) -> Result<Self, PeelError> {
        check_size(gpu, settings, width, height)?;
        if !(1..=MAX_FRAMES_IN_FLIGHT).contains(&frames_in_flight) {
            return Err(PeelError::InvalidSettings(format!(
                "frames_in_flight {frames_in_flight} outside 1..={MAX_FRAMES_IN_FLIGHT}"
            )));
        }
        let image = |format, usage, name: &str| {
            Image::new(
                gpu,
                &ImageDesc {
                    format,
                    width,
                    height,
                    layers: 1,
                    usage,
                },
                name,
            )
        };
        let mut layers = Vec::new();
        for _ in 0..settings.max_layers {
            layers.push(Layer {
                depth: image(DEPTH_FORMAT, LAYER_USAGE, "peel depth")?,
                normal: match settings.normals {
                    true => Some(image(NORMAL_FORMAT, LAYER_USAGE, "peel normal")?),
                    false => None,
                },
            });
        }
        let zbuffer = image(
            ZBUFFER_FORMAT,
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
            "peel z-buffer",
        )?;
        let mut slots = Vec::new();
        for _ in 0..frames_in_flight {
            slots.push(CoverageSlot {
                buffer: Buffer::new(
                    gpu,
                    4 * MAX_LAYERS as u64,
                    vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
                    MemoryLocation::GpuToCpu,
                    "peel coverage",
                )?,
                recorded: None,
            });
        }
        Ok(Self {
            gbuffer: LayeredGBuffer {
                width,
                height,
                layers,
                coverage_px: Vec::new(),
                gbuffer_ms: 0.0,
            },
            spare: Vec::new(),
            zbuffer,
            placeholder: placeholder_image(gpu)?,
            slots,
            frames_recorded: 0,
            settings: *settings,
            layers_next: settings.max_layers,
            coverage_px: None,
        })
    }

    /// The layers the latest record recorded (all `max_layers` before the first), ready for
    /// `AoPass::record` and every other pass that reads a G-buffer; its `coverage_px` is left
    /// empty (the counts arrive later, see [`PeelTargets::coverage_px`]).
    pub fn gbuffer(&self) -> &LayeredGBuffer {
        &self.gbuffer
    }

    pub fn settings(&self) -> &PeelSettings {
        &self.settings
    }

    pub fn frames_in_flight(&self) -> u32 {
        self.slots.len() as u32
    }

    /// Covered pixels per recorded layer of the newest frame read back (`frames_in_flight`
    /// frames before the latest record); `None` before any was.
    pub fn coverage_px(&self) -> Option<&[u64]> {
        self.coverage_px.as_deref()
    }

    /// Layers the next record will record, as far as the coverage read back so far tells.
    pub fn layers_next(&self) -> u32 {
        self.layers_next
    }

    /// Device memory of every allocated layer, the z-buffer and the coverage buffers.
    pub fn bytes(&self) -> u64 {
        let spare: u64 = self
            .spare
            .iter()
            .map(|l| l.depth.size_bytes() + l.normal.as_ref().map_or(0, |n| n.size_bytes()))
            .sum();
        self.gbuffer.bytes()
            + spare
            + self.zbuffer.size_bytes()
            + self.placeholder.size_bytes()
            + self.slots.iter().map(|s| s.buffer.size_bytes()).sum::<u64>()
    }
}

/// The frame plan's rule: the layers with coverage (leading non-empty counts) plus one probe,
/// within 1..=max_layers. All recorded layers covered means the probe (or the last layer)
/// found surfaces, so the next frame grows by one.
pub fn next_layer_count(coverage_px: &[u64], max_layers: u32) -> u32 {
    let present = coverage_px.iter().take_while(|&&c| c > 0).count() as u32;
    (present + 1).clamp(1, max_layers.max(1))
}

impl DepthPeeler {
    /// Records this frame's peel of `geometry` into `targets` and submits nothing.
    ///
    /// Contract with the engine (the usual one for per-frame resources): frame `n` (counting
    /// records into these targets) may be recorded once frame `n - frames_in_flight` has
    /// finished executing, and command buffers are submitted to one queue in the order they
    /// were recorded. The coverage that frame wrote is read here, on the host, to choose this
    /// frame's layer count. Everything is checked before the first command is recorded, so a
    /// refusal leaves the command buffer untouched.
    ///
    /// Before: the vertex and index buffers hold their data, made available to the
    /// vertex-input stage (see [`crate::vk::Buffer::from_external`]). After: the layers are in
    /// `SHADER_READ_ONLY_OPTIMAL`, last read by the count pass (compute); the recorder tracks
    /// that, so passes recorded next (the kernels) get their barriers.
    pub fn record(
        &self,
        rec: &mut Recorder<'_>,
        gpu: &Gpu,
        geometry: &PeelGeometry<'_>,
        camera: &Camera,
        targets: &mut PeelTargets,
    ) -> Result<RecordedPeel, PeelError> {
        let pass = self.pass(gpu, geometry, camera, &targets.settings, &targets.zbuffer)?;
        let frame = targets.frames_recorded;
        let index = (frame % targets.slots.len() as u64) as usize;
        let slot = &mut targets.slots[index];
        if let Some(recorded) = slot.recorded {
            let counts = read_counts(&slot.buffer, recorded as usize)?;
            targets.layers_next = next_layer_count(&counts, targets.settings.max_layers);
            targets.coverage_px = Some(counts);
        }
        let wanted = targets.layers_next as usize;
        // Layers move between the G-buffer and the spares as values: their images, views and
        // tracked states go with them, so the barriers against earlier frames stay right.
        let layers = &mut targets.gbuffer.layers;
        while layers.len() > wanted {
            targets.spare.extend(layers.pop());
        }
        while layers.len() < wanted {
            match targets.spare.pop() {
                Some(l) => layers.push(l),
                None => break,
            }
        }
        // Every layer is allocated (`max_layers` >= `layers_next`), so this is `wanted`.
        let layers_recorded = layers.len() as u32;
        let slot = &targets.slots[index];
        rec.clear_color(&targets.placeholder, [0.0; 4]);
        rec.fill_buffer(&slot.buffer, 0);
        for k in 0..layers_recorded {
            let layer = &targets.gbuffer.layers[k as usize];
            let previous = match k {
                0 => &targets.placeholder,
                _ => &targets.gbuffer.layers[k as usize - 1].depth,
            };
            self.record_layer(rec, &pass, k, previous, layer, (&slot.buffer, k))?;
        }
        rec.declare(&[Use::Buffer(&slot.buffer, Access::HOST_READ)]);
        targets.slots[index].recorded = Some(layers_recorded);
        targets.frames_recorded += 1;
        Ok(RecordedPeel {
            layers_recorded,
            frame,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::next_layer_count;

    #[test]
    fn layers_follow_coverage_plus_one_probe() {
        // Two layers covered, the probe empty: keep two plus the probe.
        assert_eq!(next_layer_count(&[100, 40, 0], 4), 3);
        // The probe found surfaces: grow by one.
        assert_eq!(next_layer_count(&[100, 40, 3], 4), 4);
        // Never beyond the request, never below one (a sky frame still probes).
        assert_eq!(next_layer_count(&[100, 40, 3, 1], 4), 4);
        assert_eq!(next_layer_count(&[0, 0, 0, 0], 4), 1);
        // Shrink at once.
        assert_eq!(next_layer_count(&[100, 0, 0, 0], 4), 2);
    }
}
