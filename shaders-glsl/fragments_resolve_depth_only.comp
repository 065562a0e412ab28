#version 460
// Fragment layer generator, pass 4 of 4, without normals (see include/fragments_resolve.glsl).
#define FRAGMENTS_DEPTH_ONLY
#include "fragments_resolve.glsl"
