#version 460
// The hbao kernel: k_A alone (include/hbao.glsl).
#include "hbao.glsl"
