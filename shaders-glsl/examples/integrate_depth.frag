#version 460
// examples/integrate's depth pre-pass also writes view-space normals (xyz in [-1, 1]) and the
// linear albedo, the way a deferred engine's G-buffer would; the crate can read the normals or
// reconstruct its own, and reads the albedo for SSDO. A pass made without an albedo target
// has no attachment at location 1, and the write to it is discarded.
layout(location = 0) in vec3 normal_view;
layout(location = 1) in vec3 albedo_linear;
layout(location = 0) out vec4 out_normal;
layout(location = 1) out vec4 out_albedo;

void main() {
    float len = length(normal_view);
    out_normal = vec4(len > 0.0 ? normal_view / len : vec3(0.0, 0.0, 1.0), 0.0);
    out_albedo = vec4(albedo_linear, 1.0);
}
