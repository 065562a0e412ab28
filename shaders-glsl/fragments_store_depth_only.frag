#version 460
// Fragment layer generator, pass 3 of 4, without normals (see include/fragments_store.glsl).
#define FRAGMENTS_DEPTH_ONLY
#include "fragments_store.glsl"
