// Shared by every AO kernel: the parameter block (mirrored by `AoParams` in src/ao/params.rs,
// checked by a layout test), the bindings, view-space reconstruction and projection, the
// multi-layer occupancy rule, and noise.
#ifndef LAYERED_AO_AO_COMMON_GLSL
#define LAYERED_AO_AO_COMMON_GLSL

#include "common.glsl"
#include "gbuffer.glsl"
#include "noise.glsl"
#include "limits.glsl"

#define PI 3.14159265358979

layout(local_size_x = WORKGROUP_SIZE_PX, local_size_y = WORKGROUP_SIZE_PX) in;

layout(set = 0, binding = 0, std140) uniform AoParams {
    ivec2 size_px;
    vec2 inv_size_px;
    // View-space half extent of the image per unit of view depth (perspective: tan of the half
    // field of view in x and y; 0 for orthographic) ...
    vec2 half_extent_per_depth;
    // ... and at depth 0 (orthographic: half the view width and height; 0 for perspective).
    vec2 half_extent_const;
    float radius_world;
    // Screen-space radius clamp: a huge radius (close-up) would otherwise sample the whole
    // screen and thrash the cache.
    float radius_px_max;
    // Method-specific bias: HBAO/GTAO an angle bias in radians, SSAO a depth bias as a fraction
    // of the radius.
    float bias;
    // Exponent applied to the final k_A (1 = physically based, > 1 darkens).
    float intensity;
    int directions;
    int steps;
    // Layers actually present (1..MAX_LAYERS); slots above are bound to layer 0 and never read.
    int layer_count;
    // Rotates the per-pixel noise each frame (temporal filtering); 0 for a single frame.
    uint frame_index;
    // Thickness assumed behind a front face whose exit is not among the layers; +inf reproduces
    // the single-layer "infinitely thick wall" assumption.
    float thickness_world;
    // HBAO only: the outer fraction of the radius over which its attenuation W falls from 1 to 0
    // (1 = the classic W(r) = 1 - r^2 / R^2 over the whole radius).
    float falloff_fraction;
    // 1 when the layers from layer_count on were peeled and are known to be empty within this
    // dispatch's reach (the single-layer tile list, include/tiles.glsl): an open surface's
    // missing exit is then evidence of nothing behind it, as if the empty layer had been read.
    int deeper_layers_empty;
    // Where this dispatch's tile list starts in the tile buffer; < 0: the dispatch covers the
    // whole image (no tile list).
    int tile_list_offset;
    // The image's place in the G-buffer, which may extend beyond it by a guard band: G-buffer
    // texel = image pixel + gbuffer_origin_px. Every computation stays in image pixels; only
    // fetches reach the border, so occluders just off screen are seen (origin 0 and size
    // size_px without a guard band).
    ivec2 gbuffer_origin_px;
    ivec2 gbuffer_size_px;
    // Receivers where full_radius_world spans fewer than full_radius_below_px pixels take it
    // instead of radius_world (0: never). Dual resolution's small term: where the full radius
    // covers a few pixels, its half-resolution term resolves nothing, and at full resolution the
    // whole radius costs what the small one does (the sample count is fixed).
    float full_radius_world;
    float full_radius_below_px;
    int full_directions;
    int full_steps;
} ao;

layout(set = 0, binding = 1, r32f) uniform writeonly image2D out_ao;
layout(set = 0, binding = 2) uniform sampler2D layer_depth[MAX_LAYERS];
#ifdef AO_USES_NORMALS
layout(set = 0, binding = 3) uniform sampler2D layer0_normal;
#endif

// Whether image pixel q (which may lie off screen) has a texel in the G-buffer.
bool in_gbuffer(ivec2 q) {
    return inside(q + ao.gbuffer_origin_px, ao.gbuffer_size_px);
}

// Stored depth of layer k at image pixel q (EMPTY beyond the G-buffer: what it does not hold
// never occludes). The switch keeps every array index a constant: indexing a sampler array with
// a variable needs shaderSampledImageArrayDynamicIndexing, which lavapipe does not have.
#if MAX_LAYERS != 8
#error "stored_depth names each of 8 layers: extend its switch to MAX_LAYERS"
#endif
float stored_depth(int k, ivec2 q) {
    if (!in_gbuffer(q)) return 1.0 / 0.0;
    q += ao.gbuffer_origin_px;
    switch (k) {
    case 0: return texelFetch(layer_depth[0], q, 0).x;
    case 1: return texelFetch(layer_depth[1], q, 0).x;
    case 2: return texelFetch(layer_depth[2], q, 0).x;
    case 3: return texelFetch(layer_depth[3], q, 0).x;
    case 4: return texelFetch(layer_depth[4], q, 0).x;
    case 5: return texelFetch(layer_depth[5], q, 0).x;
    case 6: return texelFetch(layer_depth[6], q, 0).x;
    default: return texelFetch(layer_depth[7], q, 0).x;
    }
}

// View-space position of the point at view depth d on the primary ray through `pixel`
// (fractional pixel coordinates; pixel centres at +0.5, row 0 at the top of the image).
vec3 view_position(vec2 pixel, float d) {
    vec2 uv = pixel * ao.inv_size_px;
    vec2 ndc = vec2(2.0 * uv.x - 1.0, 1.0 - 2.0 * uv.y);
    return vec3(ndc * (ao.half_extent_per_depth * d + ao.half_extent_const), -d);
}

// Whether a receiver with `px_per_unit` pixels per world unit takes the full radius and the
// full sample counts (see full_radius_world).
bool takes_full_radius(float px_per_unit) {
    return ao.full_radius_world * px_per_unit < ao.full_radius_below_px;
}

// The radius of such a receiver.
float receiver_radius_world(float px_per_unit) {
    return takes_full_radius(px_per_unit) ? ao.full_radius_world : ao.radius_world;
}

// Its directions and steps.
int receiver_directions(float px_per_unit) {
    return max(takes_full_radius(px_per_unit) ? ao.full_directions : ao.directions, 1);
}
int receiver_steps(float px_per_unit) {
    return max(takes_full_radius(px_per_unit) ? ao.full_steps : ao.steps, 1);
}

// Fractional pixel coordinates of a view-space point (the inverse of view_position).
vec2 project_px(vec3 p) {
    float d = -p.z;
    vec2 ndc = p.xy / (ao.half_extent_per_depth * d + ao.half_extent_const);
    return vec2(ndc.x * 0.5 + 0.5, 0.5 - 0.5 * ndc.y) * vec2(ao.size_px);
}

// Pixels per world unit at view depth d (vertically).
float px_per_world(float d) {
    return 0.5 * float(ao.size_px.y) / (ao.half_extent_per_depth.y * d + ao.half_extent_const.y);
}

// The multi-layer rule: is view depth d inside solid matter at pixel q?
// Walking the layers front to back, a front-facing layer at depth z opens a solid interval that
// ends at the next layer if that one is back-facing (the object's exit), and otherwise at
// z + thickness_world (no exit among the layers: assumed thickness). Free space behind an exit
// is free, so a floating object no longer darkens the wall behind it.
// Layer 0 opens an interval whatever its facing (is_entry_layer): a back face seen first means
// the camera is inside a closed object or looks through a hole the near plane cut, and either
// way the camera sees that face across free space. The reference's primary ray hits it and
// takes its normal flipped towards the camera, so for AO it is a surface like any other, with
// matter behind it; reading it as an exit would fill everything in front of it and darken
// every receiver that sees it.
bool is_entry_layer(int k, float stored) {
    return k == 0 || is_front_facing(stored);
}

// The rule applied to view depth d at pixel q, from one walk of q's layers: whether d is inside
// solid matter, and the view depth at which that solid begins (the nearest entry layer at or in
// front of d). `s0` is layer 0's stored depth at q, fetched by the caller with a constant
// index. Each deeper layer is fetched once: the next layer, read to find an entry's exit, is
// carried into the next step. On lavapipe `stored_depth(k, q)` with a variable k is a switch
// over the eight layer bindings that runs in full, so fetching a layer twice, or layer 0
// through it, was most of a kernel's cost (ssao: AO time over the fetch floor 2.78 -> 1.51,
// ssao-normal 2.02 -> 1.30, identical output). The walk ends at an empty layer or at one behind
// d; d is inside when any entry layer on the way holds it in its interval.
//
// Step k closes layer k - 1's interval with layer k (+inf past the last layer), in a do-while
// loop of at most layer_count steps. On llvmpipe control flow skips work only at a loop's end:
// an `if` body runs under a lane mask whatever its condition, and a `for` loop runs its body
// once more after its test at the top has sent every lane out (a loop with no trips runs it
// once). The earlier form, a `for` loop over every layer fetching layer k + 1 under
// `k + 1 < layer_count`, so paid one eight-binding switch more per sample than it needed,
// even with one layer; the do-while's test at its end leaves as soon as every lane's walk has
// ended. Measured with ssao (cornell, spheres, thin; K = 1 and 4; low and high; 160 x 120;
// geometric mean of AO time over the fetch floor, each the minimum of 40 single-frame
// submissions): 1.75 to 2.00 -> 1.45 to 1.49 with ssao's pair loop made a do-while too,
// identical output. Wrapping a loop in `if (ao.layer_count > 1)` measured no faster; with one
// layer the remaining step still costs (removing it: AO over floor 1.3-2.0 -> 0.4-1.1 at K =
// 1), which only a shader specialised on the layer count could save.
//
// `closed_exit` is the view depth of the deepest peeled exit in front of d whose interval does
// not hold d (-1 if there is none): where d is free, the nearest matter in front of it at q
// ends there, which a kernel can compare with the receiver's depth.
bool solid_entry(ivec2 q, float s0, float d, out float entry, out float closed_exit) {
    entry = 0.0;
    closed_exit = -1.0;
    bool inside = false;
    // Layer k - 1's stored depth; the walk goes on while it is present and not behind d.
    float s = s0;
    bool walking = ao.layer_count > 0 && !is_empty_depth(s) && linear_depth(s) <= d;
    int k = 1;
    do {
        float next = k < ao.layer_count ? stored_depth(k, q) : 1.0 / 0.0;
        if (walking && is_entry_layer(k - 1, s)) {
            float z = linear_depth(s);
            entry = z;
            bool peeled_exit = !is_empty_depth(next) && !is_front_facing(next);
            float exit_depth = peeled_exit ? linear_depth(next) : z + ao.thickness_world;
            inside = inside || d <= exit_depth;
            closed_exit = peeled_exit && d > exit_depth ? exit_depth : closed_exit;
        }
        s = next;
        walking = walking && !is_empty_depth(s) && linear_depth(s) <= d;
        ++k;
    } while (walking && k <= ao.layer_count);
    return inside;
}

bool solid_entry(ivec2 q, float s0, float d, out float entry) {
    float closed_exit;
    return solid_entry(q, s0, d, entry, closed_exit);
}

bool inside_solid(ivec2 q, float s0, float d) {
    float entry;
    return solid_entry(q, s0, d, entry);
}

// Interleaved gradient noise in [0, 1), each salt advancing by its own step per frame
// (include/noise.glsl).
float pixel_noise(ivec2 p, uint salt) {
    return frame_noise(p, salt, ao.frame_index);
}

// A second, decorrelated noise value (R2 sequence offset of the first).
float pixel_noise2(ivec2 p, uint salt) {
    return fract(pixel_noise(p, salt) + 0.7548776662 * float((p.x * 3 + p.y * 5) & 15));
}

// Writes k_A, clamped to [0, 1] and made finite whatever happened upstream.
void store_ao(ivec2 p, float k) {
    k = (isnan(k) || isinf(k)) ? 1.0 : clamp(k, 0.0, 1.0);
    k = pow(k, max(ao.intensity, 0.0));
    imageStore(out_ao, p, vec4(k));
}

// Common prologue: returns false (after writing 1.0 for sky) when there is nothing to shade.
bool load_receiver(ivec2 p, out vec3 position, out float depth) {
    position = vec3(0.0);
    depth = 0.0;
    if (!inside(p, ao.size_px)) return false;
    float s = stored_depth(0, p);
    if (is_empty_depth(s)) {
        imageStore(out_ao, p, vec4(1.0));
        return false;
    }
    depth = linear_depth(s);
    position = view_position(vec2(p) + 0.5, depth);
    return true;
}

#ifdef AO_USES_NORMALS
// The receiver's view-space normal, flipped to face the camera like the reference's.
vec3 load_normal(ivec2 p, vec3 position) {
    vec3 n = oct_decode(texelFetch(layer0_normal, p + ao.gbuffer_origin_px, 0).xy);
    // Perspective: towards the eye is -position; orthographic: +Z.
    vec3 to_eye = ao.half_extent_const.y > 0.0 ? vec3(0.0, 0.0, 1.0) : -position;
    return dot(n, to_eye) < 0.0 ? -n : n;
}
#endif

// --- Solid intervals along a sample pixel's view ray (hbao and gtao) ---
// The same rule, enumerating the intervals instead of testing one depth, so that a horizon
// kernel can see where each occluder starts and ends. Each kernel walks the layers in its own
// loop (hbao.comp, gtao.comp: one fetch per layer, its band computed inside the loop); an
// interval's entry is a front-facing layer (or layer 0 whatever its facing), its exit the next
// layer when that one is back-facing, else entry + thickness_world (+inf by default: the
// single-layer assumption). The exit kind says how much the layers know about the exit:
#define EXIT_PEELED 0  // the exit is a peeled back face
#define EXIT_OPEN 1    // the next layer was peeled and is empty: an open surface (a wall, a
                       // floor) with nothing behind it, so the assumed thickness is all there is
#define EXIT_UNKNOWN 2 // the next layer was not peeled (the last layer, every layer when K = 1),
                       // or it is another front face: what lies behind is not known

// The view ray through the centre of pixel q as an affine function of view depth,
// view_position(qc, d) = origin + d * axis (perspective: origin 0; orthographic: axis -Z), and
// the view-depth range [d_near, d_far] of its chord through the sphere of radius `radius_world`
// around `centre`. Returns false when the ray misses the sphere: no point seen through q can
// then be within the radius, and the kernels skip the fetch. The chord is computed from the
// closest point of the ray, not the textbook quadratic, which cancels catastrophically when
// the receiver is far from the camera compared with the radius.
bool view_ray_sphere(vec2 qc, vec3 centre, float radius_world, out vec3 origin, out vec3 axis,
                     out vec2 chord_depth) {
    origin = view_position(qc, 0.0);
    axis = view_position(qc, 1.0) - origin;
    chord_depth = vec2(0.0);
    float axis_len2 = dot(axis, axis);
    float closest_depth = dot(centre - origin, axis) / axis_len2;
    vec3 off_ray = origin + closest_depth * axis - centre;
    float half_chord2 = (radius_world * radius_world - dot(off_ray, off_ray)) / axis_len2;
    // Also false for NaN (a degenerate axis).
    if (!(half_chord2 > 0.0)) return false;
    float half_chord = sqrt(half_chord2);
    chord_depth = vec2(closest_depth - half_chord, closest_depth + half_chord);
    return true;
}

// --- Visibility bitmask (used by hbao and gtao) ---
// Sectors of a slice's (gtao) or half slice's (hbao) hemisphere, one bit each in one 32-bit
// word: an occluder's band of angles sets the sectors it covers, so separate occluders with
// free space between them (a slab in front of a wall) block only their own angles.
#define SECTORS 32

// Sectors [first, end) as bits.
uint sector_bits(int first, int end) {
    first = clamp(first, 0, SECTORS);
    end = clamp(end, first, SECTORS);
    uint run = end - first == 32 ? ~0u : ((1u << uint(end - first)) - 1u);
    return run << uint(min(first, 31));
}

#endif
