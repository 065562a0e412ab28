#version 460
// Dual resolution: joint bilateral upsample and combination of AO, bent normals and SSDO
// (include/upsample.glsl).
#define UPSAMPLE_DIRECTIONAL
#include "upsample.glsl"
