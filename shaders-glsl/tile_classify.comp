#version 460
// Tile classification for the AO kernels' tile lists (src/ao/tile_classify.rs, include/tiles.glsl).
//
// Stage 0 (one invocation per 8x8 tile): whether any pixel of the tile has a surface, whether
// any has a second layer, and the tile's reach: the farthest (in pixels, per axis) any kernel
// may fetch from one of its pixels; a sky-only tile's AO is written here (1, as the kernels
// write for sky). Stage 1 (one invocation per tile): a sky-only tile goes to no list; a tile goes to the
// multi-layer list when a tile within its reach has a second layer, else to the single-layer
// list, and the list's indirect dispatch count grows by one. Layers are packed front to back (an empty layer 1 means every
// deeper layer is empty too), so layer 1 alone decides. With a guard band, a tile whose reach
// leaves the frame goes to the multi-layer list: the band's texels belong to no tile.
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

// Reach in pixels of a receiver at view depth d. It never grows with d (perspective: r * ppw *
// d / (d - r) is R k / (d - R) while the radius clamp is off and constant while it is on;
// orthographic: constant), so a tile's reach is that of its nearest receiver. A receiver that
// takes the full radius where it spans fewer than full_radius_below_px pixels reaches at most
// that far, so the reach is at least that (plus the margin).
uint reach_px_at(float d) {
    float ppw = px_per_world(d);
    float r = min(receiver_radius_world(ppw), ao.radius_px_max / max(ppw, 1e-30));
    bool ortho = ao.half_extent_const.y > 0.0;
    if (!ortho && !(d > 1.0001 * r)) return WHOLE_IMAGE_TILES * TILE_PX_U;
    float scale = ortho ? 1.0 : d / (d - r);
    float reach = max(r * ppw * scale, ao.full_radius_below_px) + 2.0;
    return reach >= float(WHOLE_IMAGE_TILES * TILE_PX_U) ? WHOLE_IMAGE_TILES * TILE_PX_U
                                                         : uint(ceil(reach));
}

// One invocation per tile walking its 64 pixels: on lavapipe a pass costs mostly per
// invocation, and this one does a few fetches per pixel, so 64 times fewer invocations than one
// per pixel make it a small fraction of the kernel it serves.
void classify() {
    ivec2 tile = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(tile, pc.tiles)) return;
    uint flags = 0u;
    float nearest = 1.0 / 0.0;
    for (int y = 0; y < TILE_PX; ++y) {
        for (int x = 0; x < TILE_PX; ++x) {
            ivec2 p = tile * TILE_PX + ivec2(x, y);
            float s = stored_depth(0, p);  // EMPTY outside the image
            if (is_empty_depth(s)) continue;  // sky: the kernel writes 1 and fetches nothing else
            flags |= COVERED_BIT;
            nearest = min(nearest, linear_depth(s));
            // Layer 1 can only exist where layer 0 does; one hit decides the tile.
            if (ao.layer_count > 1 && (flags & DEEPER_BIT) == 0u && !is_empty_depth(stored_depth(1, p))) {
                flags |= DEEPER_BIT;
            }
        }
    }
    // Pixels of the tile span 0..TILE_PX-1 from its corner: reach_px from any of them stays
    // within ceil(reach_px / TILE_PX) tiles of this one in every direction.
    uint reach_tiles =
        (flags & COVERED_BIT) != 0u ? (reach_px_at(nearest) + (TILE_PX_U - 1u)) / TILE_PX_U : 0u;
    // A sky-only tile is in no list: its AO is written here, the 1 the kernels write for sky.
    if ((flags & COVERED_BIT) == 0u) {
        for (int y = 0; y < TILE_PX; ++y) {
            for (int x = 0; x < TILE_PX; ++x) {
                ivec2 p = tile * TILE_PX + ivec2(x, y);
                if (inside(p, ao.size_px)) imageStore(out_ao, p, vec4(1.0));
            }
        }
    }
    uint index = uint(tile.y * pc.tiles.x + tile.x);
    tile_lists.tile_words[index] = flags | (min(reach_tiles, WHOLE_IMAGE_TILES) << REACH_SHIFT);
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
    // A reach past the frame's edge meets the guard band, whose layers no tile classified:
    // such a tile may need deeper layers, so it takes the multi-layer list.
    bool guard_band = any(greaterThan(ao.gbuffer_origin_px, ivec2(0)));
    bool leaves_frame = any(lessThan(tile - ivec2(reach), ivec2(0))) || any(greaterThan(tile + ivec2(reach), pc.tiles - 1));
    bool deeper = guard_band && leaves_frame;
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
