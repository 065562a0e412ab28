// The vertex stage of depth peeling (world -> view -> Vulkan clip space), shared by peel.vert
// and peel_depth_only.vert, which passes no normal on.
#ifndef LAYERED_AO_PEEL_VERTEX_GLSL
#define LAYERED_AO_PEEL_VERTEX_GLSL
#include "peel_params.glsl"

layout(location = 0) in vec3 in_position_world;
layout(location = 1) in vec3 in_normal_world;

layout(location = 0) out vec3 view_position;
#ifndef PEEL_DEPTH_ONLY
layout(location = 1) out vec3 view_normal;
#endif

void main() {
    vec4 v = params.view_from_world * vec4(in_position_world, 1.0);
    view_position = v.xyz;
#ifndef PEEL_DEPTH_ONLY
    // The view matrix is rigid, so its upper 3x3 transforms normals too.
    view_normal = mat3(params.view_from_world) * in_normal_world;
#endif
    gl_Position = vec4(v.x * params.clip_scale.x, v.y * params.clip_scale.y,
                       v.z * params.clip_scale.z + params.clip_scale.w,
                       v.z * params.clip_w.x + params.clip_w.y);
}

#endif
