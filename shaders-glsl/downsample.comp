#version 460
// Dual resolution: every layer of the G-buffer to half resolution in one dispatch, keeping edges.
//
// Rule: of the (up to) four texels of a 2x2 block, pick the one whose layer-0 linear depth is the
// second smallest, and copy that texel's whole stack of layers (and its layer-0 normal). A real
// sample, never an average (which would invent a surface floating between a foreground and a
// background); for a block that straddles an edge it belongs to whichever side holds at least
// two texels nearest the camera, so thin foreground features survive while a single outlier
// does not decide. Taking every layer from the same texel keeps each half-resolution stack one
// real view ray's: the multi-layer rule pairs a front face with the exit behind it, and stacks
// mixed from different texels could pair an entry with another ray's exit. Empty texels sort
// last; a block is empty only if all four are.
//
// One dispatch for all layers: on lavapipe every dispatch has a fixed cost, which at benchmark
// sizes is comparable with the work of a half-resolution pass.
#include "common.glsl"
#include "gbuffer.glsl"
#include "limits.glsl"

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0) uniform sampler2D full_depth[MAX_LAYERS];
layout(set = 0, binding = 1) uniform sampler2D full_normal;
#if MAX_LAYERS != 8
#error "downsample names each of 8 layers (bindings, switches): extend them to MAX_LAYERS"
#endif
// One binding per layer: the recorder has no storage-image arrays. Slots at or past
// `out_layer_count` are bound to layer 0's image and never written through.
layout(set = 0, binding = 2, r32f) uniform writeonly image2D half_depth0;
layout(set = 0, binding = 3, r32f) uniform writeonly image2D half_depth1;
layout(set = 0, binding = 4, r32f) uniform writeonly image2D half_depth2;
layout(set = 0, binding = 5, r32f) uniform writeonly image2D half_depth3;
layout(set = 0, binding = 6, r32f) uniform writeonly image2D half_depth4;
layout(set = 0, binding = 7, r32f) uniform writeonly image2D half_depth5;
layout(set = 0, binding = 8, r32f) uniform writeonly image2D half_depth6;
layout(set = 0, binding = 9, r32f) uniform writeonly image2D half_depth7;
layout(set = 0, binding = 10, rg16f) uniform writeonly image2D half_normal;

layout(push_constant) uniform DownsampleParams {
    ivec2 full_size_px;
    ivec2 half_size_px;
    // 0 for a G-buffer without normals: the normal bindings are placeholders, left untouched.
    int has_normals;
    // Layers peeled this frame (1..MAX_LAYERS) ...
    int layer_count;
    // ... and half-resolution layers to write (>= layer_count); those past layer_count get
    // EMPTY, so a target made for more layers than this frame peeled holds no stale surface.
    int out_layer_count;
    int reserved;
} params;

// Constant indices only: dynamic indexing of image arrays is a feature lavapipe lacks.
float fetch_depth(int k, ivec2 q) {
    switch (k) {
    case 0: return texelFetch(full_depth[0], q, 0).x;
    case 1: return texelFetch(full_depth[1], q, 0).x;
    case 2: return texelFetch(full_depth[2], q, 0).x;
    case 3: return texelFetch(full_depth[3], q, 0).x;
    case 4: return texelFetch(full_depth[4], q, 0).x;
    case 5: return texelFetch(full_depth[5], q, 0).x;
    case 6: return texelFetch(full_depth[6], q, 0).x;
    default: return texelFetch(full_depth[7], q, 0).x;
    }
}

void store_depth(int k, ivec2 h, float s) {
    vec4 v = vec4(s);
    switch (k) {
    case 0: imageStore(half_depth0, h, v); break;
    case 1: imageStore(half_depth1, h, v); break;
    case 2: imageStore(half_depth2, h, v); break;
    case 3: imageStore(half_depth3, h, v); break;
    case 4: imageStore(half_depth4, h, v); break;
    case 5: imageStore(half_depth5, h, v); break;
    case 6: imageStore(half_depth6, h, v); break;
    default: imageStore(half_depth7, h, v); break;
    }
}

void main() {
    ivec2 h = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(h, params.half_size_px)) return;
    ivec2 base = 2 * h;
    ivec2 best[4];
    float key[4];
    float stored0[4];
    for (int i = 0; i < 4; ++i) {
        // Odd sizes: the last row/column of blocks clamps onto the image instead of reading
        // outside it, so no texel is lost and none invented.
        ivec2 q = min(base + ivec2(i & 1, i >> 1), params.full_size_px - 1);
        float s = texelFetch(full_depth[0], q, 0).x;
        best[i] = q;
        stored0[i] = s;
        key[i] = is_empty_depth(s) ? 1.0 / 0.0 : linear_depth(s);
    }
    // Bubble sort of the four keys, carrying positions and stored values.
    for (int pass = 0; pass < 3; ++pass) {
        for (int i = 0; i < 3 - pass; ++i) {
            if (key[i + 1] < key[i]) {
                float tk = key[i]; key[i] = key[i + 1]; key[i + 1] = tk;
                ivec2 tq = best[i]; best[i] = best[i + 1]; best[i + 1] = tq;
                float ts = stored0[i]; stored0[i] = stored0[i + 1]; stored0[i + 1] = ts;
            }
        }
    }
    // The second smallest, unless it is empty while the smallest is not.
    int chosen = isinf(key[1]) ? 0 : 1;
    ivec2 pick = best[chosen];
    store_depth(0, h, stored0[chosen]);
    int layers = min(params.layer_count, MAX_LAYERS);
    int out_layers = min(params.out_layer_count, MAX_LAYERS);
    for (int k = 1; k < out_layers; ++k) {
        store_depth(k, h, k < layers ? fetch_depth(k, pick) : 1.0 / 0.0);
    }
    if (params.has_normals != 0) imageStore(half_normal, h, vec4(texelFetch(full_normal, pick, 0).xy, 0.0, 0.0));
}
