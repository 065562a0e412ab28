#version 460
// Depth peeling, vertex stage without normals (see include/peel_vertex.glsl).
#define PEEL_DEPTH_ONLY
#include "peel_vertex.glsl"
