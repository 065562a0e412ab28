#version 460
// Fragment layer generator, pass 1 of 4: the peel's vertex stage reduced to the position, which
// it computes by the same expression as every peel vertex stage, so the count pass rasterises
// the fragments the store pass stores (the store pass checks that it does).
#define PEEL_DEPTH_ONLY
#define PEEL_POSITION_ONLY
#include "peel_vertex.glsl"
