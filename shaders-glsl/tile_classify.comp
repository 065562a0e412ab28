#version 460
// Tile classification for the AO kernels' tile lists (src/ao/tiles.rs, include/tiles.glsl).
//
// Stage 0 (one workgroup per 8x8 tile): whether any pixel of the tile has a surface, whether
// any has a second layer, and the tile's reach: the farthest (in pixels, per axis) any kernel
// may fetch from one of its pixels. Stage 1 (one invocation per tile): a sky-only tile goes to
// no list (the AO output was cleared to 1, what the kernels write for sky); a tile goes to the
// multi-layer list when a tile within its reach has a second layer, else to the single-layer
// list, and the list's indirect dispatch count grows by one. Layers are packed front to back (an empty layer 1 means every
// deeper layer is empty too), so layer 1 alone decides.
//
// The reach bounds every kernel: all of them fetch within the sphere of the clamped world
// radius r = min(R, radius_px_max / px_per_world(d)) around the receiver at depth d. hbao and
// gtao march at most r * px_per_world(d) pixels in screen space; ssao and ssao-normal project
// view-space points, and a point up to r nearer the camera projects up to d / (d - r) times
// farther out (perspective; orthographic keeps the scale). Two pixels more cover the rounding of
// a sample to its pixel and ssao's one-pixel slope neighbours. A receiver within r of the eye
// could project anywhere: its reach is the whole image.
#include "ao_common.glsl"

layout(set = 0, binding = 3, std430) buffer TileLists {
    uint tile_words[];
} tile_lists;

// Indirect dispatch commands: single-layer list at word 0, multi-layer list at word 4.
layout(set = 0, binding = 4, std430) buffer TileDispatch {
    uint words[8];
} dispatch;

layout(push_constant) uniform Push {
    ivec2 tiles;  // tile grid size
    int stage;    // 0: classify each tile, 1: build the lists
    int pad;
} pc;

// A classification word: bit 0 = the tile has a second layer, bit 1 = the tile has a surface;
// bits 2.. = reach in tiles.
const uint DEEPER_BIT = 1u;
const uint COVERED_BIT = 2u;
const uint REACH_SHIFT = 2u;
// Reach in tiles that stands for "the whole image" (a grid is at most 2048 tiles across).
const uint WHOLE_IMAGE_TILES = 4096u;

shared uint s_flags;
shared uint s_reach_tiles;

uint pixel_reach_px(ivec2 p) {
    float s = stored_depth(0, p);
    if (is_empty_depth(s)) return 0u;  // sky: the kernel writes 1 and fetches nothing else
    float d = linear_depth(s);
    float ppw = px_per_world(d);
    float r = min(ao.radius_world, ao.radius_px_max / max(ppw, 1e-30));
    bool ortho = ao.half_extent_const.y > 0.0;
    if (!ortho && !(d > 1.0001 * r)) return WHOLE_IMAGE_TILES * 8u;
    float scale = ortho ? 1.0 : d / (d - r);
    float reach = r * ppw * scale + 2.0;
    return reach >= float(WHOLE_IMAGE_TILES * 8u) ? WHOLE_IMAGE_TILES * 8u : uint(ceil(reach));
}

void classify() {
    ivec2 tile = ivec2(gl_WorkGroupID.xy);
    ivec2 p = tile * 8 + ivec2(gl_LocalInvocationID.xy);
    if (gl_LocalInvocationIndex == 0u) {
        s_flags = 0u;
        s_reach_tiles = 0u;
    }
    barrier();
    if (inside(p, ao.size_px)) {
        if (ao.layer_count > 1 && !is_empty_depth(stored_depth(1, p))) atomicOr(s_flags, DEEPER_BIT);
        if (!is_empty_depth(stored_depth(0, p))) atomicOr(s_flags, COVERED_BIT);
        uint reach_px = pixel_reach_px(p);
        // Pixels of the tile span 0..7 from its corner: reach_px from any of them stays within
        // ceil(reach_px / 8) tiles of this one in every direction.
        if (reach_px > 0u) atomicMax(s_reach_tiles, (reach_px + 7u) / 8u);
    }
    barrier();
    if (gl_LocalInvocationIndex == 0u) {
        uint index = uint(tile.y * pc.tiles.x + tile.x);
        tile_lists.tile_words[index] = s_flags | (min(s_reach_tiles, WHOLE_IMAGE_TILES) << REACH_SHIFT);
    }
}

void build_lists() {
    ivec2 tile = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(tile, pc.tiles)) return;
    uint count = uint(pc.tiles.x * pc.tiles.y);
    uint word = tile_lists.tile_words[tile.y * pc.tiles.x + tile.x];
    if ((word & COVERED_BIT) == 0u) return;
    int reach = int(word >> REACH_SHIFT);
    ivec2 lo = max(tile - ivec2(reach), ivec2(0));
    ivec2 hi = min(tile + ivec2(reach), pc.tiles - 1);
    bool deeper = false;
    for (int y = lo.y; y <= hi.y && !deeper; ++y) {
        for (int x = lo.x; x <= hi.x; ++x) {
            if ((tile_lists.tile_words[y * pc.tiles.x + x] & DEEPER_BIT) != 0u) {
                deeper = true;
                break;
            }
        }
    }
    uint list = deeper ? 1u : 0u;
    uint slot = atomicAdd(dispatch.words[4u * list], 1u);
    tile_lists.tile_words[count * (1u + list) + slot] = uint(tile.x) | (uint(tile.y) << 16);
}

void main() {
    if (pc.stage == 0) {
        classify();
    } else {
        build_lists();
    }
}
