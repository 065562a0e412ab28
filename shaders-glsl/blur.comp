#version 460
// One direction of the separable bilateral AO blur (src/ao/blur.rs runs it horizontally, then
// vertically). The weight of a neighbour q of pixel p, i pixels along the pass's axis, is
//     spatial Gaussian exp(-i^2 / (2 sigma^2))
//   x depth similarity exp(-(sharpness * rel)^2)
//   x normal similarity max(n_p . n_q, 0)^NORMAL_POWER   (only when normals are bound)
// where rel = |d_q - d_pred| / d_p is the relative difference between q's view depth and the
// depth p's own surface would have at q. d_pred extrapolates p's depth slope along the axis
// (estimated from one-sided differences, the flatter side, so a step next to p does not count
// as slope) in the quantity that is affine in screen space for a plane: 1/d for perspective,
// d for orthographic. So a tilted floor, whose raw depth changes by several % per pixel at a
// low resolution, is still blurred along itself, while a neighbour across a depth edge that
// differs by 5% gets a weight of exp(-6) at the default sharpness: nothing is averaged across
// an edge. Sky pixels (empty depth) are written as 1 and never contribute. The centre always
// has weight 1, so the sum of weights is never 0.
#include "common.glsl"
#include "gbuffer.glsl"
#include "limits.glsl"

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

// Mirrored by `BlurParams` in src/ao/blur.rs (checked by a test against this module).
layout(push_constant, std430) uniform BlurParams {
    ivec2 size_px;
    // (1, 0) for the horizontal pass, (0, 1) for the vertical one.
    ivec2 step_px;
    int radius_px;
    // 1 when binding 3 holds layer 0's normals; 0 when the G-buffer has none (binding 3 is
    // then a placeholder that is never read).
    int use_normals;
    // 1 for a perspective camera (1/d affine in screen space), 0 for orthographic (d affine).
    int perspective;
    float sharpness;
    float sigma_px;
    // The image's place in the G-buffer (a guard band around it): layer-0 texel = pixel + this.
    ivec2 gbuffer_origin_px;
} blur;

layout(set = 0, binding = 0) uniform sampler2D src_ao;
layout(set = 0, binding = 1, r32f) uniform writeonly image2D dst_ao;
layout(set = 0, binding = 2) uniform sampler2D layer0_depth;
layout(set = 0, binding = 3) uniform sampler2D layer0_normal;

// cos^8: a neighbour whose normal is 20 degrees off keeps 0.61 of its weight, 45 degrees 0.06,
// 90 degrees (the other face of a box edge, a crease) none.
const float NORMAL_POWER = 8.0;

float stored(ivec2 q) { return texelFetch(layer0_depth, q + blur.gbuffer_origin_px, 0).x; }

// The screen-affine form of a depth (see the header) and its inverse.
float affine(float d) { return blur.perspective != 0 ? 1.0 / d : d; }
float from_affine(float a) {
    if (blur.perspective == 0) return a;
    // The extrapolated plane passes behind the camera's horizon there: no such depth.
    return a > 0.0 ? 1.0 / a : 1.0 / 0.0;
}

// Layer-0 view depth at q, +inf where the image ends or nothing was drawn.
float depth_at(ivec2 q) {
    if (!inside(q, blur.size_px)) return 1.0 / 0.0;
    float s = stored(q);
    return is_empty_depth(s) ? 1.0 / 0.0 : linear_depth(s);
}

// The normal at q, flipped for back faces so that both faces of an edge compare the way they
// are seen (the stored normal is the mesh's, the depth's sign says which side is visible).
vec3 normal_at(ivec2 q, float stored_depth) {
    vec3 n = oct_decode(texelFetch(layer0_normal, q + blur.gbuffer_origin_px, 0).xy);
    return is_front_facing(stored_depth) ? n : -n;
}

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(p, blur.size_px)) return;
    float sp = stored(p);
    if (is_empty_depth(sp)) {
        imageStore(dst_ao, p, vec4(1.0));
        return;
    }
    float d = linear_depth(sp);
    float a = affine(d);
    // Slope of the affine depth per pixel along the axis, from the flatter one-sided
    // difference; an empty neighbour does not count; both empty: no slope.
    float d_ahead = depth_at(p + blur.step_px);
    float d_behind = depth_at(p - blur.step_px);
    float ahead = affine(d_ahead) - a;
    float behind = a - affine(d_behind);
    float slope = 0.0;
    if (!isinf(d_ahead) && !isinf(d_behind)) slope = abs(ahead) < abs(behind) ? ahead : behind;
    else if (!isinf(d_ahead)) slope = ahead;
    else if (!isinf(d_behind)) slope = behind;

    bool normals = blur.use_normals != 0;
    vec3 np = normals ? normal_at(p, sp) : vec3(0.0);
    float inv_two_sigma2 = 0.5 / max(blur.sigma_px * blur.sigma_px, 1e-6);

    float sum = texelFetch(src_ao, p, 0).x;
    float weight_sum = 1.0;
    for (int i = -blur.radius_px; i <= blur.radius_px; ++i) {
        if (i == 0) continue;
        ivec2 q = p + i * blur.step_px;
        if (!inside(q, blur.size_px)) continue;
        float sq = stored(q);
        if (is_empty_depth(sq)) continue;
        float rel = abs(linear_depth(sq) - from_affine(a + float(i) * slope)) / d;
        // An impossible prediction (+inf) means q cannot lie on p's surface.
        if (isinf(rel) || isnan(rel)) continue;
        float x = blur.sharpness * rel;
        float w = exp(-float(i * i) * inv_two_sigma2) * exp(-x * x);
        if (normals) w *= pow(max(dot(np, normal_at(q, sq)), 0.0), NORMAL_POWER);
        sum += w * texelFetch(src_ao, q, 0).x;
        weight_sum += w;
    }
    imageStore(dst_ao, p, vec4(clamp(sum / weight_sum, 0.0, 1.0)));
}
