#version 460
// Writes a directional output (bent normals or SSDO radiance, RGBA16F) into an engine's colour
// target: stored as is, or added to the target's rgb by the pipeline's blend state (ONE + ONE,
// alpha kept) for SSDO into a lighting target.
layout(set = 0, binding = 0) uniform sampler2D source;
layout(location = 0) out vec4 color;

void main() {
    // The target and the source have the frame's size, so the fragment's pixel is the texel.
    color = texelFetch(source, ivec2(gl_FragCoord.xy), 0);
}
