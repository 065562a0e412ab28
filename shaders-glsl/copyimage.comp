#version 460
// Self-test kernel: copies an r32f storage image into a second one. With `busywork.comp` it
// gives the validation tests a producer/consumer pair of dispatches.
#include "common.glsl"
#include "limits.glsl"

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0, r32f) uniform readonly image2D src;
layout(set = 0, binding = 1, r32f) uniform writeonly image2D dst;

layout(push_constant) uniform CopyImageParams {
    ivec2 size_px;
} params;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(p, params.size_px)) return;
    imageStore(dst, p, imageLoad(src, p));
}
