#version 460
// Writes k_A into an engine's colour target: stored as is (R8/R16F/R32F outputs), or
// multiplied into the target by the pipeline's blend state (DST_COLOR x source).
layout(set = 0, binding = 0) uniform sampler2D ao;
layout(location = 0) out vec4 color;

void main() {
    // The target and the AO image have the same size, so the fragment's pixel is the AO texel.
    float k = texelFetch(ao, ivec2(gl_FragCoord.xy), 0).x;
    color = vec4(k, k, k, 1.0);
}
