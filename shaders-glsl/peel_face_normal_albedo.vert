#version 460
// Depth peeling, vertex stage for meshes without vertex normals, with albedo (see
// include/peel_vertex.glsl).
#define PEEL_FACE_NORMAL
#define PEEL_ALBEDO
#define PEEL_ALBEDO_LOCATION 1
#include "peel_vertex.glsl"
