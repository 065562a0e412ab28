//! Tile lists for the AO kernels (shaders-glsl/tile_classify.comp, include/tiles.glsl): deeper
//! layers are read only by the 8x8 tiles whose reach holds one, so the cost of K layers follows
//! the coverage of the deeper layers rather than the screen size.
//!
//! Per frame, two dispatches of the classification (per tile: "has a second layer" and the
//! kernel's reach; then per tile: the list it belongs to) fill a tile buffer and two
//! `VkDispatchIndirectCommand`s; the kernel then runs once per list, the single-layer list with
//! `layer_count = 1`, the multi-layer list with every layer. Tiles with no surface at all (sky)
//! are in neither list: the classification writes their 1, which is what the kernels write for
//! sky. Nothing leaves the device, so the frame needs no wait between classification and
//! kernel.
//!
//! A single-layer tile reads exactly what the whole-image kernel would have read there: every
//! pixel it can fetch has an empty layer 1 (hence empty deeper layers), and its parameter block
//! says so (`deeper_layers_empty`), so the kernels treat a missing exit as an open surface as
//! they do after reading the empty layer. With a guard band the border's texels belong to no
//! tile, so a tile whose reach leaves the frame takes the multi-layer list. The output is the
//! same, bit for bit (tests/plan.rs; with a guard band, tests/guard_band.rs).

use super::AoError;
use crate::vk::ash::vk;
use crate::vk::{Bound, Buffer, ComputePipeline, Gpu, Image, Recorder};

/// Tile edge in pixels: one kernel workgroup per tile.
pub use crate::limits::TILE_PX;
/// The dispatch buffer: the single-layer list's command at byte 0, the multi-layer list's at
/// byte 16 (commands are 12 bytes; 16 keeps each on its own 16-byte boundary).
pub const DISPATCH_OFFSETS_BYTES: [u64; 2] = [0, 16];
pub const DISPATCH_BUFFER_BYTES: u64 = 32;
/// Words per tile in the tile buffer: its classification, its slot in the single-layer list and
/// its slot in the multi-layer list (a tile lands in one list, but either may hold every tile).
pub const WORDS_PER_TILE: u64 = 3;

crate::vk::gpu_block! {
    /// Host mirror of tile_classify.comp's push constants.
    struct ClassifyPush {
        tiles: [i32; 2],
        stage: i32,
        pad: i32,
    }
}

/// When the AO kernels run over tile lists instead of over the whole image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum TileLists {
    /// Never: every kernel dispatch covers the whole image.
    Off,
    /// With two or more layers, on images of at least [`AUTO_MIN_TILES`] tiles.
    Auto,
    /// Whenever there are two or more layers, whatever the size (tests, `bench --tiles`).
    On,
}

/// The smallest image (in 8x8 tiles) on which [`TileLists::Auto`] uses tile lists: 1200 is
/// 320x240. Their cost (two classification dispatches and a second kernel dispatch) is nearly
/// fixed while what they save grows with the pixels. Measured on lavapipe with `bench --tiles`
/// (K = 4 on `plane` with a floating box, 15% of the tiles multi-layer, tiled against
/// whole-image AO time): at 160x120 (300 tiles) they cost 7-30%; at 320x240 -7% to +6%, at
/// 640x480 -8% to +4% (2026-12-17), so below this size they only cost.
pub const AUTO_MIN_TILES: u32 = 1200;

impl TileLists {
    /// Whether a kernel over `width` x `height` that reads `layers` layers runs over tile
    /// lists: only with deeper layers to leave out, and under `Auto` only on large enough images.
    pub fn used(self, width: u32, height: u32, layers: u32) -> bool {
        let (tx, ty) = tile_grid(width, height);
        match self {
            TileLists::Off => false,
            TileLists::Auto => layers >= 2 && tx as u64 * ty as u64 >= AUTO_MIN_TILES as u64,
            TileLists::On => layers >= 2,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            TileLists::Off => "off",
            TileLists::Auto => "auto",
            TileLists::On => "on",
        }
    }
}

/// The tile grid of an image, rounded up so a partial edge tile is included.
pub fn tile_grid(width: u32, height: u32) -> (u32, u32) {
    (width.div_ceil(TILE_PX), height.div_ceil(TILE_PX))
}

/// Bytes of the tile buffer for an image of that size.
pub fn tile_buffer_bytes(width: u32, height: u32) -> u64 {
    let (tx, ty) = tile_grid(width, height);
    WORDS_PER_TILE * 4 * tx as u64 * ty as u64
}

/// Usage of the tile buffer: written by the classification, read by the kernels.
pub const TILES_USAGE: vk::BufferUsageFlags = vk::BufferUsageFlags::STORAGE_BUFFER;
/// Usage of the dispatch buffer: reset by an update, written by the classification, read by
/// the indirect dispatches and, in tests, read back.
pub const DISPATCH_USAGE: vk::BufferUsageFlags = vk::BufferUsageFlags::from_raw(
    vk::BufferUsageFlags::STORAGE_BUFFER.as_raw()
        | vk::BufferUsageFlags::INDIRECT_BUFFER.as_raw()
        | vk::BufferUsageFlags::TRANSFER_DST.as_raw()
        | vk::BufferUsageFlags::TRANSFER_SRC.as_raw(),
);

/// The buffers of one image's tile lists, rewritten every frame: the tile buffer, the two
/// indirect commands, and the single-layer list's parameter block (the multi-layer list uses
/// the term's own).
#[derive(Clone, Copy)]
pub struct TileTargets<'a> {
    pub tiles: &'a Buffer,
    pub dispatch: &'a Buffer,
    pub single_params: &'a Buffer,
    /// The tile grid of the image.
    pub grid: (u32, u32),
}

impl TileTargets<'_> {
    pub fn tile_count(&self) -> u32 {
        self.grid.0 * self.grid.1
    }
}

/// The two indirect commands of the last frame in a dispatch buffer read back (tests: how
/// many tiles each list got). Each is (x, y, z) workgroups.
pub fn read_dispatch(gpu: &Gpu, dispatch: &Buffer) -> Result<[[u32; 3]; 2], AoError> {
    let bytes = gpu.read_buffer(dispatch)?;
    let word =
        |i: usize| u32::from_le_bytes([bytes[4 * i], bytes[4 * i + 1], bytes[4 * i + 2], bytes[4 * i + 3]]);
    Ok([[word(0), word(1), word(2)], [word(4), word(5), word(6)]])
}

/// The classification pipeline.
pub struct TilePass {
    pipeline: ComputePipeline<ClassifyPush>,
}

impl TilePass {
    pub fn new(gpu: &Gpu) -> Result<Self, AoError> {
        Ok(Self {
            pipeline: ComputePipeline::new(gpu, "tile_classify.comp")?,
        })
    }

    /// Records the classification of `gbuffer`'s tiles into `tiles` (its lists and indirect
    /// commands). `params` is the multi-layer parameter block, already written in the command
    /// stream; `ao_image` is the AO output: written here for sky-only tiles, by the kernels
    /// elsewhere.
    pub fn record(
        &self,
        rec: &mut Recorder<'_>,
        params: &Buffer,
        ao_image: &Image,
        depths: &[&Image],
        tiles: &TileTargets<'_>,
    ) -> Result<(), AoError> {
        // Both lists start empty; y and z of each command are 1.
        let mut reset = Vec::with_capacity(DISPATCH_BUFFER_BYTES as usize);
        for word in [0u32, 1, 1, 0, 0, 1, 1, 0] {
            reset.extend_from_slice(&word.to_le_bytes());
        }
        rec.update_buffer(tiles.dispatch, &reset)?;
        let set = self.pipeline.descriptor_set(&[
            Bound::UniformBuffer(params),
            Bound::StorageImage(ao_image),
            Bound::SampledImages(depths),
            Bound::StorageBuffer(tiles.tiles),
            Bound::StorageBuffer(tiles.dispatch),
        ])?;
        let (tx, ty) = tiles.grid;
        for stage in 0..2i32 {
            let push = ClassifyPush {
                tiles: [tx as i32, ty as i32],
                stage,
                pad: 0,
            };
            // Both stages: one invocation per tile; stage 0 writes the sky-only tiles' AO.
            rec.dispatch(&self.pipeline, &set, &push, [tx, ty])?;
        }
        Ok(())
    }
}

/// The block's place in its shader, for the crate's block test.
#[cfg(test)]
pub(crate) const BLOCKS: &[crate::vk::BlockEntry] = &[crate::vk::BlockEntry::push::<ClassifyPush>(
    "ClassifyPush",
    &["tile_classify.comp"],
)];
