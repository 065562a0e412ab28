// Only `pub const NAME: u32` items: build.rs includes this file and writes each one as a
// `#define` into the generated GLSL header `limits.glsl`, so host and shaders share one value.

/// Most layers a peel makes and a kernel binds; past 8 a layer's peel pass costs more than it adds.
pub const MAX_LAYERS: u32 = 8;

/// Edge of every per-pixel compute workgroup: 8x8 = 64 invocations fill whole subgroups of 8 to 64.
pub const WORKGROUP_SIZE_PX: u32 = 8;

/// Edge of an AO tile-list tile: one kernel workgroup covers one tile, so it is the workgroup edge.
pub const TILE_PX: u32 = WORKGROUP_SIZE_PX;
