#version 460
// The ssao-normal kernel: k_A alone (include/ssao_normal.glsl).
#include "ssao_normal.glsl"
