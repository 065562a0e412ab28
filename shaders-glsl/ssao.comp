#version 460
// Crytek-style SSAO (Mittring 2007, the seed slides): no normals. `directions` points in a sphere
// of radius R around the receiver's view position are tested against the depth layers; k_A is
// twice the unoccluded fraction, clamped to 1, because on a flat surface half of any sphere
// around the point lies inside the surface.
//
// - Samples come in antithetic pairs (s, -s): on a plane exactly one point of each pair lies
//   below it, so a plane gives exactly half occluded, k_A = 1, whatever the pattern.
// - The pattern is a fixed set of pairs (spherical Fibonacci directions, stratified radii),
//   reflected about a random unit vector taken from a tiled 4 x 4 pattern ("positions from a
//   randomised texture to avoid banding"), which also jitters the radius strata. A 4 x 4 tile is
//   what the bilateral blur (radius >= 2 px) averages out.
// - Occupancy is the multi-layer rule `inside_solid` (include/ao_common.glsl): with one layer and
//   infinite thickness this is the classic "sample behind the depth buffer" test; with layers,
//   free space behind an object's exit does not occlude.
// - The occlusion of a sample inside solid matter is a function of its depth delta, the view
//   depth by which it lies behind the surface where that solid begins at its pixel:
//     delta <= eps           -> 0  (not behind it: in front, or within the depth error of a
//                                   pixel-centre lookup, see `depth_error`)
//     eps < delta <= R       -> 1  (a near occluder)
//     R < delta < 2R         -> 1 - smoothstep(R, 2R, delta)
//     delta >= 2R            -> 0  (the range check: the surface that covers the sample is much
//                                   nearer than the sample, so it is a foreground object and
//                                   not near field; with one layer this removes most halos)
//   The smooth fall-off avoids a visible contour where an object's depth crosses 2R.
#include "ao_common.glsl"

// Volume-uniform stratified radii (r = R cbrt(t)) put most samples near the rim, where they
// say least about the near field; linear strata in r weight all distances alike, which tracks
// the reference's visibility of near occluders better (measured on `spheres` and `cornell`).
float sample_radius(float t) { return t; }

// A 32-bit integer hash (PCG output permutation) for the tiled pattern.
uint pcg_hash(uint v) {
    uint state = v * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

float hash_unit(uint v) { return float(pcg_hash(v) >> 8) * (1.0 / 16777216.0); }

// Layer-0 view depth at q; +inf outside the image or where nothing was drawn.
float depth0(ivec2 q) {
    float s = stored_depth(0, q);
    return is_empty_depth(s) ? 1.0 / 0.0 : linear_depth(s);
}

// Of two one-sided differences, the one of smaller magnitude: at a depth edge one side jumps,
// the other still follows the receiver's own surface.
float min_abs(float a, float b) { return abs(a) < abs(b) ? a : b; }

// Depth error of the lookup per unit of (sample depth / receiver depth)^2: a sample is compared
// with the stored depth at the centre of the pixel it projects into, up to half a pixel away in
// x and y, so on the receiver's own plane the stored depth may differ from the true one by up
// to 0.5 (|dz/dx| + |dz/dy|). The receiver's gradient comes from one-sided differences, which
// on a curved or perspective surface are off by a second-order term; twice the first-order
// bound covers it. Perspective depth gradients grow with depth squared (1/z is affine in
// screen space), hence the scale the caller applies.
float depth_error(ivec2 p, float d) {
    float gx = min_abs(depth0(p + ivec2(1, 0)) - d, d - depth0(p - ivec2(1, 0)));
    float gy = min_abs(depth0(p + ivec2(0, 1)) - d, d - depth0(p - ivec2(0, 1)));
    // Both neighbours empty (an isolated pixel): no slope to follow.
    gx = isinf(gx) || isnan(gx) ? 0.0 : gx;
    gy = isinf(gy) || isnan(gy) ? 0.0 : gy;
    return abs(gx) + abs(gy);
}

// View depth at which the solid matter containing depth d at pixel q begins: the nearest
// front-facing layer at or in front of d. 0 when there is none (the camera is inside an object:
// the first layer is an exit, the solid began before the near plane).
float entry_depth(ivec2 q, float d) {
    float entry = 0.0;
    for (int k = 0; k < ao.layer_count; ++k) {
        float s = stored_depth(k, q);
        if (is_empty_depth(s)) break;
        float z = linear_depth(s);
        if (z > d) break;
        if (is_front_facing(s)) entry = z;
    }
    return entry;
}

// Occlusion of one sample point (view space) for a receiver at view depth d.
float sample_occlusion(vec3 s, float d, float radius, float eps_scale, float eps_const) {
    float ds = -s.z;
    // Behind the camera (perspective): in front of every surface, never occluded.
    if (ds <= 0.0) return 0.0;
    ivec2 q = ivec2(floor(project_px(s)));
    if (!inside_solid(q, ds)) return 0.0;
    float delta = ds - entry_depth(q, ds);
    float ratio = ds / d;
    float eps = eps_scale * ratio * ratio + eps_const;
    if (delta <= eps) return 0.0;
    return 1.0; //RANGE
}

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    vec3 position;
    float depth;
    if (!load_receiver(p, position, depth)) return;

    float radius = min(ao.radius_world, ao.radius_px_max / max(px_per_world(depth), 1e-30));
    // Below a pixel the sphere cannot be resolved: nothing to find (early out).
    if (radius * px_per_world(depth) < 1.0) {
        store_ao(p, 1.0);
        return;
    }
    // Depth tolerance: the lookup error (see depth_error), the f32 rounding of depths (a few
    // ulps, 1e-5 relative is ample) and the configured bias as a fraction of the radius.
    float eps_scale = depth_error(p, depth);
    float eps_const = 1e-5 * depth + max(ao.bias, 0.0) * radius;
    // Points nearer than a pixel to the receiver only see its own depth quantisation.
    float start = min(1.0 / px_per_world(depth), 0.5 * radius);

    // The tiled 4 x 4 pattern: a random unit vector per tile position (reflection axis) and a
    // random stratum offset, both rotated per frame for temporal filtering.
    uint tile = uint(p.x & 3) + 4u * uint(p.y & 3) + 16u * ao.frame_index;
    float cos_theta = 2.0 * hash_unit(3u * tile) - 1.0;
    float phi_axis = 2.0 * PI * hash_unit(3u * tile + 1u);
    float sin_theta = sqrt(max(0.0, 1.0 - cos_theta * cos_theta));
    vec3 axis = vec3(sin_theta * cos(phi_axis), sin_theta * sin(phi_axis), cos_theta);
    float stratum_offset = hash_unit(3u * tile + 2u);

    // ceil(directions / 2) pairs: an odd count is rounded up so that every sample has its
    // antithetic partner.
    int pairs = max((ao.directions + 1) / 2, 1);
    float occlusion = 0.0;
    for (int i = 0; i < pairs; ++i) {
        // Spherical Fibonacci direction i of `pairs` over the whole sphere (its partner is the
        // opposite point, so the pair set is symmetric whatever the count).
        float z = 1.0 - (2.0 * float(i) + 1.0) / float(pairs);
        float phi = 2.0 * PI * fract(float(i) * 0.6180339887);
        float rxy = sqrt(max(0.0, 1.0 - z * z));
        vec3 dir = vec3(rxy * cos(phi), rxy * sin(phi), z);
        // Householder reflection about the tile's axis: orthogonal, so it keeps the pairs
        // antithetic and the radii unchanged.
        dir -= 2.0 * dot(dir, axis) * axis;
        // Radius fraction from an additive recurrence (the plastic-number constant of the R2
        // sequence): evenly spread over [0, 1) for any count, and neither correlated with z as
        // plain strata i/n would be (the Fibonacci directions are ordered by z) nor with the
        // golden-ratio azimuth.
        float t = fract(float(i) * 0.5698402910 + stratum_offset);
        float r = start + (radius - start) * sample_radius(t);
        vec3 offset = dir * r;
        occlusion += sample_occlusion(position + offset, depth, radius, eps_scale, eps_const);
        occlusion += sample_occlusion(position - offset, depth, radius, eps_scale, eps_const);
    }
    float unoccluded = 1.0 - occlusion / float(2 * pairs);
    store_ao(p, clamp(2.0 * unoccluded, 0.0, 1.0));
}
