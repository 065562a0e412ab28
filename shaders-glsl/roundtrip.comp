#version 460
// Self-test kernel: writes a value computed from each pixel's coordinates into storage images
// of three formats, so that a readback can be compared exactly against the same formula on the
// host (tests/foundation.rs, `roundtrip_formula`).
#include "common.glsl"
#include "limits.glsl"

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0, r32f) uniform writeonly image2D out_r32f;
layout(set = 0, binding = 1, rg16f) uniform writeonly image2D out_rg16f;
layout(set = 0, binding = 2, r8) uniform writeonly image2D out_r8;

layout(push_constant) uniform RoundtripParams {
    ivec2 size_px;
} params;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(p, params.size_px)) return;
    // Values chosen so that each format's rounding is easy to reproduce on the host:
    // r32f gets an exactly representable integer, rg16f small integers and halves (exact in
    // half precision below 2048), r8 a fraction n/255 that UNORM stores exactly.
    float r32 = float(p.x * 1000 + p.y);
    vec2 rg16 = vec2(float(p.x) * 0.5, -float(p.y));
    float r8 = float((p.x * 7 + p.y * 3) % 256) / 255.0;
    imageStore(out_r32f, p, vec4(r32));
    imageStore(out_rg16f, p, vec4(rg16, 0.0, 0.0));
    imageStore(out_r8, p, vec4(r8));
}
