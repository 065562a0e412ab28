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

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0, std430) readonly buffer Counts {
    uint counts[];
};
layout(set = 0, binding = 1, std430) readonly buffer Offsets {
    uint offsets[];
};
layout(set = 0, binding = 2, std430) readonly buffer Blocks {
    uint blocks[];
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

shared uint group_covered[MAX_LAYERS];

// Constant indices only: dynamic indexing of image arrays is a feature lavapipe lacks.
void store_layer(int k, ivec2 p, float depth, vec2 normal) {
    vec4 d = vec4(depth);
    switch (k) {
    case 0: imageStore(layer_depth0, p, d); break;
    case 1: imageStore(layer_depth1, p, d); break;
    case 2: imageStore(layer_depth2, p, d); break;
    case 3: imageStore(layer_depth3, p, d); break;
    case 4: imageStore(layer_depth4, p, d); break;
    case 5: imageStore(layer_depth5, p, d); break;
    case 6: imageStore(layer_depth6, p, d); break;
    default: imageStore(layer_depth7, p, d); break;
    }
#ifndef FRAGMENTS_DEPTH_ONLY
    vec4 n = vec4(normal, 0.0, 0.0);
    switch (k) {
    case 0: imageStore(layer_normal0, p, n); break;
    case 1: imageStore(layer_normal1, p, n); break;
    case 2: imageStore(layer_normal2, p, n); break;
    case 3: imageStore(layer_normal3, p, n); break;
    case 4: imageStore(layer_normal4, p, n); break;
    case 5: imageStore(layer_normal5, p, n); break;
    case 6: imageStore(layer_normal6, p, n); break;
    default: imageStore(layer_normal7, p, n); break;
    }
#endif
}

void main() {
    uint t = gl_LocalInvocationIndex;
    if (t < uint(MAX_LAYERS)) group_covered[t] = 0u;
    barrier();
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (inside(p, params.size_px)) {
        uint i = uint(p.y * params.size_px.x + p.x);
        uint n = counts[i];
        uint start = offsets[i] + blocks[scan_block(i)];
        // Every fragment stored, and as many as counted; otherwise the pixel has no layers
        // (and the frame is reported as incomplete: never a wrong layer silently).
        bool complete = cursors[i] == n && n <= params.capacity && start <= params.capacity - n;
        if (!complete) {
            n = 0u;
            atomicAdd(totals[1], 1u);
        }
        bool reversed = params.reversed != 0;
        // Layer k - 1's stored linear depth, and the view depth a fragment must exceed.
        float threshold = 0.0;
        int k = 0;
        for (; k < params.max_layers; ++k) {
            float best_z = reversed ? 0.0 : 1.0;
            int best = -1;
            for (uint f = 0u; f < n; ++f) {
                uint at = (start + f) * FRAGMENT_WORDS;
                if (k > 0) {
                    // The peel's discard: `!(d > prev + gap)`, NaN dropped.
                    if (!(uintBitsToFloat(words[at + 1u]) > threshold)) continue;
                }
                float z = uintBitsToFloat(words[at] & ~FRAGMENT_BACK_FACING);
                if (reversed ? z > best_z : z < best_z) {
                    best_z = z;
                    best = int(f);
                }
            }
            if (best < 0) break;
            uint at = (start + uint(best)) * FRAGMENT_WORDS;
            float d = uintBitsToFloat(words[at + 1u]);
            float stored = (words[at] & FRAGMENT_BACK_FACING) == 0u ? d : -d;
#ifdef FRAGMENTS_DEPTH_ONLY
            vec2 normal = vec2(0.0);
#else
            vec2 normal = uintBitsToFloat(uvec2(words[at + 2u], words[at + 3u]));
#endif
            if (k < params.layer_count) store_layer(k, p, stored, normal);
            atomicAdd(group_covered[k], 1u);
            float prev = linear_depth(stored);
            float gap = max(params.relative_epsilon * prev, params.min_separation_world);
            threshold = prev + gap;
        }
        // Empty texels as the peel clears them.
        for (; k < params.layer_count; ++k) store_layer(k, p, 1.0 / 0.0, vec2(0.0));
    }
    barrier();
    // One global atomic per workgroup and layer instead of one per texel.
    if (t < uint(params.max_layers) && group_covered[t] > 0u) atomicAdd(coverage.covered_px[t], group_covered[t]);
}

#endif
