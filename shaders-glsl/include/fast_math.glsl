// Cheap replacements for GLSL built-ins that the AO kernels call once per step.
//
// On lavapipe (llvmpipe) the built-in atan is a long polynomial with range reduction, run on
// all eight SIMD lanes whatever their branch; the kernels need angles only to place them in
// 32 sectors over pi radians (0.098 rad each), so an error far below a sector changes nothing.
#ifndef LAYERED_AO_FAST_MATH_GLSL
#define LAYERED_AO_FAST_MATH_GLSL

// atan(a) for a in [0, 1]: an odd minimax polynomial of degree 11. Its error, checked against
// the exact atan2 over 200 000 random directions in double precision, is at most 1.7e-6 rad
// (2e-5 of a sector); f32 rounding adds a few ulps.
float fast_atan_unit(float a) {
    float s = a * a;
    float r = -0.01172120;
    r = r * s + 0.05265332;
    r = r * s - 0.11643287;
    r = r * s + 0.19354346;
    r = r * s - 0.33262347;
    r = r * s + 0.99997726;
    return a * r;
}

// atan(y, x) in [-pi, pi] with the same error as fast_atan_unit; 0 for (0, 0), where the
// built-in is undefined. Unlike the built-in it returns 0, not NaN, when either argument is NaN:
// a caller that relies on NaN reaching a later `!(hi > lo)` test must check its inputs.
float fast_atan2(float y, float x) {
    float ax = abs(x);
    float ay = abs(y);
    float largest = max(ax, ay);
    if (!(largest > 0.0)) return 0.0;
    float r = fast_atan_unit(min(ax, ay) / largest);
    if (ay > ax) r = 1.57079632679 - r;
    if (x < 0.0) r = 3.14159265359 - r;
    return y < 0.0 ? -r : r;
}

#endif
