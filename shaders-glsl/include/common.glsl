// Shared by every kernel: the GLSL version line is in each stage file; this header holds the
// helpers that more than one kernel needs.
#ifndef LAYERED_AO_COMMON_GLSL
#define LAYERED_AO_COMMON_GLSL

// True when the invocation lies inside an image of the given size. Dispatches round the grid up
// to whole workgroups, so every kernel starts with this test.
bool inside(ivec2 pixel, ivec2 size_px) {
    return all(greaterThanEqual(pixel, ivec2(0))) && all(lessThan(pixel, size_px));
}

#endif
