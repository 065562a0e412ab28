// The fragment layer generator's resolve (pass 4 of 4), shared by fragments_resolve.comp and
// fragments_resolve_depth_only.comp (FRAGMENTS_DEPTH_ONLY): every pixel's layers from its
// stored fragments by the peel's own rules, so that they are the peel's layers bit for bit.
//
// The peel draws every fragment once per layer, discards those not behind the previous layer
// by more than the gap (peel_fragment.glsl), and keeps the nearest survivor by a depth test
// against a cleared depth buffer. The resolve replays exactly that per pixel: for layer k it
// walks the pixel's fragments in the order they were stored, skips those the peel's discard
// would drop (the same f32 expression), and keeps a fragment when its window depth passes the
// same LESS (standard) or GREATER (reversed) test against the best so far, starting from the
// clear value. So two fragments at exactly the same window depth resolve as the depth test
// resolves them: the first rasterised wins. The walk stops at the first empty layer, as the
// peel does, and counts every layer up to max_layers, not only those it writes.
//
// A pixel with at most RESOLVE_REGISTER_FRAGMENTS fragments reads them from the store once,
// into named registers, and its K walks run over those; a pixel with more walks the store once
// per layer. Reversed depth is compared as the negated window depth (exact), so nearer is always
// less. Everything per fragment and per layer is a named variable with constant indices: on
// lavapipe a private array indexed by a loop counter is kept in memory, and resolving from one
// (K walks over it, or one stable insertion sort and a single pass) was slower than walking the
// store.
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
#error "the resolve names each of 8 layers (bindings, SLOTS): extend them to MAX_LAYERS"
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

// Fragments a pixel keeps in registers; a pixel with more walks the store once per layer.
// SLOTS names eight constants: the register slots and the layers (MAX_LAYERS, checked above).
#define RESOLVE_REGISTER_FRAGMENTS 8u
#define SLOTS(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7)

// Slot c: the window depth as a key (negated when reversed, so that nearer is always less),
// the view depth, and word 0 (facing in the sign bit). An empty slot holds the clear value,
// which no depth test passes.
#define DECLARE_SLOT(c) float key##c = clear_key; float d##c = 0.0; uint w##c = 0u;
#define LOAD_SLOT(c)                      \
    key##c = f == uint(c) ? key : key##c; \
    d##c = f == uint(c) ? d : d##c;       \
    w##c = f == uint(c) ? w : w##c;
// The peel's discard (`!(d > prev + gap)`, NaN dropped; none for layer 0), then its depth
// test against the best so far: strictly nearer, so the first stored wins a tie.
#define SELECT_SLOT(c)                                                  \
    {                                                                   \
        bool take = (k == 0 || d##c > threshold) && key##c < best_key; \
        best_key = take ? key##c : best_key;                            \
        best_d = take ? d##c : best_d;                                  \
        best_w = take ? w##c : best_w;                                  \
        best = take ? uint(c) : best;                                   \
    }
#define KEEP_LAYER(c)                      \
    depth##c = k == c ? stored : depth##c; \
    normal##c = k == c ? normal : normal##c;
#ifdef FRAGMENTS_DEPTH_ONLY
#define STORE_NORMAL(c)
#else
#define STORE_NORMAL(c) imageStore(layer_normal##c, p, vec4(normal##c, 0.0, 0.0));
#endif
#define STORE_LAYER(c)                                 \
    if (params.layer_count > c) {                      \
        imageStore(layer_depth##c, p, vec4(depth##c)); \
        STORE_NORMAL(c)                                \
    }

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
    float clear_key = reversed ? -0.0 : 1.0;
    // lavapipe runs both sides of every branch, leaves a loop only when all its lanes are done,
    // and indexes a private array through memory: so the walk selects instead of branching,
    // and every per-fragment and per-layer value lives in a named register (constant indices).
    uint in_registers = n <= RESOLVE_REGISTER_FRAGMENTS ? n : 0u;
    uint in_store = n <= RESOLVE_REGISTER_FRAGMENTS ? 0u : n;
    SLOTS(DECLARE_SLOT)
    for (uint f = 0u; f < in_registers; ++f) {
        uint at = (start + f) * FRAGMENT_WORDS;
        uint w = words[at];
        float z = uintBitsToFloat(w & ~FRAGMENT_BACK_FACING);
        float key = reversed ? -z : z;
        float d = uintBitsToFloat(words[at + 1u]);
        SLOTS(LOAD_SLOT)
    }
    float depth0 = 1.0 / 0.0, depth1 = depth0, depth2 = depth0, depth3 = depth0;
    float depth4 = depth0, depth5 = depth0, depth6 = depth0, depth7 = depth0;
    vec2 normal0 = vec2(0.0), normal1 = normal0, normal2 = normal0, normal3 = normal0;
    vec2 normal4 = normal0, normal5 = normal0, normal6 = normal0, normal7 = normal0;
    // The view depth a fragment must exceed to belong to layer k (the peel's `prev + gap`).
    float threshold = 0.0;
    int layers = 0;
    for (int k = 0; k < params.max_layers; ++k) {
        float best_key = clear_key;
        float best_d = 0.0;
        uint best_w = 0u;
        uint best = 0xffffffffu;
        SLOTS(SELECT_SLOT)
        for (uint f = 0u; f < in_store; ++f) {
            uint at = (start + f) * FRAGMENT_WORDS;
            uint w = words[at];
            float z = uintBitsToFloat(w & ~FRAGMENT_BACK_FACING);
            float key = reversed ? -z : z;
            float d = uintBitsToFloat(words[at + 1u]);
            bool take = (k == 0 || d > threshold) && key < best_key;
            best_key = take ? key : best_key;
            best_d = take ? d : best_d;
            best_w = take ? w : best_w;
            best = take ? f : best;
        }
        if (best == 0xffffffffu) break;
        float stored = (best_w & FRAGMENT_BACK_FACING) == 0u ? best_d : -best_d;
#ifdef FRAGMENTS_DEPTH_ONLY
        vec2 normal = vec2(0.0);
#else
        uint at = (start + best) * FRAGMENT_WORDS;
        vec2 normal = uintBitsToFloat(uvec2(words[at + 2u], words[at + 3u]));
#endif
        SLOTS(KEEP_LAYER)
        layers = k + 1;
        float prev = linear_depth(stored);
        float gap = max(params.relative_epsilon * prev, params.min_separation_world);
        threshold = prev + gap;
    }
    if (here) {
        atomicAdd(group_layers[layers], 1u);
        // Constant bindings only: dynamic indexing of image arrays is a feature lavapipe lacks.
        // Layers past layer_count are bound to layer 0 and not written.
        SLOTS(STORE_LAYER)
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
