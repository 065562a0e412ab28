#version 460
// Dual resolution: joint bilateral upsample and combination (include/upsample.glsl).
#include "upsample.glsl"
