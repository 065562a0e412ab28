#version 460
// Crytek-style SSAO (Mittring 2007): no normals. `directions` points in a sphere
// of radius R around the receiver's view position are tested against the depth layers; twice
// the unoccluded fraction, clamped to 1, is k_A, because on a flat surface half of any sphere
// around the point lies inside the surface.
//
// - Samples come in antithetic pairs (s, -s): on a plane exactly one point of each pair lies
//   below it, so a plane gives exactly half occluded, k_A = 1, whatever the pattern. That holds
//   only if the depth test itself is exact on the receiver's own surface; see sample_occlusion
//   for how the half-pixel lookup error is removed there.
// - The pattern is a fixed set of pairs (spherical Fibonacci directions over a hemisphere,
//   radii from a low-discrepancy sequence), reflected about a random unit vector taken from a
//   tiled 4 x 4 pattern ("positions from a randomised texture to avoid banding"), which also
//   offsets the radius sequence. The bilateral blur's default 4 px radius spans two periods of
//   the tile, so it averages the pattern out.
// - Occupancy is the multi-layer rule (include/ao_common.glsl; solid_entry applies it in the
//   same walk that finds the entry depth): with one layer and infinite thickness this is the
//   classic "sample behind the depth buffer" test; with layers, free space behind an object's
//   exit does not occlude where the receiver can see it (sample_occlusion, midpoint_occlusion).
// - The occlusion of a sample inside solid matter is a function of its depth delta, the view
//   depth by which it lies behind the surface where that solid begins at its pixel:
//     delta <= eps           -> 0  (not behind it: in front, or within f32 rounding; plus the
//                                   configured bias as a fraction of R)
//     eps < delta <= 2R      -> 1  (a near occluder)
//     2R < delta < 4R        -> 1 - smoothstep(2R, 4R, delta)
//     delta >= 4R            -> 0  (the range check: the surface that covers the sample is far
//                                   nearer than the sample, so it is a foreground object and
//                                   not near field; with one layer this is what keeps a distant
//                                   object from darkening the wall behind it)
//   The fall-off starts at 2R, not R: a point R below a surface seen at incidence theta lies
//   R / cos(theta) behind it in view depth, 2R at 60 degrees, and a range check at R was
//   measured to lose the occlusion of oblique floors and walls (cornell, one layer, 96 x 72,
//   preset high: RMSE 0.136 against 0.128). The smooth fall-off avoids a visible contour
//   where a depth crosses 4R.
// - k_A per pair is clamp(2 - occlusion(s) - occlusion(-s), 0, 1), the mean over pairs the
//   result: on a plane that is 1, and it is the classic clamp(2 x unoccluded fraction) applied
//   per pair instead of over the whole sphere. The whole-sphere clamp lets a convex edge within
//   R (free space on both sides of a pair) cancel a crease's occlusion (measured: a box face
//   stayed at 1 next to the floor it stands on; cornell, one layer, 96 x 72, preset high:
//   RMSE 0.176 against 0.137).
#include "ao_common.glsl"
#include "tiles.glsl"

// Radius fraction for a uniform t in [0, 1): cbrt makes the samples uniform in the ball's
// volume, the classic estimator of the fraction of the sphere inside matter. Concentrating them
// near the centre (r ~ t) was measured worse with layers (cornell, four layers, 96 x 72, preset
// high: RMSE 0.124 against 0.114): a sample is inside only beyond the occluder's entry, so near
// samples miss occluders that a ray would meet within R.
float sample_radius(float t) { return pow(t, 1.0 / 3.0); }

// A 32-bit integer hash (PCG output permutation) for the tiled pattern.
uint pcg_hash(uint v) {
    uint state = v * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

float hash_unit(uint v) { return float(pcg_hash(v) >> 8) * (1.0 / 16777216.0); }

bool orthographic() { return ao.half_extent_const.y > 0.0; }

// The form of a depth that is affine in screen space on a plane: 1/d for perspective, d for
// orthographic; and its inverse (+inf where an extrapolated plane has passed the horizon).
float affine(float d) { return orthographic() ? d : 1.0 / d; }
float from_affine(float a) { return orthographic() ? a : (a > 0.0 ? 1.0 / a : 1.0 / 0.0); }

// Layer-0 view depth at q; +inf outside the image or where nothing was drawn.
float depth0(ivec2 q) {
    float s = stored_depth(0, q);
    return is_empty_depth(s) ? 1.0 / 0.0 : linear_depth(s);
}

// Slope of the receiver's affine depth along one axis: of the two one-sided differences, the
// one of smaller magnitude (at a depth edge one side jumps, the other still follows the
// receiver's own surface); 0 where both neighbours are empty.
float affine_slope(ivec2 p, ivec2 axis, float a) {
    float ahead = depth0(p + axis);
    float behind = depth0(p - axis);
    float fa = affine(ahead) - a;
    float fb = a - affine(behind);
    if (!isinf(ahead) && !isinf(behind)) return abs(fa) < abs(fb) ? fa : fb;
    if (!isinf(ahead)) return fa;
    if (!isinf(behind)) return fb;
    return 0.0;
}

// The receiver's tangent plane as seen in the depth buffer: affine depth at the receiver's
// pixel centre and its screen gradient per pixel. Exact on a plane; on a curved surface the
// local fit.
struct ReceiverPlane {
    vec2 centre_px;
    float affine_depth;
    vec2 gradient;
};

// How far (relative to the receiver's depth) the stored depth at a sample's pixel may be from
// the receiver's plane for the sample to be judged against that plane. Above the f32 error of
// a plane's depths (~1e-6) and a curved surface's deviation from its tangent plane within a
// few pixels; below any real step (the peel separates layers by 1e-4 relative, a box on a
// floor stands out by far more).
const float OWN_PLANE_TOLERANCE = 1e-3;

// The range check and bias shared by every depth test: the occlusion of a point that lies
// `delta` behind the entry of the solid holding it, ignoring deltas up to `eps`.
float range_occlusion(float delta, float eps, float radius) {
    return delta <= eps ? 0.0 : 1.0 - smoothstep(2.0 * radius, 4.0 * radius, delta);
}

// A point's depth as judged at the centre of its pixel q. The point is looked up at the centre
// of the pixel it projects into, up to half a pixel from where it really is. On a sloped surface
// that shift alone changes the depth comparison by half a pixel's worth of slope, which is
// enough to put both points of a pair that lie close to the receiver's own surface inside it (a
// flat wall would darken). So where the stored depth at that pixel is the receiver's own plane,
// the point's depth is moved by the plane's depth difference between its exact position and the
// pixel centre: judged against its own plane the test is then exact, and every other surface is
// judged as stored. `at_sample` is the plane's depth at the point's exact position.
float depth_at_centre(float ds, ivec2 q, vec2 f, float first, float d, ReceiverPlane plane,
                      out float at_sample) {
    float at_centre = from_affine(plane.affine_depth + dot(plane.gradient, vec2(q) + 0.5 - plane.centre_px));
    at_sample = from_affine(plane.affine_depth + dot(plane.gradient, f - plane.centre_px));
    float stored = is_empty_depth(first) ? 1.0 / 0.0 : linear_depth(first);
    bool own_plane = abs(stored - at_centre) <= OWN_PLANE_TOLERANCE * d && !isinf(at_sample);
    return own_plane ? ds + (stored - at_sample) : ds;
}

// Occlusion of one sample point s (view space), projecting to fractional pixel f, for a
// receiver at view depth d; `below` says whether s lies behind the receiver's plane.
//
// The layers' free space counts only where the receiver could see it: where they call s free
// and the single-layer rule (everything behind layer 0 is solid) does not, the single-layer
// answer stands when s lies below the receiver's plane (it balances its partner, and free space
// behind a receiver thinner than R is below its horizon anyway), or when the matter in front of
// s ends behind the receiver's depth (the segment from the receiver to s crosses it there).
float sample_occlusion(vec3 s, vec2 f, float d, float radius, ReceiverPlane plane, out bool below) {
    below = false;
    float ds = -s.z;
    // Behind the camera (perspective): in front of every surface, never occluded.
    if (ds <= 0.0) return 0.0;
    ivec2 q = ivec2(floor(f));
    float first = stored_depth(0, q);
    float at_sample;
    ds = depth_at_centre(ds, q, f, first, d, plane, at_sample);
    below = !isinf(at_sample) && -s.z > at_sample;
    // f32 rounding of the depths (a few ulps; 1e-5 relative is ample) and the configured bias.
    float eps = 1e-5 * ds + max(ao.bias, 0.0) * radius;
    float entry, closed_exit;
    if (solid_entry(q, first, ds, entry, closed_exit)) return range_occlusion(ds - entry, eps, radius);
    bool hidden = below || closed_exit > d;
    bool behind_first = !is_empty_depth(first) && linear_depth(first) <= ds;
    return hidden && behind_first ? range_occlusion(ds - linear_depth(first), eps, radius) : 0.0;
}

// Occlusion of the midpoint m of the segment from the receiver to a sample above its plane:
// when matter holds m, the sample is hidden from the receiver however free its own point is
// (occupancy alone counts a thin occluder by its volume, not by its shadow). Only the first
// interval at m's pixel is read (layers 0 and 1, fixed bindings: no layer walk). m counts only
// deeper inside than the receiver's plane's depth change over two pixels: the lookup at the
// pixel centre, on a surface that may curve away from that plane, cannot tell nearer points.
float midpoint_occlusion(vec3 m, float d, float radius, ReceiverPlane plane) {
    float ds = -m.z;
    if (ds <= 0.0) return 0.0;
    vec2 f = project_px(m);
    ivec2 q = ivec2(floor(f));
    float first = stored_depth(0, q);
    if (is_empty_depth(first)) return 0.0;
    float at_sample;
    ds = depth_at_centre(ds, q, f, first, d, plane, at_sample);
    float entry = linear_depth(first);
    if (ds < entry) return 0.0;
    // Layer 1's binding holds layer 0 when there is one layer (a single-layer tile's deeper
    // layers are known empty).
    float next = ao.layer_count > 1 ? stored_depth(1, q) : 1.0 / 0.0;
    bool peeled_exit = !is_empty_depth(next) && !is_front_facing(next);
    float exit_depth = peeled_exit ? linear_depth(next) : entry + ao.thickness_world;
    if (ds > exit_depth) return 0.0;
    // d(depth) / d(affine depth) is depth^2 in perspective, 1 in orthographic.
    float two_px = isinf(at_sample) ? 0.0
                 : 2.0 * (orthographic() ? 1.0 : at_sample * at_sample) * (abs(plane.gradient.x) + abs(plane.gradient.y));
    return range_occlusion(ds - entry, 1e-5 * ds + max(ao.bias, 0.0) * radius + two_px, radius);
}

// Whether a view-space point s, projecting to fractional pixel f, lies inside the G-buffer (the
// image and its guard band; points behind a perspective camera count as on screen:
// sample_occlusion treats them as unoccluded, which they are). The caller projects once for
// this test and the lookup.
bool on_screen(vec3 s, vec2 f) {
    if (-s.z <= 0.0) return true;
    vec2 g = f + vec2(ao.gbuffer_origin_px);
    return all(greaterThanEqual(g, vec2(0.0))) && all(lessThan(g, vec2(ao.gbuffer_size_px)));
}

void main() {
    ivec2 p = ao_pixel();
    vec3 position;
    float depth;
    if (!load_receiver(p, position, depth)) return;

    // The sphere is also clamped to half the image's smaller side: beyond that most of it lies
    // off screen, where the layers say nothing (see on_screen below).
    float radius_px_cap = min(ao.radius_px_max, 0.5 * float(min(ao.size_px.x, ao.size_px.y)));
    float radius = min(receiver_radius_world(px_per_world(depth)), radius_px_cap / max(px_per_world(depth), 1e-30));
    // Below a pixel the sphere cannot be resolved: nothing to find (early out).
    if (radius * px_per_world(depth) < 1.0) {
        store_ao(p, 1.0);
        return;
    }
    // The plane fit's four neighbour fetches are cheap beside the samples: reading them from a
    // workgroup tile in shared memory (100 fetches per 64 pixels) or from two textureGathers
    // was measured no faster on lavapipe (process CPU time over the floor's, cornell and
    // spheres, K = 1 and 4, low and high, 160 x 120: 1.46 to 1.51 and 1.41 to 1.42, against
    // 1.43 to 1.45 with the fetches).
    ReceiverPlane plane;
    plane.centre_px = vec2(p) + 0.5;
    plane.affine_depth = affine(depth);
    plane.gradient = vec2(affine_slope(p, ivec2(1, 0), plane.affine_depth),
                          affine_slope(p, ivec2(0, 1), plane.affine_depth));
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

    // The midpoint test needs matter of known thickness: with one layer "behind layer 0" is the
    // camera's shadow, not matter. "K > 1" is the peel's: a single-layer tile of a deeper peel
    // (deeper_layers_empty) must read like the whole-image kernel (src/ao/tile_classify.rs).
    bool visibility = ao.layer_count > 1 || ao.deeper_layers_empty != 0;
    // ceil(directions / 2) pairs: an odd count is rounded up so that every sample has its
    // antithetic partner.
    int pairs = max((receiver_directions(px_per_world(depth)) + 1) / 2, 1);
    float visible = 0.0;
    int used = 0;
    // A do-while (pairs >= 1): llvmpipe runs a `for` loop's body once more after its test at
    // the top has sent every lane out, a whole pair's work (see solid_entry in
    // include/ao_common.glsl for the measurement).
    int i = 0;
    do {
        // Spherical Fibonacci direction i of `pairs` over one hemisphere (z > 0): with their
        // antithetic partners the 2 x pairs points cover the whole sphere evenly, where a
        // whole-sphere set would put partners next to other points of the set.
        float z = 1.0 - (float(i) + 0.5) / float(pairs);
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
        // A point off screen says nothing (the layers do not reach there), and counting it as
        // unoccluded would brighten every pair it belongs to: such pairs are left out. With a
        // radius larger than the screen most pairs are, and the estimate rests on the rest.
        vec3 ahead = position + offset;
        vec3 behind = position - offset;
        vec2 ahead_px = project_px(ahead);
        vec2 behind_px = project_px(behind);
        if (!on_screen(ahead, ahead_px) || !on_screen(behind, behind_px)) continue;
        bool ahead_below, behind_below;
        float occlusion_ahead = sample_occlusion(ahead, ahead_px, depth, radius, plane, ahead_below);
        float occlusion_behind = sample_occlusion(behind, behind_px, depth, radius, plane, behind_below);
        if (visibility) {
            // One midpoint per pair, for its point above the receiver's plane.
            bool test_ahead = !ahead_below;
            vec3 midpoint = position + 0.5 * (test_ahead ? offset : -offset);
            float hidden = midpoint_occlusion(midpoint, depth, radius, plane);
            occlusion_ahead = test_ahead ? max(occlusion_ahead, hidden) : occlusion_ahead;
            occlusion_behind = test_ahead ? occlusion_behind : max(occlusion_behind, hidden);
        }
        float pair_occlusion = occlusion_ahead + occlusion_behind;
        visible += clamp(2.0 - pair_occlusion, 0.0, 1.0);
        ++used;
    } while (++i < pairs);
    // No pair on screen: nothing is known, and AO 1 (no occlusion found) is the safe answer.
    store_ao(p, used > 0 ? visible / float(used) : 1.0);
}
