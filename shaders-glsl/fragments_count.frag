#version 460
// Fragment layer generator, pass 1 of 4: counts every fragment of every draw per pixel (no
// depth test, no attachment), for the prefix sum that gives each pixel its range of the store.
#include "fragments.glsl"
#include "fragments_draw_params.glsl"

layout(set = 0, binding = 0, std430) buffer Counts {
    uint counts[];
};

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    atomicAdd(counts[p.y * params.size_px.x + p.x], 1u);
}
