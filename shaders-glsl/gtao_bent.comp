#version 460
// The gtao kernel with bent normals (include/gtao.glsl, include/directional.glsl).
#define AO_BENT_NORMALS
#include "gtao.glsl"
