// Ground-truth-based AO (Jimenez et al. 2016) with a visibility bitmask per slice (Therrien et
// al. 2023), estimating the reference's cosine-weighted k_A.
//
// Slices: `directions` screen directions over the half circle (rotated by per-pixel noise),
// each marched both ways. A slice is the plane through the receiver P that holds the view
// vector v and the screen direction (for perspective, the plane through the eye and the screen
// line, so the samples' view rays lie in it). In it, an angle theta is measured from v (signed,
// positive towards the screen direction); the normal projects to angle gamma with length |n_p|,
// and the slice's hemisphere is [gamma - pi/2, gamma + pi/2]. The cosine-weighted measure of
// the visible directions of a slice is |n_p| times the integral of cos(theta - gamma) |sin theta|
// over them (|sin theta| is the Jacobian of slicing around v), and k_A is its mean over slices.
//
// Occluders: `steps` samples per side at equal screen steps (with a per-pixel start offset) out
// to the projected radius. A sample pixel q holds solid intervals along its view ray (front face
// to exit layer, or to front face + thickness; the solid-interval rule of include/ao_common.glsl), each
// clipped to the radius sphere around P: the reference counts hits within R only, so the cut at
// R is hard (a falloff, tried over the last 10% and 30% of R, only raised the error). The
// steps are equally spaced with a per-pixel jitter: quadratic spacing (denser near P) raised
// the RMSE at 160x120, high, on cornell (K=4 0.036 -> 0.048), spheres (0.023 -> 0.030),
// stairs (0.024 -> 0.030) and halo (0.013 -> 0.016), and helped only thin (0.027 -> 0.0265). The
// directions from P to the clipped part span the band [theta(near end), theta(far end)]
// (monotonic along a line in the slice), and the band's sectors are marked in a 32-sector
// bitmask over the hemisphere. Occlusion within `bias` radians of the tangent plane is
// ignored (depth rounding and normal interpolation live there; 0 is enough for the built-in
// scenes, see src/ao/gtao.rs). Behind a visible surface, matter is known up to a peeled exit
// (or, for an open surface with nothing peeled behind it, the whole assumed thickness); where
// the layers end before the exit, the assumed thickness counts only behind a surface seen
// inside the radius, as in classic GTAO: a pillar far in front of a wall must not darken the
// wall through the assumption alone. With one layer that assumption (thickness +inf) is what
// makes thin occluders too dark (thin, K=1: RMSE 0.111, bias -0.019); a fixed thickness of R/4
// for exits the layers do not know fixed thin (0.049) but broke every solid scene (cornell
// 0.060 -> 0.078, spheres 0.054 -> 0.097), so the kernel keeps the configured thickness.
//
// Visibility: the unmarked runs of sectors are integrated in closed form, with
// G(theta) = sign(theta) (2 theta sin gamma + cos gamma - cos(2 theta - gamma)) / 4, the inner
// integral of GTAO. The estimate is the ratio sum |n_p| visible / sum |n_p| (cos gamma +
// gamma sin gamma), the second sum being the same integral with nothing marked: its
// expectation is 1, and dividing by it makes an unoccluded surface exactly 1 whatever the
// slice count, where the plain mean would scatter around 1 with few slices.
//
// With one layer and infinite thickness an interval runs from the visible surface to the far
// end of the sphere's chord, every band reaches the far end of its side, and the marked sectors
// on each side are everything beyond the highest sample: classic GTAO's two horizons (up to the
// sector quantisation, which measured no different from 64 or 128 sectors).
//
// Cost: directions x 2 steps pixel visits, each fetching layers until one lies behind the
// radius sphere; a pixel whose view ray misses the sphere fetches nothing. The per-step angles
// use fast_atan2 (include/fast_math.glsl), the output unchanged (RMSE and edge RMSE identical to
// six digits on all 8 scenes, low/high, K = 1/2/4). AO time over the fetch floor on lavapipe,
// 160x120, geometric mean over cornell and spheres, low/high, K = 1/4, each time the fastest of
// three interleaved runs: 2.83 with the built-in atan, 2.23 with fast_atan2. A 16-entry cos
// table for the slice integral's sector edges was slower (3.3: glslang makes the constant array
// a function-local copy). With each layer fetched once (1.77), arithmetic is what is left;
// taking pieces out (timing only, the output wrong; cornell, spheres, thin, low/high, K = 1/4,
// kernel 1.83 in the same run) saved 0.17 of the floor for the slice integral, 0.21 for the
// band ends' atans and 0.08 for gamma_own's atan. Hence: sin and cos of gamma once per slice,
// not at every run end (lavapipe hoists nothing out of the run loop); gamma_own folded into the
// band ends' atan (own_slice_offset); band-end coordinates affine in depth, gamma cancelled
// from the sector coordinate and inversesqrt for e_own (these alone had measured no different
// while fetches dominated). On the same 12 configurations at 160x120, 20 frames, four
// interleaved before/after pairs: 1.75/1.67, 1.63/1.57, 1.70/1.52, 1.73/1.81, mean 1.70 -> 1.64
// (a shared machine: single runs scatter by about 7%). RMSE, MAE, bias and edge RMSE within
// 8e-6 on all 8 scenes, low/high, K = 1/2/4 (thin, halo, grazing at K >= 2: the one atan
// instead of two rounds a few band ends differently); plane and nested keep RMSE 0.
#define AO_USES_NORMALS
#include "ao_common.glsl"
#include "fast_math.glsl"
#include "tiles.glsl"
#ifdef AO_BENT_NORMALS
#include "directional.glsl"
#endif

// The first sample is the nearest neighbour: closer ones would only fetch the receiver itself.
const float START_PX = 1.0;
// Steps are at least this far apart (in the mean) when the projected radius is small: fewer
// steps, not repeated fetches of the same texel.
const float MIN_STEP_PX = 1.0;

// The antiderivative of cos(theta - gamma) |sin theta| (zero at theta = 0). cos_sin_gamma is
// (cos gamma, sin gamma), computed once per slice by the caller: lavapipe moves nothing out of
// the run loop, so the built-in sin and cos of gamma written here ran at every run end.
float slice_integral(float theta, float gamma, vec2 cos_sin_gamma) {
    float f = 0.25 * (2.0 * theta * cos_sin_gamma.y + cos_sin_gamma.x - cos(2.0 * theta - gamma));
    return theta < 0.0 ? -f : f;
}

// First sector at or after `from` (< SECTORS) whose bit is set in `bits`, or SECTORS.
int next_sector(uint bits, int from) {
    bits &= ~0u << uint(from);
    return bits == 0u ? SECTORS : findLSB(bits);
}

#ifdef AO_SSDO
// The cosine-weighted measure of the sectors set in `bits`, in the units of slice_integral
// (a band's newly blocked directions, whose light is the bounce of the surface that blocks
// them).
float sectors_measure(uint bits, float sector_origin, float gamma, vec2 cos_sin_gamma) {
    float measure = 0.0;
    int at = 0;
    while (at < SECTORS) {
        int run_start = next_sector(bits, at);
        if (run_start >= SECTORS) break;
        int run_end = run_start + 1 < SECTORS ? next_sector(~bits, run_start + 1) : SECTORS;
        float end_rad = sector_origin + PI * float(run_end) / float(SECTORS);
        float start_rad = sector_origin + PI * float(run_start) / float(SECTORS);
        measure += slice_integral(end_rad, gamma, cos_sin_gamma) - slice_integral(start_rad, gamma, cos_sin_gamma);
        at = run_end;
    }
    return measure;
}
#endif

// a - gamma_own for the point S at view depth d on a sample's view ray: a, in [0, pi], is S's
// angle from v towards e_own, gamma_own, in [-pi/2, pi/2], that of the normal's projection
// n_own = (n.e_own, n.v) (n.v clamped at 0). S - P is affine in d, so its coordinates along
// e_own and v are too: (to.x + d to.y, to.z + d to.w), set up once per sample for both ends of
// each of its bands. One atan of S's direction rotated by -gamma_own replaces an atan for a and
// one per sample for gamma_own (n_own need not be a unit vector for that). The difference lies
// in [-pi/2, 3pi/2], the atan in [-pi, pi]: values above pi come back below -pi/2 and are moved
// up by 2 pi. Those need a > pi + gamma_own >= pi/2, so S's v coordinate is negative, while an
// atan below -pi/4 that is not wrapped needs a < gamma_own - pi/4 <= pi/4, a positive one: the
// test has a margin of pi/4 either way. The callers' depths lie on a chord the sphere test found
// and e_own is a unit vector, so the arguments are finite: a NaN would otherwise come back as 0
// from fast_atan2 and mark a sector instead of failing the band's `!(hi > lo)` test.
float own_slice_offset(float d, vec4 to, vec2 n_own) {
    float x = max(to.x + d * to.y, 0.0);
    float y = to.z + d * to.w;
    float r = fast_atan2(x * n_own.y - y * n_own.x, y * n_own.y + x * n_own.x);
    return (y <= 0.0 && r < -0.25 * PI) ? r + 2.0 * PI : r;
}

// The sectors blocked by one solid interval [entry_depth, exit_depth] along a sample's view
// ray, clipped to the radius sphere's chord; 0 where it blocks nothing. A band end at angle a
// in the sample's own slice lies at gamma + s (a - gamma_own) in the receiver's, which is sector
// (SECTORS / 2) + s (a - gamma_own) SECTORS / pi (sector_scale = s SECTORS / pi): gamma itself
// cancels.
uint band_bits(float entry_depth, float exit_depth, int exit_kind, vec2 chord_depth, vec4 to_affine,
               vec2 n_own, float sector_scale, float bias_sectors) {
    // Behind a surface seen outside the radius only a peeled or open exit is evidence of matter.
    if (exit_kind == EXIT_UNKNOWN && entry_depth < chord_depth.x) return 0u;
    float near_depth = max(entry_depth, chord_depth.x);
    float far_depth = min(exit_depth, chord_depth.y);
    if (!(far_depth > near_depth)) return 0u;
    float near_sectors = 0.5 * float(SECTORS) + sector_scale * own_slice_offset(near_depth, to_affine, n_own);
    float far_sectors = 0.5 * float(SECTORS) + sector_scale * own_slice_offset(far_depth, to_affine, n_own);
    float lo = max(min(near_sectors, far_sectors), bias_sectors);
    float hi = min(max(near_sectors, far_sectors), float(SECTORS) - bias_sectors);
    // Also false for NaN.
    if (!(hi > lo)) return 0u;
    // A sector is marked when its centre lies in the band (unbiased rounding).
    return sector_bits(int(floor(lo + 0.5)), int(floor(hi + 0.5)));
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
    // The pixel clamp shrinks the world radius too, so the cut is where sampling ends.
    float radius_world = radius_px / px_per_unit;
    // Towards the eye: perspective -P, orthographic +Z (as load_normal).
    vec3 v = ao.half_extent_const.y > 0.0 ? vec3(0.0, 0.0, 1.0) : normalize(-position);

    float n_dot_v = max(dot(n, v), 0.0);
    float rotation = pixel_noise(p, 0u);
    float jitter = pixel_noise2(p, 1u);
    // Dithered step count (see hbao.comp): fewer steps when the radius spans few pixels.
    float span_px = max(radius_px - START_PX, 0.0);
    int steps = clamp(int(floor(span_px / MIN_STEP_PX + pixel_noise(p, 2u))), 1, receiver_steps(px_per_unit));
    float step_px = span_px / float(steps);
    // Sector coordinates are (theta - gamma + pi/2) * SECTORS / pi; the bias keeps the first
    // and last bias / pi of the hemisphere unmarkable.
    float bias_sectors = clamp(ao.bias, 0.0, 0.5 * PI) * float(SECTORS) / PI;
    vec2 pc = vec2(p) + 0.5;

    int dirs = receiver_directions(px_per_unit);
    float visible_sum = 0.0;
    float open_sum = 0.0;
#ifdef AO_BENT_NORMALS
    // Integral v_R w cos dw over the slices, each weighted as its k_A share is.
    vec3 bent_sum = vec3(0.0);
    vec3 bent_open = vec3(0.0);
#endif
#ifdef AO_SSDO
    // The sky gradient's integrand max(0, w . up) cos over the unoccluded and over all
    // directions, and the bounce: each blocked direction's blocker's direct light.
    float gradient_visible = 0.0;
    float gradient_open = 0.0;
    vec3 bounce_sum = vec3(0.0);
#endif
    // The direction, side and step loops are do-while loops (each runs at least once):
    // llvmpipe runs a `for` loop's body once more after its test has sent every lane out
    // (solid_entry in include/ao_common.glsl).
    int i = 0;
    do {
        float angle_rad = PI * (float(i) + rotation) / float(dirs);
        vec2 dir_px = vec2(cos(angle_rad), sin(angle_rad));
        // Slice basis: v and e, the unit vector in the slice perpendicular to v towards dir_px.
        // view_position at P's depth one pixel along dir_px stays in the slice plane.
        vec3 along = view_position(pc + dir_px, depth) - position;
        vec3 e = normalize(along - dot(along, v) * v);
        vec2 n_slice = vec2(dot(n, e), dot(n, v));
        float n_len = length(n_slice);
        // n faces the camera, so gamma lies in [-pi/2, pi/2]. n is finite here (the NaN test
        // above), as fast_atan2 needs: it returns 0, not NaN, for NaN.
        float gamma = fast_atan2(n_slice.x, max(n_slice.y, 0.0));
        // cos and sin of gamma from the same vector, without the built-ins (equal to gamma's
        // own within fast_atan2's 1.7e-6 rad).
        vec2 gamma_dir = vec2(max(n_slice.y, 0.0), n_slice.x);
        float gamma_len2 = dot(gamma_dir, gamma_dir);
        vec2 cos_sin_gamma = gamma_len2 > 0.0 ? gamma_dir * inversesqrt(gamma_len2) : vec2(1.0, 0.0);
        float sector_origin = gamma - 0.5 * PI;
#ifdef AO_SSDO
        vec2 up_ve = vec2(dot(directional.up_view.xyz, v), dot(directional.up_view.xyz, e));
        vec3 bounce = vec3(0.0);
#endif

        uint marked = 0u;
        int side = -1;
        do {
            float s = float(side);
            int j = 0;
            do {
                vec2 qc_raw = pc + s * dir_px * (START_PX + step_px * (float(j) + jitter));
                ivec2 q = ivec2(floor(qc_raw));
                if (q == p) continue;
                if (!in_gbuffer(q)) break;
                vec3 origin, axis;
                vec2 chord_depth;
                if (!view_ray_sphere(vec2(q) + 0.5, position, radius_world, origin, axis, chord_depth)) continue;
                // The sample's own slice: its pixel centre is off the slice line by up to half a
                // pixel, but its whole view ray lies in one plane through P that holds v (for
                // perspective, the plane through the eye, P and the ray). Angles measured there
                // and carried over as offsets from that slice's own projected normal keep a
                // sample on the receiver's tangent plane exactly on the hemisphere's edge;
                // projecting it onto the slice instead would tilt it into the hemisphere
                // (self-occlusion on every flat surface).
                vec3 to_origin = origin - position;
                vec3 beside = to_origin + depth * axis;
                vec3 e_own = beside - dot(beside, v) * v;
                float e_own_len2 = dot(e_own, e_own);
                if (!(e_own_len2 > 0.0)) continue;
                e_own *= inversesqrt(e_own_len2);
                // Both ends of every band of this sample come from these (own_slice_offset).
                // A zero n_own (n perpendicular to the own slice) has gamma_own 0, as fast_atan2
                // gives for it.
                vec2 n_own = vec2(dot(n, e_own), n_dot_v);
                n_own = dot(n_own, n_own) > 0.0 ? n_own : vec2(0.0, 1.0);
                vec4 to_affine =
                    vec4(dot(to_origin, e_own), dot(axis, e_own), dot(to_origin, v), dot(axis, v));
                // The layers front to back, each fetched once: the solid-interval rule of
                // include/ao_common.glsl, walked as one loop (as hbao.comp does). Layer 0 opens
                // an interval whatever its facing and is fetched with a constant index
                // (stored_depth with a variable index is a switch over the eight layer bindings
                // that lavapipe runs in full; the shared interval iterator this replaced made
                // two such calls per interval). An open interval ends at the next layer: a back
                // face is its peeled exit, an empty texel an open surface's missing exit, a
                // front face an unknown one (and opens the next interval); past the last layer
                // the exit is open where the deeper layers are known to be empty, else unknown.
                float s0 = stored_depth(0, q);
                if (is_empty_depth(s0)) continue;
                bool interval_open = true;
                float entry_depth = linear_depth(s0);
                // Intervals come front to back: once one starts behind the sphere, so do the rest.
                if (entry_depth >= chord_depth.y) continue;
#ifdef AO_SSDO
                // The surfaces of the interval's entry layer (carried) and of layer k.
                vec2 entry_normal;
                vec3 entry_albedo;
                fetch_surface(0, q, entry_normal, entry_albedo);
#endif
                for (int k = 1; k <= ao.layer_count; ++k) {
                    bool past = k >= ao.layer_count;
                    float stored = past ? 1.0 / 0.0 : stored_depth(k, q);
#ifdef AO_SSDO
                    vec2 layer_normal_oct;
                    vec3 layer_albedo_rgb;
                    fetch_surface(min(k, ao.layer_count - 1), q, layer_normal_oct, layer_albedo_rgb);
#endif
                    bool empty = past ? ao.deeper_layers_empty != 0 : is_empty_depth(stored);
                    bool exit_face = !past && !empty && !is_front_facing(stored);
                    if (interval_open) {
                        float exit_depth = exit_face ? linear_depth(stored) : entry_depth + ao.thickness_world;
                        int exit_kind = exit_face ? EXIT_PEELED : (empty ? EXIT_OPEN : EXIT_UNKNOWN);
                        uint bits = band_bits(entry_depth, exit_depth, exit_kind, chord_depth, to_affine, n_own,
                                              s * float(SECTORS) / PI, bias_sectors);
#ifdef AO_SSDO
                        // The directions this band is the first to block see its nearer face.
                        uint fresh = bits & ~marked;
                        if (fresh != 0u) {
                            float mid_depth = 0.5 * (max(entry_depth, chord_depth.x) + min(exit_depth, chord_depth.y));
                            bool hits_exit = meets_exit(origin + mid_depth * axis - position, axis, exit_kind == EXIT_PEELED);
                            vec3 face = origin + (hits_exit ? exit_depth : entry_depth) * axis;
                            vec3 light = hits_exit
                                ? face_direct_radiance(k, layer_normal_oct, layer_albedo_rgb, face, position, q)
                                : face_direct_radiance(k - 1, entry_normal, entry_albedo, face, position, q);
                            bounce += sectors_measure(fresh, sector_origin, gamma, cos_sin_gamma) * light;
                        }
#endif
                        marked |= bits;
                    }
                    // A back face consumed as an exit, or one following another exit
                    // (overlapping objects), opens nothing.
                    bool opens = !past && !empty && is_front_facing(stored);
                    interval_open = opens;
                    entry_depth = opens ? linear_depth(stored) : entry_depth;
#ifdef AO_SSDO
                    entry_normal = opens ? layer_normal_oct : entry_normal;
                    entry_albedo = opens ? layer_albedo_rgb : entry_albedo;
#endif
                    if (past || empty || (opens && entry_depth >= chord_depth.y)) break;
                }
            } while (++j < steps);
            side += 2;
        } while (side <= 1);

        // Integrate the unmarked runs.
        float visible = 0.0;
        int at = 0;
        while (at < SECTORS) {
            int run_start = next_sector(~marked, at);
            if (run_start >= SECTORS) break;
            int run_end = run_start + 1 < SECTORS ? next_sector(marked, run_start + 1) : SECTORS;
            float end_rad = sector_origin + PI * float(run_end) / float(SECTORS);
            float start_rad = sector_origin + PI * float(run_start) / float(SECTORS);
            visible += slice_integral(end_rad, gamma, cos_sin_gamma) - slice_integral(start_rad, gamma, cos_sin_gamma);
#ifdef AO_BENT_NORMALS
            vec2 run_direction = slice_direction_integral(end_rad, cos_sin_gamma) - slice_direction_integral(start_rad, cos_sin_gamma);
            bent_sum += n_len * (run_direction.x * v + run_direction.y * e);
#endif
#ifdef AO_SSDO
            gradient_visible += n_len * slice_sky_integral(start_rad, end_rad, up_ve, cos_sin_gamma);
#endif
            at = run_end;
        }
        visible_sum += n_len * visible;
        open_sum += n_len * (cos_sin_gamma.x + gamma * cos_sin_gamma.y);
#ifdef AO_BENT_NORMALS
        vec2 open_direction = slice_direction_integral(sector_origin + PI, cos_sin_gamma) - slice_direction_integral(sector_origin, cos_sin_gamma);
        bent_open += n_len * (open_direction.x * v + open_direction.y * e);
#endif
#ifdef AO_SSDO
        gradient_open += n_len * slice_sky_integral(sector_origin, sector_origin + PI, up_ve, cos_sin_gamma);
        bounce_sum += n_len * bounce;
#endif
    } while (++i < dirs);
    store_ao(p, open_sum > 1e-6 ? visible_sum / open_sum : 1.0);
#ifdef AO_BENT_NORMALS
    // The same ratio as k_A: open_sum estimates the hemisphere's Integral cos dw / pi.
    float to_unit = open_sum > 1e-6 ? 1.0 / open_sum : 0.0;
    vec4 bent = bent_normal_value(bent_sum, bent_open, to_unit, n);
#ifdef AO_SSDO
    float k = open_sum > 1e-6 ? clamp(visible_sum / open_sum, 0.0, 1.0) : 1.0;
    store_directional(p, bent, sky_irradiance(k, gradient_visible, gradient_open, n), PI * bounce_sum * to_unit, n);
#else
    store_directional(p, bent, vec3(0.0), vec3(0.0), n);
#endif
#endif
}
