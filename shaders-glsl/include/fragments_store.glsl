// The fragment stage of the fragment layer generator's store pass (pass 3 of 4), shared by
// fragments_store.frag and fragments_store_depth_only.frag (FRAGMENTS_DEPTH_ONLY): every
// fragment's window depth, view depth, facing and normal into its pixel's range of the store
// (see fragments.glsl). Depth and normal are computed exactly as the peel computes them
// (peel_surface.glsl), from the same vertex stage, so that the resolve can reproduce the peel's
// layers bit for bit.
#ifndef LAYERED_AO_FRAGMENTS_STORE_GLSL
#define LAYERED_AO_FRAGMENTS_STORE_GLSL
#include "fragments.glsl"
#include "fragments_draw_params.glsl"
#include "gbuffer.glsl"
#include "peel_surface.glsl"

layout(location = 0) in vec3 view_position;
#ifndef FRAGMENTS_DEPTH_ONLY
layout(location = 1) in vec3 view_normal;
#endif

layout(set = 0, binding = 0, std430) readonly buffer Counts {
    uint counts[];
};
layout(set = 0, binding = 1, std430) readonly buffer Offsets {
    uint offsets[];
};
layout(set = 0, binding = 2, std430) readonly buffer Rows {
    uint rows[];
};
layout(set = 0, binding = 3, std430) buffer Cursors {
    uint cursors[];
};
layout(set = 0, binding = 4, std430) writeonly buffer Store {
    uint words[];
};

void main() {
#ifndef FRAGMENTS_DEPTH_ONLY
    vec3 towards_camera = peel_towards_camera(view_position);
#endif
    ivec2 p = ivec2(gl_FragCoord.xy);
    uint i = uint(p.y * params.size_px.x + p.x);
    uint j = atomicAdd(cursors[i], 1u);
    uint start = offsets[i] + rows[p.y];
    // More fragments than counted (the passes rasterised differently) or past the store: the
    // resolve finds the pixel incomplete and says so.
    if (j >= counts[i] || start + j >= params.capacity) return;
    uint at = (start + j) * FRAGMENT_WORDS;
    // Window depth as the depth test sees it; a value below 0 could only be rounding at the
    // near (standard) or far (reversed) plane, where the depth buffer's own range ends.
    words[at] = floatBitsToUint(max(gl_FragCoord.z, 0.0)) | (gl_FrontFacing ? 0u : FRAGMENT_BACK_FACING);
    words[at + 1u] = floatBitsToUint(-view_position.z);
#ifndef FRAGMENTS_DEPTH_ONLY
    vec2 normal = oct_encode(peel_normal(view_normal, towards_camera));
    words[at + 2u] = floatBitsToUint(normal.x);
    words[at + 3u] = floatBitsToUint(normal.y);
#endif
}

#endif
