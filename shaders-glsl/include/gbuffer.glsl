// The layered G-buffer's encoding, shared by the peeling pass and every kernel that reads it.
//
// Per layer and pixel:
// - depth (R32F): linear view depth d = -z_view > 0, with the sign bit set for a back-facing
//   surface (so the facing flag costs no memory); EMPTY (+infinity) where the layer has no
//   surface. +infinity lies behind everything, so an empty texel never occludes.
// - normal (RG16F): the view-space unit normal as interpolated from the mesh (not flipped
//   towards the camera), octahedral-encoded.
#ifndef LAYERED_AO_GBUFFER_GLSL
#define LAYERED_AO_GBUFFER_GLSL

bool is_empty_depth(float stored) { return isinf(stored) || isnan(stored); }
float linear_depth(float stored) { return abs(stored); }
bool is_front_facing(float stored) { return !(stored < 0.0); }

vec2 oct_wrap(vec2 v) {
    return (1.0 - abs(v.yx)) * vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0);
}

// Unit vector -> [-1, 1]^2.
vec2 oct_encode(vec3 n) {
    n /= abs(n.x) + abs(n.y) + abs(n.z);
    return n.z >= 0.0 ? n.xy : oct_wrap(n.xy);
}

vec3 oct_decode(vec2 e) {
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    if (n.z < 0.0) n.xy = oct_wrap(n.xy);
    return normalize(n);
}

#endif
