#version 460
// examples/integrate's depth pre-pass also writes view-space normals (xyz in [-1, 1]), the way
// a deferred engine's G-buffer would; the crate can read them or reconstruct its own.
layout(location = 0) in vec3 normal_view;
layout(location = 0) out vec4 out_normal;

void main() {
    float len = length(normal_view);
    out_normal = vec4(len > 0.0 ? normal_view / len : vec3(0.0, 0.0, 1.0), 0.0);
}
