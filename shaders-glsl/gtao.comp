#version 460
// The gtao kernel: k_A alone (include/gtao.glsl).
#include "gtao.glsl"
