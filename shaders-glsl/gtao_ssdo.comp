#version 460
// The gtao kernel with bent normals and SSDO (include/gtao.glsl, include/directional.glsl).
#define AO_BENT_NORMALS
#define AO_SSDO
#include "gtao.glsl"
