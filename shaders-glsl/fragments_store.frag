#version 460
// Fragment layer generator, pass 3 of 4: every fragment into the store, with its normal (see
// include/fragments_store.glsl).
#include "fragments_store.glsl"
