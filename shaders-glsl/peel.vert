#version 460
// Depth peeling, vertex stage (see include/peel_vertex.glsl).
#include "peel_vertex.glsl"
