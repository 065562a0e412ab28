#version 460
// The hbao kernel with bent normals (include/hbao.glsl, include/directional.glsl).
#define AO_BENT_NORMALS
#include "hbao.glsl"
