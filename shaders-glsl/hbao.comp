#version 460
// Horizon-based AO (Bavoil & Sainz 2008), in the cosine-weighted form so that it estimates the
// reference's k_A (DESIGN.md §2).
//
// Per pixel, `directions` screen-space directions (rotated by per-pixel noise) are marched in
// `steps` equal screen steps (with a per-pixel start offset) out to the projected radius. Each
// sample's elevation h above the receiver's tangent plane (sin h = dot(S - P, n) / |S - P|) is
// a horizon candidate; whenever it rises above the running horizon h_max (which starts at the
// angle bias), the direction's occlusion grows by W(r) (sin^2 h - sin^2 h_max), with
// W(r) = 1 - r^2 / R^2. sin^2 rather than classic HBAO's sin: the cosine-weighted solid angle
// below elevation h of one azimuth is sin^2 h (the uniform one, k_U, would be sin h).
// k_A = 1 - mean over directions of the occlusion.
//
// Multi-layer rule: a sample pixel q holds solid intervals along its view ray (front face to
// exit layer, or to front face + thickness; include/ao_common.glsl next_solid_interval). Each
// interval's entry point S_in is a horizon candidate; the interval covers the elevations from
// its exit point's up to its entry's. Raising the horizon to h_in claims that every direction
// between h_max and h_in is blocked, which holds only when the interval reaches down to the
// current horizon (h_exit <= h_max). An interval that floats above it (a slab with free space
// behind it) leaves a gap the single horizon cannot represent, so it is not an occluder: this
// is what removes the halo on a wall behind a floating object. With one layer and infinite
// thickness the exit is the view ray's far end, which lies below the horizon whenever the
// normal faces the camera, so the rule reduces to classic HBAO.
//
// Cost: directions x steps pixel visits, each fetching layers until one lies behind the
// radius; a pixel whose view ray misses the radius sphere fetches nothing.
#define AO_USES_NORMALS
#include "ao_common.glsl"

// Samples closer than this to the receiver's pixel only see its own depth rounding and normal
// interpolation (the first one or two neighbours).
const float START_PX = 1.5;
// Steps are at least this far apart: when the projected radius is small, fewer steps, not
// repeated fetches of the same texel.
const float MIN_STEP_PX = 1.0;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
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

    float rotation = pixel_noise(p, 0u);
    float jitter = pixel_noise2(p, 1u);
    // Dithered step count: a fractional number of MIN_STEP_PX steps fits between START_PX and
    // the radius; the noise turns the fraction into a probability, so the mean step count
    // varies smoothly with the projected radius instead of banding.
    float span_px = max(radius_px - START_PX, 0.0);
    int steps = clamp(int(floor(span_px / MIN_STEP_PX + pixel_noise(p, 2u))), 1, max(ao.steps, 1));
    float step_px = span_px / float(steps);
    float sin_bias = sin(clamp(ao.bias, 0.0, 0.5 * PI - 1e-3));
    vec2 pc = vec2(p) + 0.5;

    int dirs = max(ao.directions, 1);
    float occlusion = 0.0;
    for (int i = 0; i < dirs; ++i) {
        float angle_rad = 2.0 * PI * (float(i) + rotation) / float(dirs);
        vec2 dir_px = vec2(cos(angle_rad), sin(angle_rad));
        float sin_horizon = sin_bias;
        float dir_occlusion = 0.0;
        for (int j = 0; j < steps; ++j) {
            vec2 qc_raw = pc + dir_px * (START_PX + step_px * (float(j) + jitter));
            ivec2 q = ivec2(floor(qc_raw));
            if (q == p) continue;
            if (!inside(q, ao.size_px)) break;
            vec2 qc = vec2(q) + 0.5;
            vec3 origin, axis;
            vec2 chord_depth;
            if (!view_ray_sphere(qc, position, radius_world, origin, axis, chord_depth)) continue;
            int k = 0;
            float entry_depth, exit_depth;
            bool exit_peeled;
            while (next_solid_interval(q, k, entry_depth, exit_depth, exit_peeled)) {
                // Intervals come front to back: once one starts behind the sphere, so do the rest.
                if (entry_depth > chord_depth.y) break;
                // The entry point must lie inside the radius (HBAO's horizon is a visible point).
                if (entry_depth < chord_depth.x) continue;
                vec3 to_entry = origin + entry_depth * axis - position;
                float r2 = dot(to_entry, to_entry);
                if (!(r2 > 0.0)) continue;
                float sin_entry = dot(to_entry, n) * inversesqrt(r2);
                if (!(sin_entry > sin_horizon)) continue;
                // The exit's elevation; an infinite exit is the view ray's far end, direction axis.
                vec3 to_exit = isinf(exit_depth) ? axis : origin + exit_depth * axis - position;
                float exit_len = length(to_exit);
                float sin_exit = exit_len > 0.0 ? dot(to_exit, n) / exit_len : sin_entry;
                // Floating above the horizon: free space lies between it and the horizon.
                if (sin_exit > sin_horizon) continue;
                float falloff = 1.0 - r2 / radius2_world;
                dir_occlusion += falloff * (sin_entry * sin_entry - sin_horizon * sin_horizon);
                sin_horizon = sin_entry;
            }
        }
        occlusion += dir_occlusion;
    }
    store_ao(p, 1.0 - occlusion / float(dirs));
}
