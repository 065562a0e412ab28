#version 460
// Horizon-based AO (Bavoil & Sainz 2008).
//
// Per pixel, `directions` screen directions (rotated by per-pixel noise) are marched in `steps`
// equal screen steps (with a per-pixel start offset) out to the projected radius. A direction
// defines a slice: the plane through P that holds the view vector v and the screen direction
// (for perspective, the plane through the eye and the screen line). In it, elevations are
// measured from the view plane (perpendicular to v) towards v: the tangent plane is at the
// tangent angle t (from the normal), and every sample at an elevation h above the running
// horizon (which starts at t + bias) raises it, adding W(r) (sin h - sin h_prev) to the
// direction's occlusion, W(r) = 1 - r^2 / R^2. This is HBAO's integral, the occluded solid
// angle over the hemisphere above the tangent plane (1/2pi) Int (sin h - sin t) W dphi: the
// uniformly weighted k_U of the seed material, not the cosine-weighted k_A of the reference
// (gtao.comp estimates that one), and the falloff darkens less than the reference's hard cut
// at R; both make HBAO brighter than the reference. k = 1 - sum occlusion / sum (1 - sin t):
// the denominator is each direction's whole hemisphere, so that an unoccluded surface is
// exactly 1 whatever the direction count.
//
// Multi-layer rule: a sample pixel q holds solid intervals along its view ray (front face to
// exit layer, or to front face + thickness; include/ao_common.glsl next_solid_interval),
// clipped to the radius sphere around P (only matter within R occludes). Along a view ray the
// elevation falls with depth, so an interval covers the elevations from its far end's up to
// its near end's, and its near end (the front-facing entry point, where it is inside the
// radius) is the horizon candidate. Raising the horizon to it claims that every direction
// between the old horizon and it is blocked; that holds only when the interval reaches down to
// the horizon (far-end elevation <= horizon). An interval that floats above it (a slab with free
// space behind it) does not block those directions, so it does not raise the horizon: this is
// what removes the halo on a wall behind a floating object. A single horizon cannot hold such a
// band, so each direction also keeps one floating band (the union of the overlapping ones, or
// the one that occludes most), added at the end or merged into the horizon once that reaches
// it. With one layer and infinite thickness every interval reaches down below the horizon:
// classic HBAO. Behind a surface seen outside the radius only a peeled exit (or an open surface
// with nothing behind it) is evidence of matter, as in gtao.comp.
//
// Cost: directions x steps pixel visits, each fetching layers until one lies behind the
// radius; a pixel whose view ray misses the radius sphere fetches nothing.
#define AO_USES_NORMALS
#include "ao_common.glsl"
#include "tiles.glsl"

// The first sample is the nearest neighbour: closer ones would only fetch the receiver itself.
const float START_PX = 1.0;
// Steps are at least this far apart (in the mean) when the projected radius is small: fewer
// steps, not repeated fetches of the same texel.
const float MIN_STEP_PX = 1.0;

void main() {
    ivec2 p = ao_pixel();
    vec3 position;
    float depth;
    if (!load_receiver(p, position, depth)) return;
    vec3 n = load_normal(p, position);

    float px_per_unit = px_per_world(depth);
    float radius_px = min(ao.radius_world * px_per_unit, ao.radius_px_max);
    // Below a pixel nothing can be resolved; also catches NaN from a degenerate projection.
    if (!(radius_px >= 1.0) || any(isnan(n))) {
        store_ao(p, 1.0);
        return;
    }
    // The pixel clamp shrinks the world radius too, so the falloff ends where sampling ends.
    float radius_world = radius_px / px_per_unit;
    float radius2_world = radius_world * radius_world;
    // Towards the eye: perspective -P, orthographic +Z (as load_normal).
    vec3 v = ao.half_extent_const.y > 0.0 ? vec3(0.0, 0.0, 1.0) : normalize(-position);

    float rotation = pixel_noise(p, 0u);
    float jitter = pixel_noise2(p, 1u);
    // Dithered step count: a fractional number of MIN_STEP_PX steps fits between START_PX and
    // the radius; the noise turns the fraction into a probability, so the mean step count
    // varies smoothly with the projected radius instead of banding.
    float span_px = max(radius_px - START_PX, 0.0);
    int steps = clamp(int(floor(span_px / MIN_STEP_PX + pixel_noise(p, 2u))), 1, max(ao.steps, 1));
    float step_px = span_px / float(steps);
    float bias_rad = clamp(ao.bias, 0.0, 0.5 * PI);
    vec2 pc = vec2(p) + 0.5;

    int dirs = max(ao.directions, 1);
    float occlusion = 0.0;
    float hemisphere = 0.0;
    for (int i = 0; i < dirs; ++i) {
        float angle_rad = 2.0 * PI * (float(i) + rotation) / float(dirs);
        vec2 dir_px = vec2(cos(angle_rad), sin(angle_rad));
        // Slice basis (as gtao.comp): v and e, the unit vector in the slice perpendicular to v
        // towards dir_px. Elevation from the view plane: sin = dot(dir, v).
        vec3 along = view_position(pc + dir_px, depth) - position;
        vec3 e = normalize(along - dot(along, v) * v);
        // Tangent angle: the tangent plane's elevation in the slice, in [-pi/2, pi/2].
        float tangent_rad = -atan(dot(n, e), max(dot(n, v), 0.0));
        hemisphere += 1.0 - sin(tangent_rad);
        // Horizon and bands in sin(elevation), the measure of the integral.
        float horizon_sin = sin(min(tangent_rad + bias_rad, 0.5 * PI));
        float dir_occlusion = 0.0;
        // The floating band: [band.x, band.y] with falloff band.z; empty while y <= x.
        vec3 band = vec3(0.0);
        for (int j = 0; j < steps; ++j) {
            vec2 qc_raw = pc + dir_px * (START_PX + step_px * (float(j) + jitter));
            ivec2 q = ivec2(floor(qc_raw));
            if (q == p) continue;
            if (!inside(q, ao.size_px)) break;
            vec3 origin, axis;
            vec2 chord_depth;
            if (!view_ray_sphere(vec2(q) + 0.5, position, radius_world, origin, axis, chord_depth)) continue;
            // The sample's own slice (see gtao.comp): the pixel centre is off the slice line,
            // its view ray is not; elevations are carried over as offsets from that slice's
            // own tangent angle, which keeps a sample on the tangent plane exactly on it.
            vec3 beside = origin + depth * axis - position;
            vec3 e_own = beside - dot(beside, v) * v;
            float e_own_len = length(e_own);
            if (!(e_own_len > 0.0)) continue;
            e_own /= e_own_len;
            float tangent_own = -atan(dot(n, e_own), max(dot(n, v), 0.0));
            int k = 0;
            float entry_depth, exit_depth;
            int exit_kind;
            while (next_solid_interval(q, k, entry_depth, exit_depth, exit_kind)) {
                // Intervals come front to back: once one starts behind the sphere, so do the rest.
                if (entry_depth >= chord_depth.y) break;
                if (exit_kind == EXIT_UNKNOWN && entry_depth < chord_depth.x) continue;
                float near_depth = max(entry_depth, chord_depth.x);
                float far_depth = min(exit_depth, chord_depth.y);
                if (!(far_depth > near_depth)) continue;
                vec3 to_near = origin + near_depth * axis - position;
                vec3 to_far = origin + far_depth * axis - position;
                float near_rad = atan(dot(to_near, v), max(dot(to_near, e_own), 0.0)) - tangent_own;
                float far_rad = atan(dot(to_far, v), max(dot(to_far, e_own), 0.0)) - tangent_own;
                // Elevations of the band's ends in this slice, below the tangent plane cut off.
                float top_sin = sin(clamp(tangent_rad + max(near_rad, far_rad), tangent_rad, 0.5 * PI));
                float bottom_sin = sin(clamp(tangent_rad + min(near_rad, far_rad), tangent_rad, 0.5 * PI));
                if (!(top_sin > horizon_sin)) continue;
                // The falloff of the interval's closest point to P (the chord's midpoint clamped
                // to it): a band clipped by the sphere ends on it, where W = 0, but its matter
                // is nearer.
                float closest_depth = clamp(0.5 * (chord_depth.x + chord_depth.y), near_depth, far_depth);
                vec3 to_closest = origin + closest_depth * axis - position;
                float falloff = max(1.0 - dot(to_closest, to_closest) / radius2_world, 0.0);
                if (bottom_sin <= horizon_sin) {
                    // Reaches down to the horizon: it rises (classic HBAO).
                    dir_occlusion += falloff * (top_sin - horizon_sin);
                    horizon_sin = top_sin;
                    // A floating band the horizon now reaches joins it.
                    if (band.y > band.x && band.x <= horizon_sin) {
                        dir_occlusion += band.z * max(band.y - horizon_sin, 0.0);
                        horizon_sin = max(horizon_sin, band.y);
                        band = vec3(0.0);
                    }
                } else if (!(band.y > band.x)) {
                    band = vec3(bottom_sin, top_sin, falloff);
                } else if (bottom_sin <= band.y && top_sin >= band.x) {
                    // Overlapping the current band: their union.
                    band = vec3(min(band.x, bottom_sin), max(band.y, top_sin), max(band.z, falloff));
                } else if (falloff * (top_sin - bottom_sin) > band.z * (band.y - band.x)) {
                    // Disjoint from it: keep the one that occludes more.
                    band = vec3(bottom_sin, top_sin, falloff);
                }
            }
        }
        if (band.y > band.x) dir_occlusion += band.z * max(band.y - max(band.x, horizon_sin), 0.0);
        occlusion += dir_occlusion;
    }
    store_ao(p, hemisphere > 1e-6 ? 1.0 - occlusion / hemisphere : 1.0);
}
