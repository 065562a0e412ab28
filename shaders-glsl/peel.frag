#version 460
// Depth peeling, fragment stage, writing depth and normal (see include/peel_fragment.glsl).
#include "peel_fragment.glsl"
