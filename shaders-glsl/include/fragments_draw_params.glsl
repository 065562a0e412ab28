// Push constants of the fragment generator's two geometry passes (fragments_count.frag,
// fragments_store.frag): the vertex stage reads its PeelParams (peel_params.glsl) from the
// first 112 bytes of the same range, the fragment stage these members after them. Mirrored by
// `FragmentDrawParams` in src/peel/fragments.rs.
#ifndef LAYERED_AO_FRAGMENTS_DRAW_PARAMS_GLSL
#define LAYERED_AO_FRAGMENTS_DRAW_PARAMS_GLSL

layout(push_constant) uniform FragmentDrawParams {
    // G-buffer width and height in pixels (a pixel's index is y * width + x).
    layout(offset = 112) ivec2 size_px;
    // Fragments the store holds: one that would land past it is not written.
    uint capacity;
} params;

#endif
