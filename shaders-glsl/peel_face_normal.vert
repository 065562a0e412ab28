#version 460
// Depth peeling, vertex stage for meshes without vertex normals: the fragment stage (peel.frag)
// stores the face normal (see include/peel_vertex.glsl).
#define PEEL_FACE_NORMAL
#include "peel_vertex.glsl"
