#version 460
// Fragment layer generator, pass 2 of 4: the exclusive prefix sum of the per-pixel fragment
// counts, which gives every pixel its range of the store (include/fragments.glsl), in two
// dispatches of this shader:
// - phase 0, one invocation per G-buffer row: the row's own prefix sum into `offsets`, its
//   total into `rows`;
// - phase 1, one invocation: the prefix sum of the row totals in place, and the frame's
//   fragment count into `totals` (saturated at 2^32 - 1), which the host reads back to size the
//   next frames' store.
// Serial loops, no workgroup barriers: on lavapipe every barrier switches each subgroup's
// coroutine, and a barrier-based block scan measured slower than the whole peel of a layer.
#include "fragments.glsl"

layout(local_size_x = 64) in;

layout(set = 0, binding = 0, std430) readonly buffer Counts {
    uint counts[];
};
layout(set = 0, binding = 1, std430) writeonly buffer Offsets {
    uint offsets[];
};
layout(set = 0, binding = 2, std430) buffer Rows {
    uint rows[];
};
layout(set = 0, binding = 3, std430) buffer Totals {
    // [0] fragments of the frame, [1] incomplete pixels (written by the resolve).
    uint totals[];
};

layout(push_constant) uniform FragmentScanParams {
    ivec2 size_px;
    uint phase;
} params;

// Saturating: a total past 2^32 - 1 fragments is over any budget, and must not wrap to a small
// one.
uint add_sat(uint a, uint b) {
    uint s = a + b;
    return s < a ? 0xffffffffu : s;
}

void main() {
    uint width = uint(params.size_px.x);
    uint height = uint(params.size_px.y);
    uint y = gl_GlobalInvocationID.x;
    if (params.phase == 0u) {
        if (y >= height) return;
        uint sum = 0u;
        for (uint i = y * width, end = i + width; i < end; ++i) {
            offsets[i] = sum;
            sum = add_sat(sum, counts[i]);
        }
        rows[y] = sum;
        return;
    }
    if (y != 0u) return;
    uint sum = 0u;
    for (uint r = 0u; r < height; ++r) {
        uint row = rows[r];
        rows[r] = sum;
        sum = add_sat(sum, row);
    }
    totals[0] = sum;
}
