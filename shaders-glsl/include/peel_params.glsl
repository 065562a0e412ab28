// Push constants of the depth-peeling pass; mirrored by `PeelParams` in src/peel.rs, whose
// layout test checks the offsets against this block's SPIR-V.
#ifndef LAYERED_AO_PEEL_PARAMS_GLSL
#define LAYERED_AO_PEEL_PARAMS_GLSL

layout(push_constant) uniform PeelParams {
    // Model -> view of the draw (the crate's own meshes are in world space, so for them this is
    // the camera's view-from-world). Composed on the host in f64 and rounded once.
    mat4 view_from_model;
    // clip = (x * c.x, y * c.y, z * c.z + c.w, z * w.x + w.y) for view-space (x, y, z): the four
    // non-zero rows of the camera's clip-from-view matrix, so the same code serves perspective
    // (w = -z) and orthographic (w = 1) projections.
    vec4 clip_scale;
    vec2 clip_w;
    // A fragment belongs to this layer if its view depth exceeds the previous layer's by more
    // than max(relative_epsilon * previous, min_separation_world).
    float relative_epsilon;
    float min_separation_world;
    // 0 for the first layer (nothing to peel away), 1 afterwards.
    int has_previous;
    // 0: the upper 3x3 of view_from_model is a rotation times a uniform scale and transforms
    // normals as it is; 1: it is not (non-uniform scale, shear), and normals go through its
    // inverse transpose (the cofactor matrix, up to a positive factor).
    int normal_cofactor;
} params;

#endif
