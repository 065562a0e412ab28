#version 460
// Temporal filtering (the seed's Battlefield 3 approach): reproject last frame's filtered AO
// into this frame, keep it where the surface is the same one, and blend exponentially.
//
// For each pixel: its layer-0 view position now -> last frame's view space (one rigid matrix,
// composed on the host in f64) -> a fractional position in last frame's image. The history is
// read bilinearly from the four texels around that position, each tap kept only when it lies
// on screen, its stored surface point lies on this pixel's tangent plane within a tolerance
// relative to the depth (without normals: its depth agrees with the reprojected depth) and
// (when normals exist) its normal agrees; the kept taps' bilinear weights are renormalised.
// The plane, not the depth: on a surface seen at a grazing angle (cornell's floor and side
// walls) the depth changes by more than 2% from one texel to the next, so a depth test dropped
// taps of the very same surface on every frame of an orbit and restarted their history.
// Measured (cornell, ssao-normal low, K = 4, 16-frame 10-degree orbit, 256 rays): filtered RMSE
// over frames 12-15 0.0315 with the 2% depth test, 0.0516 with 0.5%, 0.0267 with 6%, 0.0268
// with the 2% plane test, whose output did not change between 0.5% and 2% (gtao, cornell and
// stairs, orbit and dolly); a static camera reached 0.0248.
// Bilinear reads matter under sub-pixel motion: a nearest read resamples the history by up
// to half a pixel every frame, which smears gradients and costs the filter its gain. When no
// tap is kept the pixel was disoccluded and takes this frame's value alone.
// out = mix(current, history, w): each frame's noise (rotated by frame_index in the kernels)
// averages out. A young history is not weighted by history_weight at once: a pixel whose
// history holds n frames takes w = min(history_weight, n / (n + 1)), a running mean of its
// first frames that turns into the exponential blend once n / (n + 1) reaches the weight
// (n = 9 at 0.9). With the exponential blend from the first frame on, frame 0 would keep
// 0.9^15 = 21% of the weight after 16 frames, and the noise left would be 0.30 of one frame's
// instead of 0.26. The count travels with the history (bilinear over the kept taps, like the
// AO) and restarts at 1 on disocclusion. history_weight 1 freezes the history (no ramp).
// Besides the AO, the pass writes this frame's layer-0 depth and normal and the count into
// the slots that are next frame's history, so no copy commands follow it.
#include "common.glsl"
#include "gbuffer.glsl"
#include "limits.glsl"

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0) uniform sampler2D current_ao;
layout(set = 0, binding = 1) uniform sampler2D current_depth;
layout(set = 0, binding = 2) uniform sampler2D current_normal;
layout(set = 0, binding = 3) uniform sampler2D history_ao;
layout(set = 0, binding = 4) uniform sampler2D history_depth;
layout(set = 0, binding = 5) uniform sampler2D history_normal;
layout(set = 0, binding = 6) uniform sampler2D history_count;
layout(set = 0, binding = 7, r32f) uniform writeonly image2D out_ao;
layout(set = 0, binding = 8, r32f) uniform writeonly image2D out_depth;
layout(set = 0, binding = 9, rg16f) uniform writeonly image2D out_normal;
layout(set = 0, binding = 10, r32f) uniform writeonly image2D out_count;

layout(push_constant) uniform TemporalParams {
    // Last frame's view space from this frame's view space.
    mat4 previous_from_current;
    // Projection of this frame and of the last one: half extent per unit depth and at depth 0
    // (see include/ao_common.glsl).
    vec4 current_projection;
    vec4 previous_projection;
    ivec2 size_px;
    // Weight of the history, 0..1 (0: no filtering, 1: frozen history).
    float history_weight;
    // Relative view-depth difference above which the history belongs to another surface.
    float depth_tolerance;
    // Minimum cosine between the normals for the history to be kept.
    float normal_min_cos;
    // Bit 0: a history exists (not the first frame, a resize or a camera cut); bit 1: the
    // G-buffer has normals. One word, so that the block stays within the 128 bytes of push
    // constants every device offers.
    int flags;
    // The image's place in the G-buffer (a guard band around it): layer-0 texel = pixel + this.
    ivec2 gbuffer_origin_px;
} params;

// Largest frame count a history records: far past the ramp's end (9 frames at weight 0.9, 99
// at 0.99), and exact in R32F.
const float MAX_COUNT = 1024.0;

vec3 view_position(vec2 pixel, float d, vec4 projection) {
    vec2 uv = pixel / vec2(params.size_px);
    vec2 ndc = vec2(2.0 * uv.x - 1.0, 1.0 - 2.0 * uv.y);
    return vec3(ndc * (projection.xy * d + projection.zw), -d);
}

vec2 project_px(vec3 p, vec4 projection) {
    float d = -p.z;
    vec2 ndc = p.xy / (projection.xy * d + projection.zw);
    return vec2(ndc.x * 0.5 + 0.5, 0.5 - 0.5 * ndc.y) * vec2(params.size_px);
}

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(p, params.size_px)) return;
    float current = texelFetch(current_ao, p, 0).x;
    float s = texelFetch(current_depth, p + params.gbuffer_origin_px, 0).x;
    // Next frame's history of the surface: this frame's layer 0, as stored.
    imageStore(out_depth, p, vec4(s));
    if ((params.flags & 2) != 0) imageStore(out_normal, p, vec4(texelFetch(current_normal, p + params.gbuffer_origin_px, 0).xy, 0.0, 0.0));
    if ((params.flags & 1) == 0 || is_empty_depth(s)) {
        imageStore(out_ao, p, vec4(current));
        imageStore(out_count, p, vec4(1.0));
        return;
    }
    float d = linear_depth(s);
    vec3 v = view_position(vec2(p) + 0.5, d, params.current_projection);
    vec3 prev = (params.previous_from_current * vec4(v, 1.0)).xyz;
    float prev_depth = -prev.z;
    vec3 n_now = vec3(0.0);
    if ((params.flags & 2) != 0) {
        n_now = mat3(params.previous_from_current) * oct_decode(texelFetch(current_normal, p + params.gbuffer_origin_px, 0).xy);
    }
    vec2 f = project_px(prev, params.previous_projection) - 0.5;
    // A reprojection within 1e-3 px of a texel centre is that texel. The round trip
    // view_position -> project_px costs a few ulps of the pixel coordinate, so on a static
    // camera the bilinear taps would otherwise blend a ~1e-6 share of the neighbours into the
    // history every frame: a drift of ulps per frame that never settles, and with
    // history_weight 1 the documented frozen history would creep (tests/stability.rs).
    vec2 nearest_texel = round(f);
    f = mix(f, nearest_texel, lessThan(abs(f - nearest_texel), vec2(1e-3)));
    ivec2 base = ivec2(floor(f));
    vec2 t = f - vec2(base);
    float sum_w = 0.0;
    float sum_h = 0.0;
    float sum_n = 0.0;
    for (int i = 0; i < 4; ++i) {
        ivec2 o = ivec2(i & 1, i >> 1);
        ivec2 q = base + o;
        if (!(prev_depth > 0.0) || !inside(q, params.size_px)) continue;
        float hs = texelFetch(history_depth, q, 0).x;
        if (is_empty_depth(hs)) continue;
        // Distance of the tap's surface from this pixel's surface: along the normal (the
        // tangent plane) where normals exist, else along the view ray.
        float apart = (params.flags & 2) != 0
                          ? abs(dot(n_now, view_position(vec2(q) + 0.5, linear_depth(hs), params.previous_projection) - prev))
                          : abs(linear_depth(hs) - prev_depth);
        if (apart > params.depth_tolerance * prev_depth) continue;
        if ((params.flags & 2) != 0 && dot(n_now, oct_decode(texelFetch(history_normal, q, 0).xy)) < params.normal_min_cos) {
            continue;
        }
        float tap_w = (o.x == 1 ? t.x : 1.0 - t.x) * (o.y == 1 ? t.y : 1.0 - t.y);
        sum_w += tap_w;
        sum_h += tap_w * texelFetch(history_ao, q, 0).x;
        sum_n += tap_w * texelFetch(history_count, q, 0).x;
    }
    // A tap with a tiny weight alone is not a history worth trusting.
    bool keep = sum_w > 1e-3;
    float history = keep ? sum_h / sum_w : current;
    float n = keep ? clamp(sum_n / sum_w, 1.0, MAX_COUNT) : 0.0;
    float w = clamp(params.history_weight, 0.0, 1.0);
    if (w < 1.0) w = min(w, n / (n + 1.0));
    // Written out rather than mix() so that weights 0 and 1 give exactly current and history.
    float k = keep ? current * (1.0 - w) + history * w : current;
    k = (isnan(k) || isinf(k)) ? current : clamp(k, 0.0, 1.0);
    imageStore(out_ao, p, vec4(k));
    imageStore(out_count, p, vec4(min(n + 1.0, MAX_COUNT)));
}
