#version 460
// examples/integrate's own depth pre-pass (the stand-in engine's shader, not the crate's):
// world-space positions and normals as f32 vec3s and a linear RGBA8 albedo, interleaved, 28
// bytes per vertex.
layout(location = 0) in vec3 position_world;
layout(location = 1) in vec3 normal_world;
layout(location = 2) in vec4 albedo;

layout(push_constant) uniform Frame {
    mat4 clip_from_world;
    mat4 view_from_world;
} frame;

layout(location = 0) out vec3 normal_view;
layout(location = 1) out vec3 albedo_linear;

void main() {
    gl_Position = frame.clip_from_world * vec4(position_world, 1.0);
    normal_view = mat3(frame.view_from_world) * normal_world;
    albedo_linear = albedo.rgb;
}
