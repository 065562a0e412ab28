#version 460
// The ssao-normal kernel with bent normals and SSDO (include/ssao_normal.glsl, include/directional.glsl).
#define AO_BENT_NORMALS
#define AO_SSDO
#include "ssao_normal.glsl"
