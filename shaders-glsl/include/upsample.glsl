// Dual resolution: joint bilateral upsampling of the half-resolution AO, guided by the
// full-resolution layer-0 depth and normal, combined with the full-resolution small-radius AO.
//
// Each full-resolution pixel blends the 2x2 nearest half-resolution texels with bilinear
// weights times a depth weight (relative view-depth difference, falling to ~0 beyond a few
// percent) times a normal weight (cosine to a power), so values never bleed across a depth edge.
// When every weight vanishes (a pixel whose surface no half-res texel kept) the texel of the
// closest depth is used. The combination with the small-radius term is the minimum by default
// (src/dual.rs `Combine` has the measurement that chose it); the product is selectable.
//
// With UPSAMPLE_DIRECTIONAL (upsample_directional.comp) the same weights also upsample the
// large-radius term's bent normals and SSDO irradiances (E_sky, E_bounce), which are joined
// with the small-radius term's by src/dual.rs `DirectionalCombine`; the radiance is
// rho / pi (E_sky + E_bounce) with the full-resolution albedo, and layer 0's direct light is
// written beside it.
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
#ifdef UPSAMPLE_DIRECTIONAL
// The terms' bent normals (xyz unit, w the strength |Integral v w cos dw| / pi) and irradiances.
layout(set = 0, binding = 7) uniform sampler2D half_bent;
layout(set = 0, binding = 8) uniform sampler2D small_bent;
layout(set = 0, binding = 9) uniform sampler2D half_sky;
layout(set = 0, binding = 10) uniform sampler2D half_bounce;
layout(set = 0, binding = 11) uniform sampler2D small_sky;
layout(set = 0, binding = 12) uniform sampler2D small_bounce;
// Layer 0's albedo (G-buffer texels) and an engine's direct light of layer 0 (pixels).
layout(set = 0, binding = 13) uniform sampler2D full_albedo;
layout(set = 0, binding = 14) uniform sampler2D layer0_direct;
layout(set = 0, binding = 15, rgba16f) uniform writeonly image2D out_bent;
layout(set = 0, binding = 16, rgba16f) uniform writeonly image2D out_ssdo;
layout(set = 0, binding = 17, rgba16f) uniform writeonly image2D out_direct;
#endif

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
#ifdef UPSAMPLE_DIRECTIONAL
    // x: 1 to write bent normals; y: 1 to write SSDO and direct light; z: 1 when layer 0's
    // direct light is an engine image; w: the rule (0 large term, 1 darker term, 2 blend).
    ivec4 directional_flags;
    // The projection (ao_common.glsl's half_extent_per_depth and half_extent_const), to turn
    // the stored normal towards the camera.
    vec4 half_extent;
    // The unit direction towards the sun in view space, and E_sun.
    vec4 sun_view;
    vec4 sun_irradiance;
#endif
} params;

#ifdef UPSAMPLE_DIRECTIONAL
#define PI 3.14159265358979

void store_directional_sky(ivec2 p) {
    if (params.directional_flags.x != 0) imageStore(out_bent, p, vec4(0.0));
    if (params.directional_flags.y != 0) {
        imageStore(out_ssdo, p, vec4(0.0));
        imageStore(out_direct, p, vec4(0.0));
    }
}

vec3 finite_or_zero(vec3 v) {
    return any(isnan(v)) || any(isinf(v)) ? vec3(0.0) : max(v, vec3(0.0));
}
#endif

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(p, params.full_size_px)) return;
    float s = texelFetch(full_depth, p + params.full_origin_px, 0).x;
    if (is_empty_depth(s)) {
        imageStore(out_ao, p, vec4(1.0));
#ifdef UPSAMPLE_DIRECTIONAL
        store_directional_sky(p);
#endif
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
#ifdef UPSAMPLE_DIRECTIONAL
    vec4 sum_bent = vec4(0.0);
    vec3 sum_sky = vec3(0.0);
    vec3 sum_bounce = vec3(0.0);
    ivec2 best_h = clamp(h0, ivec2(0), params.half_size_px - 1);
#endif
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
#ifdef UPSAMPLE_DIRECTIONAL
            best_h = h;
#endif
        }
        vec3 hn = params.has_normals != 0 ? oct_decode(texelFetch(half_normal, h + params.half_origin_px, 0).xy) : n;
        float bilinear = (o.x == 1 ? f.x : 1.0 - f.x) * (o.y == 1 ? f.y : 1.0 - f.y);
        float wd = exp(-rel / max(params.depth_tolerance, 1e-6));
        float wn = pow(max(dot(n, hn), 0.0), params.normal_power);
        float w = max(bilinear, 1e-3) * wd * wn;
        sum_w += w;
        sum_ao += w * value;
#ifdef UPSAMPLE_DIRECTIONAL
        vec4 b = texelFetch(half_bent, h, 0);
        sum_bent += w * vec4(b.xyz * b.w, b.w);
        sum_sky += w * texelFetch(half_sky, h, 0).rgb;
        sum_bounce += w * texelFetch(half_bounce, h, 0).rgb;
#endif
    }
    float large = sum_w > 1e-4 ? sum_ao / sum_w : best_ao;
    float small = texelFetch(full_small_ao, p, 0).x;
    float k = params.combine_min != 0 ? min(large, small) : large * small;
    k = (isnan(k) || isinf(k)) ? 1.0 : clamp(k, 0.0, 1.0);
    imageStore(out_ao, p, vec4(k));
#ifdef UPSAMPLE_DIRECTIONAL
    bool weighted = sum_w > 1e-4;
    float large_k = clamp(large, 0.0, 1.0);
    float small_k = clamp(small, 0.0, 1.0);
    // The large term at this pixel; a bent normal as the strength-scaled vector beta = w b.
    vec4 best_bent = texelFetch(half_bent, best_h, 0);
    vec3 large_beta = weighted ? sum_bent.xyz / sum_w : best_bent.xyz * best_bent.w;
    vec3 large_sky = weighted ? sum_sky / sum_w : texelFetch(half_sky, best_h, 0).rgb;
    vec3 large_bounce = weighted ? sum_bounce / sum_w : texelFetch(half_bounce, best_h, 0).rgb;
    vec4 small_b = texelFetch(small_bent, p, 0);
    vec3 small_beta = small_b.xyz * small_b.w;
    vec3 small_sky_e = texelFetch(small_sky, p, 0).rgb;
    vec3 small_bounce_e = texelFetch(small_bounce, p, 0).rgb;
    // The camera-facing normal, as the kernels take it.
    vec2 uv = (vec2(p) + 0.5) / vec2(params.full_size_px);
    vec2 ndc = vec2(2.0 * uv.x - 1.0, 1.0 - 2.0 * uv.y);
    vec3 position = vec3(ndc * (params.half_extent.xy * d + params.half_extent.zw), -d);
    vec3 to_eye = params.half_extent.w > 0.0 ? vec3(0.0, 0.0, 1.0) : -position;
    vec3 n_cam = dot(n, to_eye) < 0.0 ? -n : n;

    vec3 beta = large_beta;
    vec3 sky = large_sky;
    vec3 bounce = large_bounce;
    int rule = params.directional_flags.w;
    if (rule == 1 && small_k < large_k) {
        // Darker: the term that decides k_A (with the minimum) gives everything.
        beta = small_beta;
        sky = small_sky_e;
        bounce = small_bounce_e;
    } else if (rule == 2) {
        // Blend: the directions the combination takes from the large term's visible ones
        // (large_k - k of the hemisphere's measure) are those the small term finds blocked:
        // the sky over them goes, the small term's mean blocked light and direction come in.
        float moved = max(large_k - k, 0.0);
        float small_blocked = 1.0 - small_k;
        float share = small_blocked > 1e-3 ? moved / small_blocked : 0.0;
        sky = large_sky * (large_k > 1e-4 ? k / large_k : 0.0);
        bounce = large_bounce + share * small_bounce_e;
        beta = large_beta - share * ((2.0 / 3.0) * n_cam - small_beta);
    }
    if (params.directional_flags.x != 0) {
        float len = length(beta);
        bool usable = len > 1e-6 && !isnan(len) && !isinf(len);
        imageStore(out_bent, p, usable ? vec4(beta / len, clamp(len, 0.0, 1.0)) : vec4(n_cam, 0.0));
    }
    if (params.directional_flags.y != 0) {
        vec3 albedo = texelFetch(full_albedo, p + params.full_origin_px, 0).rgb;
        vec3 direct = params.directional_flags.z != 0
            ? texelFetch(layer0_direct, p, 0).rgb
            : albedo / PI * params.sun_irradiance.rgb * max(dot(n_cam, params.sun_view.xyz), 0.0);
        imageStore(out_ssdo, p, vec4(finite_or_zero(albedo / PI * (sky + bounce)), 1.0));
        imageStore(out_direct, p, vec4(finite_or_zero(direct), 1.0));
    }
#endif
}
