#version 460
// The hbao kernel with bent normals and SSDO (include/hbao.glsl, include/directional.glsl).
#define AO_BENT_NORMALS
#define AO_SSDO
#include "hbao.glsl"
