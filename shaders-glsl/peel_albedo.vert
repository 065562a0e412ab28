#version 460
// Depth peeling, vertex stage with vertex normals and albedo (see include/peel_vertex.glsl).
#define PEEL_ALBEDO
#define PEEL_ALBEDO_LOCATION 2
#include "peel_vertex.glsl"
