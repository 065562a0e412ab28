#version 460
// The ssao-normal kernel with bent normals (include/ssao_normal.glsl, include/directional.glsl).
#define AO_BENT_NORMALS
#include "ssao_normal.glsl"
