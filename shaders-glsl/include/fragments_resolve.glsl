// The fragment layer generator's resolve (pass 4 of 4), shared by fragments_resolve.comp and
// fragments_resolve_depth_only.comp (FRAGMENTS_DEPTH_ONLY): every pixel's layers from its
// stored fragments by the peel's own rules, so that they are the peel's layers bit for bit.
//
// The peel draws every fragment once per layer, discards those not behind the previous layer
// by more than the gap (peel_fragment.glsl), and keeps the nearest survivor by a depth test
// against a cleared depth buffer. The resolve replays exactly that per pixel: for layer k it
// walks the pixel's fragments in the order they were rasterised, skips those the peel's discard
// would drop (the same f32 expression), and keeps a fragment when its window depth passes the
// same LESS (standard) or GREATER (reversed) test against the best so far, starting from the
// clear value. So two fragments at exactly the same window depth resolve as the depth test
// resolves them: the first rasterised wins. The walk stops at the first empty layer, as the
// peel does, and counts every layer up to max_layers, not only those it writes.
#ifndef LAYERED_AO_FRAGMENTS_RESOLVE_GLSL
#define LAYERED_AO_FRAGMENTS_RESOLVE_GLSL
#include "common.glsl"
#include "fragments.glsl"
#include "gbuffer.glsl"
#include "limits.glsl"

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0, std430) readonly buffer Counts {
    uint counts[];
};
layout(set = 0, binding = 1, std430) readonly buffer Offsets {
    uint offsets[];
};
layout(set = 0, binding = 2, std430) readonly buffer Rows {
    uint rows[];
};
layout(set = 0, binding = 3, std430) readonly buffer Cursors {
    uint cursors[];
};
layout(set = 0, binding = 4, std430) readonly buffer Store {
    uint words[];
};
layout(set = 0, binding = 5, std430) buffer Coverage {
    uint covered_px[];
} coverage;
layout(set = 0, binding = 6, std430) buffer Totals {
    uint totals[];
};
#if MAX_LAYERS != 8
#error "the resolve names each of 8 layers (bindings, switches): extend them to MAX_LAYERS"
#endif
// One binding per layer: the recorder has no storage-image arrays. Slots at or past
// `layer_count` are bound to layer 0's images and never written through.
layout(set = 0, binding = 7, r32f) uniform writeonly image2D layer_depth0;
layout(set = 0, binding = 8, r32f) uniform writeonly image2D layer_depth1;
layout(set = 0, binding = 9, r32f) uniform writeonly image2D layer_depth2;
layout(set = 0, binding = 10, r32f) uniform writeonly image2D layer_depth3;
layout(set = 0, binding = 11, r32f) uniform writeonly image2D layer_depth4;
layout(set = 0, binding = 12, r32f) uniform writeonly image2D layer_depth5;
layout(set = 0, binding = 13, r32f) uniform writeonly image2D layer_depth6;
layout(set = 0, binding = 14, r32f) uniform writeonly image2D layer_depth7;
#ifndef FRAGMENTS_DEPTH_ONLY
layout(set = 0, binding = 15, rg16f) uniform writeonly image2D layer_normal0;
layout(set = 0, binding = 16, rg16f) uniform writeonly image2D layer_normal1;
layout(set = 0, binding = 17, rg16f) uniform writeonly image2D layer_normal2;
layout(set = 0, binding = 18, rg16f) uniform writeonly image2D layer_normal3;
layout(set = 0, binding = 19, rg16f) uniform writeonly image2D layer_normal4;
layout(set = 0, binding = 20, rg16f) uniform writeonly image2D layer_normal5;
layout(set = 0, binding = 21, rg16f) uniform writeonly image2D layer_normal6;
layout(set = 0, binding = 22, rg16f) uniform writeonly image2D layer_normal7;
#endif

layout(push_constant) uniform FragmentResolveParams {
    ivec2 size_px;
    // Layers written (images bound), 1..MAX_LAYERS ...
    int layer_count;
    // ... and layers counted (>= layer_count), for the layer count of the next frames.
    int max_layers;
    // Fragments the store holds.
    uint capacity;
    // 1: reversed depth (GREATER test, cleared to 0), 0: standard (LESS, cleared to 1).
    int reversed;
    // The peel's gap rule (peel_params.glsl).
    float relative_epsilon;
    float min_separation_world;
} params;

// Pixels of the workgroup by the number of layers they have (0..MAX_LAYERS).
shared uint group_layers[MAX_LAYERS + 1];

void main() {
    uint t = gl_LocalInvocationIndex;
    if (t <= uint(MAX_LAYERS)) group_layers[t] = 0u;
    barrier();
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    bool here = inside(p, params.size_px);
    uint i = uint(p.y * params.size_px.x + p.x);
    uint n = here ? counts[i] : 0u;
    uint start = here ? offsets[i] + rows[p.y] : 0u;
    // Every fragment stored, and as many as counted; otherwise the pixel has no layers (and the
    // frame is reported as incomplete: never a wrong layer silently).
    bool complete = !here || (cursors[i] == n && n <= params.capacity && start <= params.capacity - n);
    if (!complete) {
        n = 0u;
        atomicAdd(totals[1], 1u);
    }
    bool reversed = params.reversed != 0;
    // lavapipe runs both sides of every branch and leaves a loop only when all its lanes are
    // done, so the walk selects instead of branching, and the layers are collected here and
    // stored once each, through constant bindings.
    float depth_out[MAX_LAYERS];
    vec2 normal_out[MAX_LAYERS];
    for (int k = 0; k < MAX_LAYERS; ++k) {
        depth_out[k] = 1.0 / 0.0;
        normal_out[k] = vec2(0.0);
    }
    // The view depth a fragment must exceed to belong to layer k (the peel's `prev + gap`).
    float threshold = 0.0;
    int layers = 0;
    for (int k = 0; k < params.max_layers; ++k) {
        float best_z = reversed ? 0.0 : 1.0;
        uint best = 0xffffffffu;
        for (uint f = 0u; f < n; ++f) {
            uint at = (start + f) * FRAGMENT_WORDS;
            float z = uintBitsToFloat(words[at] & ~FRAGMENT_BACK_FACING);
            // The peel's discard, `!(d > prev + gap)`, NaN dropped; none for layer 0.
            bool behind = k == 0 || uintBitsToFloat(words[at + 1u]) > threshold;
            bool nearer = reversed ? z > best_z : z < best_z;
            bool take = behind && nearer;
            best_z = take ? z : best_z;
            best = take ? f : best;
        }
        if (best == 0xffffffffu) break;
        uint at = (start + best) * FRAGMENT_WORDS;
        float d = uintBitsToFloat(words[at + 1u]);
        float stored = (words[at] & FRAGMENT_BACK_FACING) == 0u ? d : -d;
        depth_out[k] = stored;
#ifndef FRAGMENTS_DEPTH_ONLY
        normal_out[k] = uintBitsToFloat(uvec2(words[at + 2u], words[at + 3u]));
#endif
        layers = k + 1;
        float prev = linear_depth(stored);
        float gap = max(params.relative_epsilon * prev, params.min_separation_world);
        threshold = prev + gap;
    }
    if (here) {
        atomicAdd(group_layers[layers], 1u);
        // Constant indices only: dynamic indexing of image arrays is a feature lavapipe lacks.
        // Layers past layer_count are bound to layer 0 and not written.
        int c = params.layer_count;
        if (c > 0) imageStore(layer_depth0, p, vec4(depth_out[0]));
        if (c > 1) imageStore(layer_depth1, p, vec4(depth_out[1]));
        if (c > 2) imageStore(layer_depth2, p, vec4(depth_out[2]));
        if (c > 3) imageStore(layer_depth3, p, vec4(depth_out[3]));
        if (c > 4) imageStore(layer_depth4, p, vec4(depth_out[4]));
        if (c > 5) imageStore(layer_depth5, p, vec4(depth_out[5]));
        if (c > 6) imageStore(layer_depth6, p, vec4(depth_out[6]));
        if (c > 7) imageStore(layer_depth7, p, vec4(depth_out[7]));
#ifndef FRAGMENTS_DEPTH_ONLY
        if (c > 0) imageStore(layer_normal0, p, vec4(normal_out[0], 0.0, 0.0));
        if (c > 1) imageStore(layer_normal1, p, vec4(normal_out[1], 0.0, 0.0));
        if (c > 2) imageStore(layer_normal2, p, vec4(normal_out[2], 0.0, 0.0));
        if (c > 3) imageStore(layer_normal3, p, vec4(normal_out[3], 0.0, 0.0));
        if (c > 4) imageStore(layer_normal4, p, vec4(normal_out[4], 0.0, 0.0));
        if (c > 5) imageStore(layer_normal5, p, vec4(normal_out[5], 0.0, 0.0));
        if (c > 6) imageStore(layer_normal6, p, vec4(normal_out[6], 0.0, 0.0));
        if (c > 7) imageStore(layer_normal7, p, vec4(normal_out[7], 0.0, 0.0));
#endif
    }
    barrier();
    // Layer k covers the pixels with more than k layers: one global atomic per workgroup and
    // layer instead of one per texel.
    if (t < uint(params.max_layers)) {
        uint covered = 0u;
        for (int j = int(t) + 1; j <= MAX_LAYERS; ++j) covered += group_layers[j];
        if (covered > 0u) atomicAdd(coverage.covered_px[t], covered);
    }
}

#endif
