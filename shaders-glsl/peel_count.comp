#version 460
// Counts the non-empty texels of one peeled layer (exactly, unlike an occlusion query, which
// would also count fragments that a nearer one overwrote) into that layer's slot of the
// coverage buffer. Peeling stops at the first layer with a count of zero.
#include "common.glsl"
#include "gbuffer.glsl"
#include "limits.glsl"

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0) uniform sampler2D layer_depth;
layout(set = 0, binding = 1, std430) buffer Coverage {
    uint covered_px[];
} coverage;

layout(push_constant) uniform PeelCountParams {
    ivec2 size_px;
    // Which slot of covered_px this layer counts into.
    int layer;
} params;

shared uint group_covered;

void main() {
    if (gl_LocalInvocationIndex == 0u) group_covered = 0u;
    barrier();
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (inside(p, params.size_px) && !is_empty_depth(texelFetch(layer_depth, p, 0).x)) {
        atomicAdd(group_covered, 1u);
    }
    barrier();
    // One global atomic per workgroup instead of one per texel.
    if (gl_LocalInvocationIndex == 0u && group_covered > 0u) atomicAdd(coverage.covered_px[params.layer], group_covered);
}
