#version 460
// Depth peeling, fragment stage writing depth, normal and albedo (see include/peel_fragment.glsl).
#define PEEL_ALBEDO
#include "peel_fragment.glsl"
