#version 460
// Depth peeling, fragment stage, depth only (see include/peel_fragment.glsl).
#define PEEL_DEPTH_ONLY
#include "peel_fragment.glsl"
