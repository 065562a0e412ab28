#version 460
// Ground-truth-based AO (Jimenez et al. 2016) with a visibility bitmask per slice (Therrien et
// al. 2023), estimating the reference's k_A (DESIGN.md §2).
//
// Slices: `directions` screen directions over the half circle (rotated by per-pixel noise);
// each defines the plane through the receiver P that holds the view vector v and the screen
// direction (for perspective, the plane through the eye and the screen line, so the samples'
// view rays lie in it). In the slice, an angle theta is measured from v; the receiver's normal
// projects to angle gamma with length |n_p|, and the slice's hemisphere is
// [gamma - pi/2, gamma + pi/2]. The cosine-weighted measure of visible directions in the slice
// is the integral of cos(theta - gamma) |sin theta| over them (|sin theta| is the Jacobian of
// slicing around v), and k_A = E[|n_p| * visible] over the slice angle.
//
// Occluders: `steps` samples per side, marched in screen space out to the projected radius
// (quadratic spacing: contact needs dense samples near P). A sample pixel q holds solid
// intervals along its view ray (front face to exit layer, or to front face + thickness;
// include/ao_common.glsl next_solid_interval). Each is clipped to the radius sphere around P
// (the reference counts hits within R only), and the directions from P to the clipped part span
// the angle band [theta(near end), theta(far end)] (monotonic along a line through the
// slice). The band's sectors are marked in a bitmask of SECTORS sectors over the hemisphere.
// Occlusion within `bias` radians of the tangent plane is ignored (depth rounding and normal
// interpolation live there).
//
// Visibility: the unmarked runs of sectors are integrated in closed form,
// G(theta) = sign(theta) (2 theta sin gamma + cos gamma - cos(2 theta - gamma)) / 4, the inner
// integral of GTAO. The estimate is the ratio sum |n_p| visible / sum |n_p| (cos gamma +
// gamma sin gamma), the second sum being the same integral with nothing marked: its
// expectation is 1, and dividing by it makes an unoccluded surface exactly 1 whatever the
// slice count, where the plain mean would scatter around 1 with few slices.
//
// With one layer and infinite thickness an interval runs from the visible surface to the far
// end of the sphere chord, every band reaches the far end of its side, and the marked sectors
// on each side are everything beyond the highest sample: classic GTAO's two horizons (up to the
// sector quantisation), with a hard cut at R as in the reference instead of a falloff.
//
// Cost: directions x 2 steps pixel visits, each fetching layers until one lies behind the
// radius sphere; a pixel whose view ray misses the sphere fetches nothing.
#define AO_USES_NORMALS
#include "ao_common.glsl"

// Sectors of the bitmask over the slice's hemisphere, in 32-bit words: 64 sectors of 2.8
// degrees keep the quantisation of a horizon below the noise of a few slices.
#define SECTOR_WORDS 2
const int SECTORS = 32 * SECTOR_WORDS;
// Samples closer than this to the receiver's pixel only see its own depth rounding.
const float START_PX = 1.5;
// Steps are at least this far apart (in the mean) when the projected radius is small.
const float MIN_STEP_PX = 1.0;

// The antiderivative of cos(theta - gamma) |sin theta| (zero at theta = 0).
float slice_integral(float theta, float gamma) {
    float f = 0.25 * (2.0 * theta * sin(gamma) + cos(gamma) - cos(2.0 * theta - gamma));
    return theta < 0.0 ? -f : f;
}

// Slice angle of the direction to = S - P of a sample on `side`. The side of the projected
// normal comes from the projection onto the slice (angles on this side's half of the slice,
// so a sample snapped just across the centre line counts as on it), but the distance from the
// normal comes from the 3D cosine, dot(to, n) = |n_p| cos(theta - gamma) in the slice: a pixel
// centre is off the slice line by up to half a pixel, and projecting it would tilt a sample on
// the receiver's own plane into the hemisphere (self-occlusion on every flat surface), whereas
// the cosine keeps it exactly on the tangent plane.
float slice_angle(vec3 to, int side, vec3 e, vec3 v, vec3 n, vec2 n_slice, float gamma) {
    float s = float(side);
    float projected = s * atan(max(s * dot(to, e), 0.0), dot(to, v));
    float n_len = length(n_slice);
    float len = length(to);
    if (!(n_len > 1e-3 && len > 0.0)) return projected;
    float from_normal = acos(clamp(dot(to, n) / (len * n_len), -1.0, 1.0));
    return gamma + (projected >= gamma ? from_normal : -from_normal);
}

// First sector at or after `from` whose bit is `marked`, or SECTORS when there is none.
int find_sector(uint mask[SECTOR_WORDS], int from, bool marked) {
    for (int w = from >> 5; w < SECTOR_WORDS; ++w) {
        uint bits = marked ? mask[w] : ~mask[w];
        if (w == (from >> 5)) bits &= ~0u << uint(from & 31);
        if (bits != 0u) return 32 * w + findLSB(bits);
    }
    return SECTORS;
}

// Marks sectors [first, end).
void mark_sectors(inout uint mask[SECTOR_WORDS], int first, int end) {
    for (int w = 0; w < SECTOR_WORDS; ++w) {
        int lo = max(first - 32 * w, 0);
        int hi = min(end - 32 * w, 32);
        if (hi <= lo) continue;
        uint run = hi - lo == 32 ? ~0u : ((1u << uint(hi - lo)) - 1u);
        mask[w] |= run << uint(lo);
    }
}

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
    float radius_world = radius_px / px_per_unit;
    // Towards the eye: perspective -P, orthographic +Z (as load_normal).
    vec3 v = ao.half_extent_const.y > 0.0 ? vec3(0.0, 0.0, 1.0) : normalize(-position);

    float rotation = pixel_noise(p, 0u);
    float jitter = pixel_noise2(p, 1u);
    float span_px = max(radius_px - START_PX, 0.0);
    // Dithered step count (see hbao.comp): fewer steps when the radius spans few pixels.
    int steps = clamp(int(floor(span_px / MIN_STEP_PX + pixel_noise(p, 2u))), 1, max(ao.steps, 1));
    // Sector coordinates are (theta - gamma + pi/2) * SECTORS / pi; the bias keeps the first
    // and last bias / pi of the hemisphere unmarkable.
    float bias_sectors = clamp(ao.bias, 0.0, 0.5 * PI) * float(SECTORS) / PI;
    vec2 pc = vec2(p) + 0.5;

    int dirs = max(ao.directions, 1);
    float visible_sum = 0.0;
    float open_sum = 0.0;
    for (int i = 0; i < dirs; ++i) {
        float angle_rad = PI * (float(i) + rotation) / float(dirs);
        vec2 dir_px = vec2(cos(angle_rad), sin(angle_rad));
        // Slice basis: v and e, the unit vector in the slice perpendicular to v on the side of
        // dir_px. view_position at P's depth one pixel along dir_px stays in the slice plane.
        vec3 along = view_position(pc + dir_px, depth) - position;
        vec3 e = normalize(along - dot(along, v) * v);
        vec2 n_slice = vec2(dot(n, e), dot(n, v));
        float n_len = length(n_slice);
        // n faces the camera, so gamma lies in [-pi/2, pi/2].
        float gamma = atan(n_slice.x, max(n_slice.y, 0.0));
        float sector_origin = gamma - 0.5 * PI;

        uint mask[SECTOR_WORDS];
        for (int w = 0; w < SECTOR_WORDS; ++w) mask[w] = 0u;
        for (int side = -1; side <= 1; side += 2) {
            for (int j = 0; j < steps; ++j) {
                float t = (float(j) + jitter) / float(steps);
                vec2 qc_raw = pc + float(side) * dir_px * (START_PX + span_px * t * t);
                ivec2 q = ivec2(floor(qc_raw));
                if (q == p) continue;
                if (!inside(q, ao.size_px)) break;
                vec3 origin, axis;
                vec2 chord_depth;
                if (!view_ray_sphere(vec2(q) + 0.5, position, radius_world, origin, axis, chord_depth)) continue;
                int k = 0;
                float entry_depth, exit_depth;
                bool exit_peeled;
                while (next_solid_interval(q, k, entry_depth, exit_depth, exit_peeled)) {
                    if (entry_depth >= chord_depth.y) break;
                    // Matter behind a visible surface is known only up to a peeled exit; an
                    // assumed thickness is trusted only behind a surface inside the radius,
                    // as in classic GTAO (else a pillar far in front of a wall would darken
                    // it through the assumption alone).
                    //TMP if (!exit_peeled && entry_depth < chord_depth.x) continue;
                    float near_depth = max(entry_depth, chord_depth.x);
                    float far_depth = min(exit_depth, chord_depth.y);
                    if (!(far_depth > near_depth)) continue;
                    float theta_near = slice_angle(origin + near_depth * axis - position, side, e, v, n, n_slice, gamma);
                    float theta_far = slice_angle(origin + far_depth * axis - position, side, e, v, n, n_slice, gamma);
                    float lo = (min(theta_near, theta_far) - sector_origin) * float(SECTORS) / PI;
                    float hi = (max(theta_near, theta_far) - sector_origin) * float(SECTORS) / PI;
                    lo = max(lo, bias_sectors);
                    hi = min(hi, float(SECTORS) - bias_sectors);
                    // A sector is marked when its centre lies in the band (unbiased rounding).
                    if (!(hi > lo)) continue;
                    mark_sectors(mask, int(floor(lo + 0.5)), int(floor(hi + 0.5)));
                }
            }
        }

        // Integrate the unmarked runs.
        float visible = 0.0;
        int at = 0;
        while (at < SECTORS) {
            int run_start = find_sector(mask, at, false);
            if (run_start >= SECTORS) break;
            int run_end = find_sector(mask, run_start, true);
            visible += slice_integral(sector_origin + PI * float(run_end) / float(SECTORS), gamma) -
                       slice_integral(sector_origin + PI * float(run_start) / float(SECTORS), gamma);
            at = run_end;
        }
        visible_sum += n_len * visible;
        open_sum += n_len * (cos(gamma) + gamma * sin(gamma));
    }
    store_ao(p, open_sum > 1e-6 ? visible_sum / open_sum : 1.0);
}
