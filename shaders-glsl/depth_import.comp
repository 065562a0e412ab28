#version 460
// Converts an engine's hardware depth buffer (and optional normals) into layer 0 of the crate's
// G-buffer: R32F linear view depth (positive = front-facing, +inf = empty) and RG16F
// octahedral view-space normals (gbuffer.glsl). src/engine/depth_import.rs documents the inputs.
#include "common.glsl"
#include "gbuffer.glsl"
#include "limits.glsl"

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0) uniform sampler2D engine_depth;
// The engine's normals; bound to the depth image (and never read) when normals are reconstructed.
layout(set = 0, binding = 1) uniform sampler2D engine_normal;
layout(set = 0, binding = 2, r32f) uniform writeonly image2D out_depth;
layout(set = 0, binding = 3, rg16f) uniform writeonly image2D out_normal;

const int DEPTH_STANDARD = 0;
const int DEPTH_REVERSED = 1;
const int DEPTH_REVERSED_INFINITE = 2;
const int DEPTH_ORTHOGRAPHIC = 3;

const int NORMALS_RECONSTRUCT = 0;
const int NORMALS_SIGNED_XYZ = 1;
const int NORMALS_UNSIGNED_XYZ = 2;
const int NORMALS_OCTAHEDRAL = 3;

layout(push_constant) uniform ImportParams {
    // Rotates world-space engine normals into view space (identity for view-space normals).
    mat4 view_from_world;
    ivec2 size_px;
    // view_position(): xy = ndc * (half_extent_per_depth * d + half_extent_const).
    vec2 half_extent_per_depth;
    vec2 half_extent_const;
    float near_world;
    // near / far, precomputed on the host (0 for an infinite far plane).
    float near_over_far;
    // far - near, for orthographic depth.
    float depth_range_world;
    int depth_mode;
    int normal_source;
} params;

// +infinity (the empty sentinel of gbuffer.glsl); a macro, since GLSL constants cannot be bit casts.
#define EMPTY uintBitsToFloat(0x7f800000u)

// Linear view depth from a hardware depth value z in [0, 1]; EMPTY for the cleared value (far
// plane). Each form avoids subtracting large nearly equal terms: 1 - z is exact for z >= 0.5
// (Sterbenz), so precision is that of the stored depth, even with near 1e-4 and far 1e6.
float linear_depth_from(float z) {
    float n = params.near_world;
    switch (params.depth_mode) {
    case DEPTH_STANDARD:
        // z = f (d - n) / ((f - n) d)  <=>  d = n / ((1 - z) + z n / f)
        return z >= 1.0 ? EMPTY : n / ((1.0 - z) + z * params.near_over_far);
    case DEPTH_REVERSED:
        // z = n (f - d) / ((f - n) d)  <=>  d = n / (z (1 - n / f) + n / f)
        return z <= 0.0 ? EMPTY : n / (z * (1.0 - params.near_over_far) + params.near_over_far);
    case DEPTH_REVERSED_INFINITE:
        // z = n / d: one correctly rounded division.
        return z <= 0.0 ? EMPTY : n / z;
    default:
        // Orthographic: z = (d - n) / (f - n).
        return z >= 1.0 ? EMPTY : n + z * params.depth_range_world;
    }
}

float depth_at(ivec2 p) {
    if (!inside(p, params.size_px)) return EMPTY;
    return linear_depth_from(texelFetch(engine_depth, p, 0).x);
}

vec3 view_position(ivec2 p, float d) {
    vec2 uv = (vec2(p) + 0.5) / vec2(params.size_px);
    vec2 ndc = vec2(2.0 * uv.x - 1.0, 1.0 - 2.0 * uv.y);
    return vec3(ndc * (params.half_extent_per_depth * d + params.half_extent_const), -d);
}

// The direction from the point towards the eye.
vec3 to_viewer(vec3 p) {
    return params.depth_mode == DEPTH_ORTHOGRAPHIC ? vec3(0.0, 0.0, 1.0) : normalize(-p);
}

// A function of depth that is affine in screen space on any plane: 1/d under perspective, d
// under orthographic projection.
float affine_depth(float d) {
    return params.depth_mode == DEPTH_ORTHOGRAPHIC ? d : 1.0 / d;
}

// How far the plane through the two neighbours on one side misses the centre (in affine depth);
// +inf when either neighbour is empty. Zero, up to rounding, when all three lie on one plane.
float side_error(ivec2 p, ivec2 step_px, float w_centre) {
    float d1 = depth_at(p + step_px);
    float d2 = depth_at(p + 2 * step_px);
    if (is_empty_depth(d1) || is_empty_depth(d2)) return EMPTY;
    return abs(w_centre - (2.0 * affine_depth(d1) - affine_depth(d2)));
}

// Tangent along one image axis, from the side whose surface continues through the centre: the
// side whose two neighbours extrapolate to the centre's depth. Comparing plain depth
// differences instead would pick the flatter of two faces at a crease. False when both direct
// neighbours are empty.
bool tangent(ivec2 p, ivec2 step_px, float d, vec3 centre, out vec3 t) {
    float d_plus = depth_at(p + step_px);
    float d_minus = depth_at(p - step_px);
    if (is_empty_depth(d_plus) && is_empty_depth(d_minus)) return false;
    float w = affine_depth(d);
    float e_plus = side_error(p, step_px, w);
    float e_minus = side_error(p, -step_px, w);
    bool plus;
    if (isinf(e_plus) && isinf(e_minus)) {
        // Too close to sky on both sides for the extrapolation: the nearer depth of the two.
        plus = is_empty_depth(d_minus) || (!is_empty_depth(d_plus) && abs(d_plus - d) <= abs(d_minus - d));
    } else {
        plus = e_plus <= e_minus;
    }
    t = plus ? view_position(p + step_px, d_plus) - centre : centre - view_position(p - step_px, d_minus);
    return true;
}

vec3 reconstructed_normal(ivec2 p, float d, vec3 centre) {
    vec3 tx, ty;
    if (!tangent(p, ivec2(1, 0), d, centre, tx) || !tangent(p, ivec2(0, 1), d, centre, ty)) {
        return to_viewer(centre);
    }
    // +x is view +X, +y (rows) is view -Y, so ty x tx points out of a surface facing the eye.
    vec3 n = cross(ty, tx);
    float len = length(n);
    return len > 0.0 ? n / len : to_viewer(centre);
}

vec3 engine_normal_at(ivec2 p, vec3 centre) {
    vec4 texel = texelFetch(engine_normal, p, 0);
    vec3 n;
    if (params.normal_source == NORMALS_SIGNED_XYZ) {
        n = texel.xyz;
    } else if (params.normal_source == NORMALS_UNSIGNED_XYZ) {
        n = texel.xyz * 2.0 - 1.0;
    } else {
        n = oct_decode(clamp(texel.xy, -1.0, 1.0));
    }
    n = mat3(params.view_from_world) * n;
    float len = length(n);
    return len > 1e-6 ? n / len : to_viewer(centre);
}

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(p, params.size_px)) return;
    float d = depth_at(p);
    if (is_empty_depth(d)) {
        imageStore(out_depth, p, vec4(EMPTY));
        imageStore(out_normal, p, vec4(0.0));
        return;
    }
    vec3 centre = view_position(p, d);
    vec3 n = params.normal_source == NORMALS_RECONSTRUCT ? reconstructed_normal(p, d, centre)
                                                         : engine_normal_at(p, centre);
    // A depth buffer has no facing: every surface it kept is treated as front-facing, with the
    // normal turned towards the eye (two-sided or back-facing engine geometry included).
    if (dot(n, to_viewer(centre)) < 0.0) n = -n;
    imageStore(out_depth, p, vec4(d));
    imageStore(out_normal, p, vec4(oct_encode(n), 0.0, 0.0));
}
