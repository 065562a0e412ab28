// Tile lists (src/ao/tile_classify.rs, tile_classify.comp): an AO kernel dispatched indirectly over a
// list of 8x8 tiles instead of over the whole image. The classification puts every tile whose
// reach (the kernel's radius around its pixels) holds a deeper layer in the multi-layer list and
// the rest in the single-layer list; each list is one indirect dispatch with its own parameter
// block (layer_count, tile_list_offset), so deeper layers are fetched only where they exist.
// Included by each kernel after ao_common.glsl; the kernel's main calls ao_pixel().
#ifndef LAYERED_AO_TILES_GLSL
#define LAYERED_AO_TILES_GLSL

#include "limits.glsl"

// After the kernel's own bindings: binding 3 is layer 0's normal for the kernels that read it.
#ifdef AO_USES_NORMALS
#define TILE_LIST_BINDING 4
#else
#define TILE_LIST_BINDING 3
#endif

// The tile buffer: per-tile classification words, then the single-layer list, then the
// multi-layer list (each as long as the tile count); a list entry is x | y << 16 in tiles.
layout(set = 0, binding = TILE_LIST_BINDING, std430) readonly buffer TileLists {
    uint tile_words[];
} tile_lists;

// The pixel of this invocation: the usual grid position when the dispatch covers the image
// (tile_list_offset < 0), else the invocation's place in the tile its workgroup was given.
ivec2 ao_pixel() {
    if (ao.tile_list_offset < 0) return ivec2(gl_GlobalInvocationID.xy);
    uint tile = tile_lists.tile_words[uint(ao.tile_list_offset) + gl_WorkGroupID.x];
    return ivec2(int(tile & 0xffffu), int(tile >> 16)) * TILE_PX + ivec2(gl_LocalInvocationID.xy);
}

#endif
