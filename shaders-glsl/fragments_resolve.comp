#version 460
// Fragment layer generator, pass 4 of 4: the layers and their normals from the stored fragments
// (see include/fragments_resolve.glsl).
#include "fragments_resolve.glsl"
