// Per-pixel noise for the kernels' sample rotation and jitter, animated over frames for the
// temporal filter (src/temporal.rs).
//
// Space: interleaved gradient noise (Jimenez 2014), whose neighbouring pixels differ the most,
// so that a small blur or the temporal filter's bilinear taps average distinct samples.
// Time: each noise dimension (`salt`) advances by its own irrational step per frame, the steps
// of the R3 sequence (Roberts 2018; 1/phi3, 1/phi3^2, 1/phi3^3 for the root phi3 of
// x^4 = x + 1). A pixel's (rotation, jitter, step dither) over frames is then a 3-D
// low-discrepancy sequence, so N frames stratify the 3-D sample space. The shift used before
// (the IGN input moved by 5.588 px per frame for every salt alike) advanced all dimensions by
// the same ~0.6 per frame: over frames the samples walked one diagonal line of that space, and
// averaging frames converged to the diagonal's mean, not the integral.
// Frame 0 gives exactly the former values, so single-frame results do not change.
#ifndef LAYERED_AO_NOISE_GLSL
#define LAYERED_AO_NOISE_GLSL

float interleaved_gradient_noise(vec2 q) {
    return fract(52.9829189 * fract(0.06711056 * q.x + 0.00583715 * q.y));
}

// Noise in [0, 1) for pixel p, dimension `salt` (0, 1, 2, ...) and frame `frame`.
float frame_noise(ivec2 p, uint salt, uint frame) {
    // A different spatial pattern per salt: the IGN input shifted by 7 golden-ratio steps.
    float spatial = interleaved_gradient_noise(vec2(p) + 5.588238 * float(salt * 7u));
    const float R3_STEP[3] = float[3](0.8191725134, 0.6710436067, 0.5497004779);
    // The frame is reduced modulo 2^16 first: float(frame) * step loses the fraction's
    // precision for large frame counts, and 65536 frames are far beyond any filter's memory.
    float step_frac = R3_STEP[salt % 3u];
    return fract(spatial + fract(float(frame & 0xFFFFu) * step_frac));
}

#endif
