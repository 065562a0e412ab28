#version 460
// Dual resolution: one layer of the G-buffer to half resolution, keeping edges.
//
// Rule: of the (up to) four texels of a 2x2 block, keep the one whose linear depth is the
// second smallest: a real sample (never an average, which would invent a surface floating
// between a foreground and a background), and for a block that straddles an edge it belongs to
// whichever side holds at least two texels nearest the camera, so thin foreground features
// survive while a single outlier does not decide. Empty texels sort last; a block is empty only
// if all four are. The normal and facing travel with the chosen depth.
#include "common.glsl"
#include "gbuffer.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

layout(set = 0, binding = 0) uniform sampler2D full_depth;
layout(set = 0, binding = 1) uniform sampler2D full_normal;
layout(set = 0, binding = 2, r32f) uniform writeonly image2D half_depth;
layout(set = 0, binding = 3, rg16f) uniform writeonly image2D half_normal;

layout(push_constant) uniform DownsampleParams {
    ivec2 full_size_px;
    ivec2 half_size_px;
    // 0 for a G-buffer without normals: the normal bindings are placeholders, left untouched.
    int has_normals;
    int reserved;
} params;

void main() {
    ivec2 h = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(h, params.half_size_px)) return;
    ivec2 base = 2 * h;
    ivec2 best[4];
    float key[4];
    for (int i = 0; i < 4; ++i) {
        // Odd sizes: the last row/column of blocks clamps onto the image instead of reading
        // outside it, so no texel is lost and none invented.
        ivec2 q = min(base + ivec2(i & 1, i >> 1), params.full_size_px - 1);
        float s = texelFetch(full_depth, q, 0).x;
        best[i] = q;
        key[i] = is_empty_depth(s) ? 1.0 / 0.0 : linear_depth(s);
    }
    // Sort the four keys (a 5-comparator network) carrying their positions.
    for (int pass = 0; pass < 3; ++pass) {
        for (int i = 0; i < 3 - pass; ++i) {
            if (key[i + 1] < key[i]) {
                float tk = key[i]; key[i] = key[i + 1]; key[i + 1] = tk;
                ivec2 tq = best[i]; best[i] = best[i + 1]; best[i + 1] = tq;
            }
        }
    }
    // The second smallest, unless it is empty while the smallest is not.
    ivec2 pick = isinf(key[1]) ? best[0] : best[1];
    imageStore(half_depth, h, vec4(texelFetch(full_depth, pick, 0).x));
    if (params.has_normals != 0) imageStore(half_normal, h, vec4(texelFetch(full_normal, pick, 0).xy, 0.0, 0.0));
}
