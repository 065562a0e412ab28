// Horizon-based AO (Bavoil & Sainz 2008), cosine-weighted, with a visibility bitmask per
// direction.
//
// Per pixel, `directions` screen directions over the full circle (rotated by per-pixel noise)
// are marched one way in `steps` equal screen steps (with a per-pixel start offset) out to the
// projected radius. A direction defines a half slice: the half plane through P that holds the
// view vector v and the screen direction (for perspective, through the eye and the screen
// line). In it, elevations are measured from the view plane (perpendicular to v) towards v, and
// the tangent plane lies at the tangent angle t. The horizon occludes the directions between t
// and its elevation h.
//
// The quantity is the reference's cosine-weighted k_A, not the uniformly
// weighted k_U of the classic (sin h - sin t) form: each half slice's directions are
// measured with the cosine-weighted slice integral of gtao.comp (cosine_measure below), and a
// direction counts with its projected normal's length, so that without falloff the estimate
// is GTAO's. Measured at the benchmark size (160x120, high, reference 1024 rays), both forms
// read brighter than the reference (cornell K=4 RMSE 0.072 with k_U and the old horizon, 0.081
// with k_A and the same horizon: the falloff below removes more of what the cosine weight puts
// near the normal), but k_A is the quantity the error is reported against, and with the
// falloff removed this kernel matches gtao.comp to 1e-3 RMSE on halo, thin and cornell, so the
// remaining error is the falloff's, by design.
//
// Falloff: a sample's occlusion is weighted by HBAO's attenuation W(r) (r: distance from P to
// the sample's matter), which hides the hard edge where an occluder leaves the radius. Its
// shape is HBAO's quadratic, W = (R^2 - r^2) / (R^2 - r0^2) clamped to [0, 1], over the outer
// `falloff_fraction` of the radius (r0 = (1 - falloff_fraction) R; 1 is the classic
// 1 - r^2 / R^2). The reference cuts hard at R, so W makes HBAO brighter than the reference
// wherever occluders sit near R; the classic form darkened halo's wall behind the slab (matter
// 0.6-0.8 from it, R = 0.8) by at most 0.44 of the reference's occlusion, so the default band is
// a tenth of R (src/ao/hbao.rs FALLOFF_FRACTION); gtao.comp has no falloff.
//
// Multi-layer rule: a sample pixel q holds solid intervals along its view ray (front face to
// exit layer, or to front face + thickness; the solid-interval rule of include/ao_common.glsl),
// clipped to the radius sphere around P (only matter within R occludes). Along a view ray the
// elevation falls with depth, so an interval covers the band of elevations from its far end's up
// to its near end's, and only that band: a slab with free space behind it blocks its own
// angles, not everything below it down to the tangent plane. The half slice's hemisphere is
// cut into 32 sectors of equal cosine-weighted measure (a bitmask, Therrien et al. 2023, as in
// gtao.comp); a band marks the sectors whose centre it holds, and adds W(r) times the measure
// of the sectors it is the first to mark. Samples are visited from P outwards, so with one
// layer and infinite thickness (every band reaches down to the tangent plane) this is classic
// HBAO's sum of W(r_i) times each rise of the horizon. A single running horizon (the previous
// version of this kernel, with one extra floating band) lost the bands it could not hold:
// halo K=4 RMSE 0.0200 against 0.0129 with the bitmask, both without falloff. Behind a surface
// seen outside the radius only a peeled exit (or an open surface with nothing behind it) is
// evidence of matter, as in gtao.comp. Occlusion within `bias` radians of the tangent plane is
// ignored (depth rounding and interpolated normals live there).
//
// Cost: directions x steps pixel visits, each fetching layers until one lies behind the
// radius; a pixel whose view ray misses the radius sphere fetches nothing. On lavapipe every
// branch runs on all eight SIMD lanes and a loop runs until its last lane is done, so the
// per-step work is shaped for that: layer 0 is fetched with a constant index (stored_depth with
// a variable layer is a switch that runs all eight fetches), the deeper layers in one loop with
// a single fetch and a single band per pass, and the band ends need one fast_atan2 each and no
// cos (band_end_sectors). Measured in process CPU time against the fetch floor (160x120, 20
// frames, cornell / halo / thin x low / high x K = 1 / 4, geometric mean): 2.7x before, 2.3x
// with the closed form and fast_atan2 alone, 1.5x with the single-fetch layer loop, 1.2x with
// layer 0 taken out of it; the output was the same to 1e-7.
#define AO_USES_NORMALS
#include "ao_common.glsl"
#include "tiles.glsl"
#include "fast_math.glsl"
#ifdef AO_BENT_NORMALS
#include "directional.glsl"
#endif

// The first sample is the nearest neighbour: closer ones would only fetch the receiver itself.
const float START_PX = 1.0;
// Steps are at least this far apart (in the mean) when the projected radius is small: fewer
// steps, not repeated fetches of the same texel.
const float MIN_STEP_PX = 1.0;

// The cosine-weighted measure of one half slice's directions between the tangent plane (at
// view-plane elevation t) and elevation t + delta (a horizon), for 0 <= delta <= pi/2 - t: the
// integral of cos(theta - gamma) sin(theta) over theta from v, from pi/2 - t - delta to pi/2
// - t, with gamma = -t the projected normal's angle from v (as gtao.comp's slice_integral).
// In closed form
//     M(delta) = cos(t) sin(delta)^2 / 2 - sin(t) (2 delta - sin(2 delta)) / 4,
// zero at the tangent plane, M(pi/2 - t) = cos(t) / 2 - sin(t) (pi - 2t) / 4 at v (summed over
// the two half slices of one slice, gtao's cos(gamma) + gamma sin(gamma)), and increasing in
// between, so sectors of equal measure keep the order of the elevations. sin(delta)^2 and
// sin(2 delta) come from the direction vector itself and only the linear term needs the angle,
// from fast_atan2 (the form this replaced took a cos per band end and an atan per step and per
// band end).
//
// `band_end_sectors` returns M(delta) in sectors (scaled so that M(pi/2 - t) is SECTORS) for the
// point `w` = (along e_own, along v) of the sample's own slice, whose tangent direction there is
// `tangent_own` (not normalised; delta is the angle from it to w). `coeff` holds
// (cos(t) / 2, sin(t) / 4) in sectors per unit measure; below the tangent plane it is 0, above v
// `full_sectors`. A NaN w gives 0 (fast_atan2 returns 0), which no band passes.
float band_end_sectors(vec2 w, vec2 tangent_own, vec2 coeff, float delta_max_rad, float full_sectors) {
    float c = dot(tangent_own, w);
    float s = tangent_own.x * w.y - tangent_own.y * w.x;
    float delta_rad = fast_atan2(s, c);
    float r2 = c * c + s * s;
    float sectors = (coeff.x * s * s + 2.0 * coeff.y * s * c) / r2 - 2.0 * coeff.y * delta_rad;
    return delta_rad <= 0.0 ? 0.0 : (delta_rad >= delta_max_rad ? full_sectors : sectors);
}

#ifdef AO_BENT_NORMALS
// The inverse of the sector scale: the angle delta from the tangent plane at which the
// cosine-weighted measure M(delta) (band_end_sectors) reaches the fraction `f` of the half
// slice's `open_measure`, for the tangent direction (cos t, sin t). M has no closed-form
// inverse; two Newton steps (M' = sin(delta) cos(delta + t)) from asin(sqrt(f)) scaled to
// delta_max, exact for t = 0, land within 0.8 degrees of it at any t and f (0.02 degrees with
// three), well inside a sector's 5.6 degrees.
float sector_delta(float f, vec2 tangent_dir, float delta_max_rad, float open_measure) {
    if (!(f > 0.0)) return 0.0;
    if (f >= 1.0) return delta_max_rad;
    float target = f * open_measure;
    float d = delta_max_rad * asin(sqrt(f)) / (0.5 * PI);
    for (int it = 0; it < 2; ++it) {
        float sd = sin(d);
        float cd = cos(d);
        float m = 0.5 * tangent_dir.x * sd * sd - 0.25 * tangent_dir.y * (2.0 * d - 2.0 * sd * cd);
        float slope = sd * (cd * tangent_dir.x - sd * tangent_dir.y);
        d = clamp(d - (m - target) / max(slope, 1e-6), 0.0, delta_max_rad);
    }
    return d;
}
#endif

// One solid interval [entry_depth, exit_depth] along a sample's view ray (origin + d axis):
// clipped to the radius sphere's chord, it blocks the band of elevations between its ends; the
// band marks the sectors whose centre it holds and adds W(r) times the count of those it is
// the first to mark.
void add_band(float entry_depth, float exit_depth, int exit_kind, vec2 chord_depth, vec3 origin, vec3 axis,
              vec3 position, vec3 v, vec3 e_own, vec2 tangent_own, vec2 coeff, float delta_max_rad,
              float full_sectors, float bias_sectors, float radius2_world, float falloff_band2_world,
              inout uint marked, inout float weighted_sectors
#ifdef AO_SSDO
              , vec3 face_light, inout vec3 bounce_sectors
#endif
              ) {
    // Behind a surface seen outside the radius only a peeled or open exit is evidence of matter.
    if (exit_kind == EXIT_UNKNOWN && entry_depth < chord_depth.x) return;
    float near_depth = max(entry_depth, chord_depth.x);
    float far_depth = min(exit_depth, chord_depth.y);
    if (!(far_depth > near_depth)) return;
    vec3 to_near = origin + near_depth * axis - position;
    vec3 to_far = origin + far_depth * axis - position;
    // The band's ends in this half slice, below the tangent plane cut off, in sectors.
    float near_sectors = band_end_sectors(vec2(max(dot(to_near, e_own), 0.0), dot(to_near, v)), tangent_own, coeff,
                                          delta_max_rad, full_sectors);
    float far_sectors = band_end_sectors(vec2(max(dot(to_far, e_own), 0.0), dot(to_far, v)), tangent_own, coeff,
                                         delta_max_rad, full_sectors);
    float hi = max(near_sectors, far_sectors);
    float lo = max(min(near_sectors, far_sectors), bias_sectors);
    // Also false for NaN.
    if (!(hi > lo)) return;
    // A sector is marked when its centre lies in the band (unbiased rounding).
    uint fresh = sector_bits(int(floor(lo + 0.5)), int(floor(hi + 0.5))) & ~marked;
    marked |= fresh;
    // The falloff of the interval's closest point to P (the chord's midpoint clamped to it): a
    // band clipped by the sphere ends on it, where W = 0, but its matter is nearer.
    float closest_depth = clamp(0.5 * (chord_depth.x + chord_depth.y), near_depth, far_depth);
    vec3 to_closest = origin + closest_depth * axis - position;
    float falloff = falloff_band2_world > 0.0
                        ? clamp((radius2_world - dot(to_closest, to_closest)) / falloff_band2_world, 0.0, 1.0)
                        : 1.0;
    weighted_sectors += falloff * float(bitCount(fresh));
#ifdef AO_SSDO
    // The bounce follows the reference's hard cut at R: no falloff.
    bounce_sectors += float(bitCount(fresh)) * face_light;
#endif
}

void main() {
    ivec2 p = ao_pixel();
    vec3 position;
    float depth;
    if (!load_receiver(p, position, depth)) {
#ifdef AO_BENT_NORMALS
        if (inside(p, ao.size_px)) store_directional_sky(p);
#endif
        return;
    }
    vec3 n = load_normal(p, position);

    float px_per_unit = px_per_world(depth);
    float radius_px = min(receiver_radius_world(px_per_unit) * px_per_unit, ao.radius_px_max);
    // Below a pixel nothing can be resolved; also catches NaN from a degenerate projection.
    if (!(radius_px >= 1.0) || any(isnan(n))) {
        store_ao(p, 1.0);
#ifdef AO_BENT_NORMALS
        store_directional_open(p, n);
#endif
        return;
    }
    // The pixel clamp shrinks the world radius too, so the falloff ends where sampling ends.
    float radius_world = radius_px / px_per_unit;
    float radius2_world = radius_world * radius_world;
    // W(r) = (R^2 - r^2) / (R^2 - r0^2), clamped to [0, 1], with r0 = (1 - falloff_fraction) R:
    // 1 inside r0, the classic 1 - r^2 / R^2 for falloff_fraction = 1.
    float start = 1.0 - clamp(ao.falloff_fraction, 0.0, 1.0);
    float falloff_band2_world = radius2_world * (1.0 - start * start);
    // Towards the eye: perspective -P, orthographic +Z (as load_normal).
    vec3 v = ao.half_extent_const.y > 0.0 ? vec3(0.0, 0.0, 1.0) : normalize(-position);
    float n_dot_v = max(dot(n, v), 0.0);

    float rotation = pixel_noise(p, 0u);
    float jitter = pixel_noise2(p, 1u);
    // Dithered step count: a fractional number of MIN_STEP_PX steps fits between START_PX and
    // the radius; the noise turns the fraction into a probability, so the mean step count
    // varies smoothly with the projected radius instead of banding.
    float span_px = max(radius_px - START_PX, 0.0);
    int steps = clamp(int(floor(span_px / MIN_STEP_PX + pixel_noise(p, 2u))), 1, receiver_steps(px_per_unit));
    float step_px = span_px / float(steps);
    float bias_rad = clamp(ao.bias, 0.0, 0.5 * PI);
    // M(bias) needs these; the bias is the same for every direction.
    float sin_bias = sin(bias_rad);
    float sin_2bias = sin(2.0 * bias_rad);
    vec2 pc = vec2(p) + 0.5;

    int dirs = receiver_directions(px_per_unit);
    float occlusion = 0.0;
    float hemisphere = 0.0;
#ifdef AO_BENT_NORMALS
    // Over the unmarked sectors: Integral w cos dw, and their measure (without HBAO's falloff,
    // which weighs k_A alone: the directional outputs follow the bitmask, the reference's hard
    // cut at R).
    vec3 bent_sum = vec3(0.0);
    vec3 bent_open = vec3(0.0);
    float free_sum = 0.0;
#endif
#ifdef AO_SSDO
    float gradient_visible = 0.0;
    float gradient_open = 0.0;
    vec3 bounce_sum = vec3(0.0);
#endif
    // The three loops are do-while loops (each runs at least once): llvmpipe runs a `for`
    // loop's body once more after its test has sent every lane out (solid_entry in
    // include/ao_common.glsl).
    int i = 0;
    do {
        float angle_rad = 2.0 * PI * (float(i) + rotation) / float(dirs);
        vec2 dir_px = vec2(cos(angle_rad), sin(angle_rad));
        // Slice basis (as gtao.comp): v and e, the unit vector in the slice perpendicular to v
        // towards dir_px. Elevation from the view plane: sin = dot(dir, v).
        vec3 along = view_position(pc + dir_px, depth) - position;
        vec3 e = normalize(along - dot(along, v) * v);
        vec2 n_slice = vec2(dot(n, e), dot(n, v));
        float n_len = length(n_slice);
        // The tangent plane's direction in the slice, (cos t, sin t) for its elevation t in
        // [-pi/2, pi/2] (n faces the camera).
        vec2 tangent_dir = vec2(n_dot_v, -n_slice.x);
        float tangent_len = length(tangent_dir);
        tangent_dir = tangent_len > 0.0 ? tangent_dir / tangent_len : vec2(1.0, 0.0);
        float tangent_rad = fast_atan2(tangent_dir.y, tangent_dir.x);
        float delta_max_rad = 0.5 * PI - tangent_rad;
        float open_measure = 0.5 * (tangent_dir.x - tangent_dir.y * delta_max_rad);
        hemisphere += n_len * open_measure;
        // Sectors of equal cosine-weighted measure, open_measure / SECTORS each, over the half
        // slice from the tangent plane to v; those within the angle bias are never marked.
        float to_sectors = open_measure > 0.0 ? float(SECTORS) / open_measure : 0.0;
        float full_sectors = open_measure > 0.0 ? float(SECTORS) : 0.0;
        vec2 coeff = vec2(0.5 * tangent_dir.x, 0.25 * tangent_dir.y) * to_sectors;
        float bias_sectors = bias_rad >= delta_max_rad
                                 ? full_sectors
                                 : coeff.x * sin_bias * sin_bias - coeff.y * (2.0 * bias_rad - sin_2bias);
        uint marked = 0u;
        // Sum over samples of W(r) x the sectors the sample was the first to mark.
        float weighted_sectors = 0.0;
#ifdef AO_SSDO
        // Sum over samples of their blocker's direct light x the sectors it was the first to mark.
        vec3 bounce_sectors = vec3(0.0);
#endif
        int j = 0;
        do {
            vec2 qc_raw = pc + dir_px * (START_PX + step_px * (float(j) + jitter));
            ivec2 q = ivec2(floor(qc_raw));
            if (q == p) continue;
            if (!in_gbuffer(q)) break;
            vec3 origin, axis;
            vec2 chord_depth;
            if (!view_ray_sphere(vec2(q) + 0.5, position, radius_world, origin, axis, chord_depth)) continue;
            // The sample's own slice (see gtao.comp): the pixel centre is off the slice line,
            // its view ray is not; elevations are carried over as offsets from that slice's
            // own tangent direction, which keeps a sample on the tangent plane exactly on it.
            vec3 beside = origin + depth * axis - position;
            vec3 e_own = beside - dot(beside, v) * v;
            float e_own_len2 = dot(e_own, e_own);
            if (!(e_own_len2 > 0.0)) continue;
            e_own *= inversesqrt(e_own_len2);
            vec2 tangent_own = vec2(n_dot_v, -dot(n, e_own));
            // The layers front to back, each fetched once: the solid-interval rule of
            // include/ao_common.glsl, walked as one loop with a single fetch
            // and a single band per pass (see the header's cost note). Layer 0 opens an interval
            // whatever its facing, and is fetched before the loop with a constant index (one
            // texelFetch, not stored_depth's switch over the layer bindings). An open interval
            // ends at the next layer: a back face is its peeled exit, an empty texel an open
            // surface's missing exit, a front face an unknown one (and opens the next interval);
            // past the last layer the exit is open where the deeper layers are known to be
            // empty, else unknown.
            float s0 = stored_depth(0, q);
            if (is_empty_depth(s0)) continue;
            bool interval_open = true;
            float entry_depth = linear_depth(s0);
            if (entry_depth >= chord_depth.y) continue;
#ifdef AO_SSDO
            // The surfaces of the interval's entry layer (carried) and of layer k.
            vec2 entry_normal;
            vec3 entry_albedo;
            fetch_surface(0, q, entry_normal, entry_albedo);
#endif
            int k = 1;
            do {
                bool past = k >= ao.layer_count;
                float s = stored_depth(min(k, ao.layer_count - 1), q);
#ifdef AO_SSDO
                vec2 layer_normal_oct;
                vec3 layer_albedo_rgb;
                fetch_surface(min(k, ao.layer_count - 1), q, layer_normal_oct, layer_albedo_rgb);
#endif
                bool empty = past ? ao.deeper_layers_empty != 0 : is_empty_depth(s);
                bool exit_face = !past && !empty && !is_front_facing(s);
                if (interval_open) {
                    float exit_depth = exit_face ? linear_depth(s) : entry_depth + ao.thickness_world;
                    int exit_kind = exit_face ? EXIT_PEELED : (empty ? EXIT_OPEN : EXIT_UNKNOWN);
#ifdef AO_SSDO
                    // The directions this band blocks see its nearer face.
                    float mid_depth = 0.5 * (max(entry_depth, chord_depth.x) + min(exit_depth, chord_depth.y));
                    bool hits_exit = meets_exit(origin + mid_depth * axis - position, axis, exit_kind == EXIT_PEELED);
                    vec3 face = origin + (hits_exit ? exit_depth : entry_depth) * axis;
                    vec3 face_light = hits_exit
                        ? face_direct_radiance(k, layer_normal_oct, layer_albedo_rgb, face, position, q)
                        : face_direct_radiance(k - 1, entry_normal, entry_albedo, face, position, q);
#endif
                    add_band(entry_depth, exit_depth, exit_kind, chord_depth, origin, axis, position, v, e_own,
                             tangent_own, coeff, delta_max_rad, full_sectors, bias_sectors, radius2_world,
                             falloff_band2_world, marked, weighted_sectors
#ifdef AO_SSDO
                             , face_light, bounce_sectors
#endif
                             );
                }
                // A back face consumed as an exit, or one following another exit (overlapping
                // objects), opens nothing.
                bool opens = !past && !empty && is_front_facing(s);
                interval_open = opens;
                entry_depth = opens ? linear_depth(s) : entry_depth;
#ifdef AO_SSDO
                entry_normal = opens ? layer_normal_oct : entry_normal;
                entry_albedo = opens ? layer_albedo_rgb : entry_albedo;
#endif
                // Intervals come front to back: once one starts behind the sphere, so do the rest.
                if (past || empty || (opens && entry_depth >= chord_depth.y)) break;
            } while (++k <= ao.layer_count);
        } while (++j < steps);
        occlusion += n_len * open_measure * weighted_sectors / float(SECTORS);
#ifdef AO_BENT_NORMALS
        // The unmarked runs: their ends from the sector scale's inverse, angles theta from v
        // (this half slice's directions are v cos theta + e sin theta, theta in [0, delta_max],
        // the normal at gamma = -t), integrated in closed form.
        vec2 cos_sin_gamma = vec2(tangent_dir.x, -tangent_dir.y);
#ifdef AO_SSDO
        vec2 up_ve = vec2(dot(directional.up_view.xyz, v), dot(directional.up_view.xyz, e));
        gradient_open += n_len * slice_sky_integral(0.0, delta_max_rad, up_ve, cos_sin_gamma);
        bounce_sum += n_len * open_measure / float(SECTORS) * bounce_sectors;
#endif
        free_sum += n_len * open_measure * float(SECTORS - bitCount(marked)) / float(SECTORS);
        vec2 open_direction = slice_direction_integral(delta_max_rad, cos_sin_gamma) - slice_direction_integral(0.0, cos_sin_gamma);
        bent_open += n_len * (open_direction.x * v + open_direction.y * e);
        int at = 0;
        while (at < SECTORS && open_measure > 0.0) {
            int run_start = findLSB(~marked & (~0u << uint(at)));
            if (run_start < 0) break;
            uint rest = marked & (~0u << uint(run_start));
            int run_end = rest == 0u ? SECTORS : findLSB(rest);
            float theta_hi = delta_max_rad - sector_delta(float(run_start) / float(SECTORS), tangent_dir, delta_max_rad, open_measure);
            float theta_lo = delta_max_rad - sector_delta(float(run_end) / float(SECTORS), tangent_dir, delta_max_rad, open_measure);
            vec2 run_direction = slice_direction_integral(theta_hi, cos_sin_gamma) - slice_direction_integral(theta_lo, cos_sin_gamma);
            bent_sum += n_len * (run_direction.x * v + run_direction.y * e);
#ifdef AO_SSDO
            gradient_visible += n_len * slice_sky_integral(theta_lo, theta_hi, up_ve, cos_sin_gamma);
#endif
            at = run_end;
        }
#endif
    } while (++i < dirs);
    store_ao(p, hemisphere > 1e-6 ? 1.0 - occlusion / hemisphere : 1.0);
#ifdef AO_BENT_NORMALS
    float to_unit = hemisphere > 1e-6 ? 1.0 / hemisphere : 0.0;
    vec4 bent = bent_normal_value(bent_sum, bent_open, to_unit, n);
#ifdef AO_SSDO
    float k = hemisphere > 1e-6 ? clamp(free_sum / hemisphere, 0.0, 1.0) : 1.0;
    store_directional(p, bent, sky_irradiance(k, gradient_visible, gradient_open, n), PI * bounce_sum * to_unit, n);
#else
    store_directional(p, bent, vec3(0.0), vec3(0.0), n);
#endif
#endif
}
