#version 460
// Normal-oriented hemisphere SSAO, estimating the same k_A as the reference: `directions`
// cosine-weighted directions around the normal, each marched in `steps` jittered points up to
// the radius (with K > 1 the last one at the radius, see below); a direction is blocked when
// any of its points lies inside solid matter by the multi-layer rule (include/ao_common.glsl
// inside_solid). k_A = fraction of unblocked directions.
#define AO_USES_NORMALS
#include "ao_common.glsl"
#include "tiles.glsl"

// View depth of the receiver's tangent plane (through p, normal n) on the primary ray through
// `pixel`. The difference between two pixels' values is how much a surface like the receiver's
// changes depth between them.
float plane_depth_at(vec2 pixel, vec3 p, vec3 n) {
    vec3 o = view_position(pixel, 0.0);
    vec3 r = view_position(pixel, 1.0) - o;
    float denom = dot(r, n);
    return abs(denom) < 1e-6 ? 0.0 : dot(p - o, n) / denom;
}

void main() {
    ivec2 p = ao_pixel();
    vec3 position;
    float depth;
    if (!load_receiver(p, position, depth)) return;
    vec3 n = load_normal(p, position);
    // Orthonormal basis around n (Duff et al. 2017, branchless).
    float sgn = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (sgn + n.z);
    float b = n.x * n.y * a;
    vec3 t = vec3(1.0 + sgn * n.x * n.x * a, sgn * b, -sgn * n.x);
    vec3 bt = vec3(b, sgn + n.y * n.y * a, -n.y);

    float radius = min(ao.radius_world, ao.radius_px_max / max(px_per_world(depth), 1e-30));
    // Below a pixel the hemisphere cannot be resolved: nothing to find (early out).
    if (radius * px_per_world(depth) < 1.0) {
        store_ao(p, 1.0);
        return;
    }
    float rot = pixel_noise(p, 0u);
    float jitter = pixel_noise2(p, 1u);
    // Points closer than this to the receiver only see its own tessellation and depth rounding.
    float start = max(ao.bias, 0.0) * radius + 2.0 / px_per_world(depth);
    // Where the layers bound the occluders (K > 1), the last point of every ray sits at the
    // radius and the others are jittered over `steps - 1` strata before it. With `steps`
    // jittered strata over the whole ray, an occluder that the ray enters in its last stratum
    // is found only when that stratum's point lands past the entry, so every frame, and the
    // mean of any number of frames, is too bright. Measured (cornell, low, K = 4, 160x120,
    // 256 rays): single-frame RMSE 0.0645 -> 0.0580, bias +0.020 -> +0.006; filtered over a
    // 16-frame orbit, frames 12-15, 0.0368 -> 0.0315. With one layer everything behind a
    // silhouette reads as solid, and the point at the radius is the one most often there
    // (a halo): cornell low K = 1 went 0.135 -> 0.141, so K = 1 keeps the plain strata.
    // "K > 1" is the peel's: a single-layer tile of a deeper peel (deeper_layers_empty) must
    // read like the whole-image kernel (src/ao/tile_classify.rs), and has no silhouette.
    bool pin_end = ao.layer_count > 1 || ao.deeper_layers_empty != 0;
    int blocked = 0;
    int dirs = max(ao.directions, 1);
    int steps = max(ao.steps, 1);
    // Do-while loops (each runs at least once): llvmpipe runs a `for` loop's body once more
    // after its test has sent every lane out (solid_entry in include/ao_common.glsl).
    int i = 0;
    do {
        // Cosine-weighted direction from a rotated Fibonacci point set on the unit disc.
        float u = (float(i) + 0.5) / float(dirs);
        float phi = 2.0 * PI * fract(float(i) * 0.6180339887 + rot);
        float r = sqrt(u);
        vec3 dir = t * (r * cos(phi)) + bt * (r * sin(phi)) + n * sqrt(max(0.0, 1.0 - u));
        int j = 0;
        do {
            float along = !pin_end ? (float(j) + jitter) / float(steps)
                        : steps == 1 ? 1.0 : min((float(j) + jitter) / float(steps - 1), 1.0);
            float dist = start + (radius - start) * along;
            vec3 s = position + dir * dist;
            if (-s.z <= 0.0) break;
            vec2 f = project_px(s);
            ivec2 q = ivec2(floor(f));
            // The layers hold depths at pixel centres, the point lies somewhere inside its
            // pixel: move its depth to the centre along the receiver's slope, or a point just
            // above a sloped surface reads as below it (self-occlusion on a tilted plane).
            // Only where pixel q shows the receiver's own plane (within 1% of depth): elsewhere
            // the receiver's slope says nothing about the surface found there.
            float centre_depth = plane_depth_at(vec2(q) + 0.5, position, n);
            float s0 = stored_depth(0, q);
            float at_q = linear_depth(s0);
            bool coplanar = abs(at_q - centre_depth) <= 0.01 * centre_depth;
            float to_centre = coplanar ? centre_depth - plane_depth_at(f, position, n) : 0.0;
            if (inside_solid(q, s0, -s.z + to_centre)) {
                ++blocked;
                break;
            }
        } while (++j < steps);
    } while (++i < dirs);
    store_ao(p, 1.0 - float(blocked) / float(dirs));
}
