// Normal-oriented hemisphere SSAO, estimating the same k_A as the reference: `directions`
// cosine-weighted directions around the normal, each marched in `steps` jittered points up to
// the radius (with K > 1 the last one at the radius, see below); a direction is blocked when
// any of its points lies inside solid matter by the multi-layer rule (include/ao_common.glsl
// inside_solid). k_A = fraction of unblocked directions.
#define AO_USES_NORMALS
#include "ao_common.glsl"
#include "tiles.glsl"
#ifdef AO_BENT_NORMALS
#include "directional.glsl"
#endif

// View depth of the receiver's tangent plane (through p, normal n) on the primary ray through
// `pixel`. The difference between two pixels' values is how much a surface like the receiver's
// changes depth between them.
float plane_depth_at(vec2 pixel, vec3 p, vec3 n) {
    vec3 o = view_position(pixel, 0.0);
    vec3 r = view_position(pixel, 1.0) - o;
    float denom = dot(r, n);
    return abs(denom) < 1e-6 ? 0.0 : dot(p - o, n) / denom;
}

#ifdef AO_SSDO
// inside_solid's rule (solid_entry in include/ao_common.glsl), walked the same way, also naming
// the interval that holds d (the nearest entry in front of it): its entry layer and view depth,
// and its exit's (a peeled back face, the next layer, or the assumed thickness).
bool solid_interval(ivec2 q, float s0, float d, out int entry_layer, out bool exit_peeled, out float entry_depth,
                    out float exit_depth) {
    entry_layer = 0;
    exit_peeled = false;
    entry_depth = 0.0;
    exit_depth = 0.0;
    bool inside = false;
    float s = s0;
    bool walking = ao.layer_count > 0 && !is_empty_depth(s) && linear_depth(s) <= d;
    int k = 1;
    do {
        float next = k < ao.layer_count ? stored_depth(k, q) : 1.0 / 0.0;
        if (walking && is_entry_layer(k - 1, s)) {
            float z = linear_depth(s);
            bool peeled = !is_empty_depth(next) && !is_front_facing(next);
            float exit_d = peeled ? linear_depth(next) : z + ao.thickness_world;
            bool holds = d <= exit_d;
            entry_layer = holds ? k - 1 : entry_layer;
            exit_peeled = holds ? peeled : exit_peeled;
            entry_depth = holds ? z : entry_depth;
            exit_depth = holds ? exit_d : exit_depth;
            inside = inside || holds;
        }
        s = next;
        walking = walking && !is_empty_depth(s) && linear_depth(s) <= d;
        ++k;
    } while (walking && k <= ao.layer_count);
    return inside;
}
#endif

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
    // Orthonormal basis around n (Duff et al. 2017, branchless).
    float sgn = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (sgn + n.z);
    float b = n.x * n.y * a;
    vec3 t = vec3(1.0 + sgn * n.x * n.x * a, sgn * b, -sgn * n.x);
    vec3 bt = vec3(b, sgn + n.y * n.y * a, -n.y);

    float radius = min(receiver_radius_world(px_per_world(depth)), ao.radius_px_max / max(px_per_world(depth), 1e-30));
    // Below a pixel the hemisphere cannot be resolved: nothing to find (early out).
    if (radius * px_per_world(depth) < 1.0) {
        store_ao(p, 1.0);
#ifdef AO_BENT_NORMALS
        store_directional_open(p, n);
#endif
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
    int dirs = receiver_directions(px_per_world(depth));
#ifdef AO_BENT_NORMALS
    // Over the unblocked rays: their directions, and the sky gradient's max(0, w . up) over the
    // unblocked and over all rays; the blocked rays' blockers' direct light.
    vec3 bent_sum = vec3(0.0);
    vec3 bent_open = vec3(0.0);
#endif
#ifdef AO_SSDO
    float gradient_visible = 0.0;
    float gradient_open = 0.0;
    vec3 bounce_sum = vec3(0.0);
#endif
    int steps = receiver_steps(px_per_world(depth));
    // Do-while loops (each runs at least once): llvmpipe runs a `for` loop's body once more
    // after its test has sent every lane out (solid_entry in include/ao_common.glsl).
    int i = 0;
    do {
        // Cosine-weighted direction from a rotated Fibonacci point set on the unit disc.
        float u = (float(i) + 0.5) / float(dirs);
        float phi = 2.0 * PI * fract(float(i) * 0.6180339887 + rot);
        float r = sqrt(u);
        vec3 dir = t * (r * cos(phi)) + bt * (r * sin(phi)) + n * sqrt(max(0.0, 1.0 - u));
#ifdef AO_BENT_NORMALS
        bool ray_blocked = false;
#endif
#ifdef AO_SSDO
        ivec2 hit_q = p;
        int hit_layer = 0;
        bool hit_exit_peeled = false;
        float hit_entry_depth = 0.0;
        float hit_exit_depth = 0.0;
#endif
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
#ifdef AO_SSDO
            int layer_here;
            bool exit_here;
            float entry_here, exit_depth_here;
            if (solid_interval(q, s0, -s.z + to_centre, layer_here, exit_here, entry_here, exit_depth_here)) {
                ++blocked;
                ray_blocked = true;
                hit_q = q;
                hit_layer = layer_here;
                hit_exit_peeled = exit_here;
                hit_entry_depth = entry_here;
                hit_exit_depth = exit_depth_here;
                break;
            }
#else
            if (inside_solid(q, s0, -s.z + to_centre)) {
                ++blocked;
#ifdef AO_BENT_NORMALS
                ray_blocked = true;
#endif
                break;
            }
#endif
        } while (++j < steps);
#ifdef AO_BENT_NORMALS
        bent_sum += ray_blocked ? vec3(0.0) : dir;
        bent_open += dir;
#endif
#ifdef AO_SSDO
        float gradient = max(dot(dir, directional.up_view.xyz), 0.0);
        gradient_open += gradient;
        gradient_visible += ray_blocked ? 0.0 : gradient;
        if (ray_blocked) {
            // The face the ray meets: the entry when it runs away from the camera along the
            // blocking pixel's view ray, else the peeled exit.
            vec2 hit_pc = vec2(hit_q) + 0.5;
            vec3 axis = view_position(hit_pc, 1.0) - view_position(hit_pc, 0.0);
            bool hits_exit = meets_exit(dir, axis, hit_exit_peeled);
            int face_layer = hits_exit ? hit_layer + 1 : hit_layer;
            vec2 face_normal;
            vec3 face_albedo;
            fetch_surface(min(face_layer, ao.layer_count - 1), hit_q, face_normal, face_albedo);
            vec3 face = view_position(hit_pc, hits_exit ? hit_exit_depth : hit_entry_depth);
            bounce_sum += face_direct_radiance(face_layer, face_normal, face_albedo, face, position, hit_q);
        }
#endif
    } while (++i < dirs);
    store_ao(p, 1.0 - float(blocked) / float(dirs));
#ifdef AO_BENT_NORMALS
    vec4 bent = bent_normal_value(bent_sum, bent_open, 1.0 / float(dirs), n);
#ifdef AO_SSDO
    float k = 1.0 - float(blocked) / float(dirs);
    store_directional(p, bent, sky_irradiance(k, gradient_visible, gradient_open, n),
                      PI * bounce_sum / float(dirs), n);
#else
    store_directional(p, bent, vec3(0.0), vec3(0.0), n);
#endif
#endif
}
