// The vertex stage of depth peeling (model -> view -> Vulkan clip space), shared by peel.vert
// (vertex normals), peel_face_normal.vert (a mesh without normals: the fragment stage falls
// back to the face normal) and peel_depth_only.vert (no normal output at all); with
// PEEL_POSITION_ONLY (fragments_count.vert) only the position, for a fragment stage that reads
// nothing but its pixel; with PEEL_ALBEDO (peel_albedo.vert, peel_face_normal_albedo.vert) also
// the vertex albedo, the attribute after the position and the normal (PEEL_ALBEDO_LOCATION).
#ifndef LAYERED_AO_PEEL_VERTEX_GLSL
#define LAYERED_AO_PEEL_VERTEX_GLSL
#include "peel_params.glsl"

layout(location = 0) in vec3 in_position_model;
#if !defined(PEEL_DEPTH_ONLY) && !defined(PEEL_FACE_NORMAL)
layout(location = 1) in vec3 in_normal_model;
#endif
#ifdef PEEL_ALBEDO
layout(location = PEEL_ALBEDO_LOCATION) in vec3 in_albedo;
#endif

#ifndef PEEL_POSITION_ONLY
layout(location = 0) out vec3 view_position;
#endif
#ifndef PEEL_DEPTH_ONLY
layout(location = 1) out vec3 view_normal;
#endif
#ifdef PEEL_ALBEDO
layout(location = 2) out vec3 vertex_albedo;
#endif

void main() {
    vec4 v = params.view_from_model * vec4(in_position_model, 1.0);
#ifndef PEEL_POSITION_ONLY
    view_position = v.xyz;
#endif
#ifdef PEEL_ALBEDO
    vertex_albedo = in_albedo;
#endif
#if defined(PEEL_FACE_NORMAL)
    // Zero reaches the fragment stage as exactly zero, which selects its face-normal fallback.
    view_normal = vec3(0.0);
#elif !defined(PEEL_DEPTH_ONLY)
    mat3 m = mat3(params.view_from_model);
    if (params.normal_cofactor != 0) {
        // M^-T = cofactor(M) / det(M): the cofactor's columns are cross products of M's, and
        // the sign of the determinant keeps a mirroring transform's normals pointing out.
        mat3 cofactor = mat3(cross(m[1], m[2]), cross(m[2], m[0]), cross(m[0], m[1]));
        float det = dot(m[0], cofactor[0]);
        view_normal = (det < 0.0 ? -1.0 : 1.0) * (cofactor * in_normal_model);
    } else {
        view_normal = m * in_normal_model;
    }
#endif
    gl_Position = vec4(v.x * params.clip_scale.x, v.y * params.clip_scale.y,
                       v.z * params.clip_scale.z + params.clip_scale.w,
                       v.z * params.clip_w.x + params.clip_w.y);
}

#endif
