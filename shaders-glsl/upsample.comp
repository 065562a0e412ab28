#version 460
// Dual resolution: joint bilateral upsampling of the half-resolution AO, guided by the
// full-resolution layer-0 depth and normal, combined with the full-resolution small-radius AO.
//
// Each full-resolution pixel blends the 2x2 nearest half-resolution texels with bilinear
// weights times a depth weight (relative view-depth difference, falling to ~0 beyond a few
// percent) times a normal weight (cosine to a power), so values never bleed across a depth edge.
// When every weight vanishes (a pixel whose surface no half-res texel kept) the texel of the
// closest depth is used. The combination with the small-radius term is the minimum by default
// (src/dual.rs `Combine` has the measurement that chose it); the product is selectable.
#include "common.glsl"
#include "gbuffer.glsl"
#include "limits.glsl"

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0) uniform sampler2D full_depth;
layout(set = 0, binding = 1) uniform sampler2D full_normal;
layout(set = 0, binding = 2) uniform sampler2D half_depth;
layout(set = 0, binding = 3) uniform sampler2D half_normal;
layout(set = 0, binding = 4) uniform sampler2D half_ao;
layout(set = 0, binding = 5) uniform sampler2D full_small_ao;
layout(set = 0, binding = 6, r32f) uniform writeonly image2D out_ao;

layout(push_constant) uniform UpsampleParams {
    ivec2 full_size_px;
    ivec2 half_size_px;
    // Relative depth difference at which the depth weight has fallen to exp(-1).
    float depth_tolerance;
    // Exponent of the normal weight max(0, dot(n_full, n_half))^normal_power.
    float normal_power;
    // 1: minimum (the default), 0: product.
    int combine_min;
    // 0 for a G-buffer without normals (Crytek SSAO): depth guidance only.
    int has_normals;
    // The image's place in the full- and half-resolution G-buffers (a guard band around it):
    // texel = pixel + origin. The AO images are the image's size.
    ivec2 full_origin_px;
    ivec2 half_origin_px;
} params;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(p, params.full_size_px)) return;
    float s = texelFetch(full_depth, p + params.full_origin_px, 0).x;
    if (is_empty_depth(s)) {
        imageStore(out_ao, p, vec4(1.0));
        return;
    }
    float d = linear_depth(s);
    vec3 n = params.has_normals != 0 ? oct_decode(texelFetch(full_normal, p + params.full_origin_px, 0).xy) : vec3(0.0, 0.0, 1.0);
    // Position of this pixel's centre in half-resolution texel units.
    vec2 hp = (vec2(p) + 0.5) * 0.5 - 0.5;
    ivec2 h0 = ivec2(floor(hp));
    vec2 f = hp - vec2(h0);
    float sum_w = 0.0;
    float sum_ao = 0.0;
    float best_diff = 1.0 / 0.0;
    float best_ao = 1.0;
    for (int i = 0; i < 4; ++i) {
        ivec2 o = ivec2(i & 1, i >> 1);
        ivec2 h = clamp(h0 + o, ivec2(0), params.half_size_px - 1);
        float hs = texelFetch(half_depth, h + params.half_origin_px, 0).x;
        if (is_empty_depth(hs)) continue;
        float rel = abs(linear_depth(hs) - d) / d;
        float value = texelFetch(half_ao, h, 0).x;
        if (rel < best_diff) {
            best_diff = rel;
            best_ao = value;
        }
        vec3 hn = params.has_normals != 0 ? oct_decode(texelFetch(half_normal, h + params.half_origin_px, 0).xy) : n;
        float bilinear = (o.x == 1 ? f.x : 1.0 - f.x) * (o.y == 1 ? f.y : 1.0 - f.y);
        float wd = exp(-rel / max(params.depth_tolerance, 1e-6));
        float wn = pow(max(dot(n, hn), 0.0), params.normal_power);
        float w = max(bilinear, 1e-3) * wd * wn;
        sum_w += w;
        sum_ao += w * value;
    }
    float large = sum_w > 1e-4 ? sum_ao / sum_w : best_ao;
    float small = texelFetch(full_small_ao, p, 0).x;
    float k = params.combine_min != 0 ? min(large, small) : large * small;
    k = (isnan(k) || isinf(k)) ? 1.0 : clamp(k, 0.0, 1.0);
    imageStore(out_ao, p, vec4(k));
}
