#version 460
// The fetch floor (docs/conventions.md): per pixel, the depth fetches of an AO configuration
// (`directions` samples x `steps`, at each sample the layers front to back up to the first
// empty one, as the kernels walk them), at positions spread over the same projected radius,
// with no AO math. Like the kernels it skips sky pixels and receivers whose radius is below a
// pixel, and a sample off the image fetches nothing. It is an upper bound of a kernel's
// fetches: the kernels also stop early where a sample misses the radius sphere or a ray is
// blocked, which depends on the AO math itself. On lavapipe texel fetches dominate a kernel's
// cost, so a kernel's time over this floor shows what its arithmetic costs.
#include "ao_common.glsl"

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    vec3 position;
    float depth;
    if (!load_receiver(p, position, depth)) return;
    float radius_px = min(ao.radius_world * px_per_world(depth), ao.radius_px_max);
    if (!(radius_px >= 1.0)) {
        imageStore(out_ao, p, vec4(1.0));
        return;
    }
    float rot = pixel_noise(p, 0u);
    float acc = 0.0;
    int samples = max(ao.directions, 1) * max(ao.steps, 1);
    // Do-while loops, as the kernels': llvmpipe runs a `for` loop's body once more after its
    // test has sent every lane out (solid_entry in include/ao_common.glsl), which would add a
    // sample's fetches to the floor.
    int i = 0;
    do {
        float phi = 2.0 * PI * fract(float(i) * 0.6180339887 + rot);
        float r = radius_px * sqrt((float(i) + 0.5) / float(samples));
        ivec2 q = p + ivec2(r * vec2(cos(phi), sin(phi)));
        // Layer 0 with a constant index, as the kernels fetch it: stored_depth with a variable
        // index is a switch over the eight bindings, which lavapipe runs in full, so a floor
        // that paid it for layer 0 too would be several times dearer than the kernels' own
        // fetch and flatter them (hbao measured 0.7x such a floor).
        float s0 = stored_depth(0, q);
        if (is_empty_depth(s0)) continue;
        acc += s0;
        if (ao.layer_count > 1) {
            int k = 1;
            do {
                float s = stored_depth(k, q);
                if (is_empty_depth(s)) break;
                acc += s;
            } while (++k < ao.layer_count);
        }
    } while (++i < samples);
    // The sum must reach memory, or the compiler would drop the fetches.
    imageStore(out_ao, p, vec4(acc));
}
