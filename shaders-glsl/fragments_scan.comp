#version 460
// Fragment layer generator, pass 2 of 4: the exclusive prefix sum of the per-pixel fragment
// counts, which gives every pixel its range of the store (include/fragments.glsl). Two
// dispatches of this shader:
// - phase 0, one workgroup per block of FRAGMENT_SCAN_BLOCK_PX pixels: each block's own
//   exclusive prefix sum into `offsets`, its total into `blocks`;
// - phase 1, one workgroup: the exclusive prefix sum of the block totals in place, and the
//   frame's fragment count into `totals` (saturated at 2^32 - 1), which the host reads back to
//   size the next frames' store.
#include "fragments.glsl"

#define SCAN_THREADS 256u
#define PER_THREAD (uint(FRAGMENT_SCAN_BLOCK_PX) / SCAN_THREADS)

layout(local_size_x = 256) in;

layout(set = 0, binding = 0, std430) readonly buffer Counts {
    uint counts[];
};
layout(set = 0, binding = 1, std430) writeonly buffer Offsets {
    uint offsets[];
};
layout(set = 0, binding = 2, std430) buffer Blocks {
    uint blocks[];
};
layout(set = 0, binding = 3, std430) buffer Totals {
    // [0] fragments of the frame, [1] incomplete pixels (written by the resolve).
    uint totals[];
};

layout(push_constant) uniform FragmentScanParams {
    uint pixel_count;
    uint block_count;
    // Workgroups per row of the phase-0 grid (the grid is 2D past 65535 blocks).
    uint groups_x;
    uint phase;
} params;

shared uint partial[SCAN_THREADS];

// Saturating: a total past 2^32 - 1 fragments is over any budget, and must not wrap to a small
// one.
uint add_sat(uint a, uint b) {
    uint s = a + b;
    return s < a ? 0xffffffffu : s;
}

// The exclusive prefix sum of `value` over the workgroup, and the workgroup's total.
uint workgroup_exclusive(uint value, out uint total) {
    uint t = gl_LocalInvocationIndex;
    partial[t] = value;
    barrier();
    for (uint step = 1u; step < SCAN_THREADS; step <<= 1) {
        uint add = t >= step ? partial[t - step] : 0u;
        barrier();
        partial[t] = add_sat(partial[t], add);
        barrier();
    }
    total = partial[SCAN_THREADS - 1u];
    uint inclusive = partial[t];
    barrier();
    return inclusive - value;
}

void main() {
    uint t = gl_LocalInvocationIndex;
    if (params.phase == 0u) {
        uint block = gl_WorkGroupID.y * params.groups_x + gl_WorkGroupID.x;
        if (block >= params.block_count) return;
        uint base = block * uint(FRAGMENT_SCAN_BLOCK_PX) + t * PER_THREAD;
        uint c[PER_THREAD];
        uint sum = 0u;
        for (uint k = 0u; k < PER_THREAD; ++k) {
            uint i = base + k;
            c[k] = i < params.pixel_count ? counts[i] : 0u;
            sum = add_sat(sum, c[k]);
        }
        uint total;
        uint at = workgroup_exclusive(sum, total);
        for (uint k = 0u; k < PER_THREAD; ++k) {
            uint i = base + k;
            if (i < params.pixel_count) offsets[i] = at;
            at = add_sat(at, c[k]);
        }
        if (t == 0u) blocks[block] = total;
        return;
    }
    // Phase 1: one workgroup walks the block totals in chunks, carrying the running sum.
    uint carry = 0u;
    for (uint chunk = 0u; chunk < params.block_count; chunk += uint(FRAGMENT_SCAN_BLOCK_PX)) {
        uint base = chunk + t * PER_THREAD;
        uint c[PER_THREAD];
        uint sum = 0u;
        for (uint k = 0u; k < PER_THREAD; ++k) {
            uint b = base + k;
            c[k] = b < params.block_count ? blocks[b] : 0u;
            sum = add_sat(sum, c[k]);
        }
        uint total;
        uint at = add_sat(carry, workgroup_exclusive(sum, total));
        for (uint k = 0u; k < PER_THREAD; ++k) {
            uint b = base + k;
            if (b < params.block_count) blocks[b] = at;
            at = add_sat(at, c[k]);
        }
        carry = add_sat(carry, total);
    }
    if (t == 0u) totals[0] = carry;
}
