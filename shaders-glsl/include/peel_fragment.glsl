// The fragment stage of depth peeling, shared by peel.frag (depth + normal),
// peel_depth_only.frag (methods that need no normals get no normal buffer at all) and
// peel_albedo.frag (depth, normal and the albedo SSDO reads).
// The depth test keeps the nearest fragment that survives the discard below, so layer k is the
// nearest surface strictly behind layer k-1.
#ifndef LAYERED_AO_PEEL_FRAGMENT_GLSL
#define LAYERED_AO_PEEL_FRAGMENT_GLSL
#include "gbuffer.glsl"
#include "peel_params.glsl"
#include "peel_surface.glsl"

layout(location = 0) in vec3 view_position;
#ifndef PEEL_DEPTH_ONLY
layout(location = 1) in vec3 view_normal;
#endif
#ifdef PEEL_ALBEDO
layout(location = 2) in vec3 vertex_albedo;
#endif

// Layer k-1's stored depth (unused for the first layer).
layout(set = 0, binding = 0) uniform sampler2D previous_depth;

layout(location = 0) out float out_depth;
#ifndef PEEL_DEPTH_ONLY
layout(location = 1) out vec2 out_normal;
#endif
#ifdef PEEL_ALBEDO
// Linear RGB in an RGBA8 UNORM attachment; alpha 1 marks a surface (empty texels are 0).
layout(location = 2) out vec4 out_albedo;
#endif

void main() {
#ifndef PEEL_DEPTH_ONLY
    vec3 towards_camera = peel_towards_camera(view_position);
#endif
    float d = -view_position.z;
    if (params.has_previous != 0) {
        float previous = texelFetch(previous_depth, ivec2(gl_FragCoord.xy), 0).x;
        // An empty previous texel is +inf: nothing lies behind it, so everything is discarded.
        float prev = linear_depth(previous);
        float gap = max(params.relative_epsilon * prev, params.min_separation_world);
        // Written as !(a > b) so that NaN (degenerate input) is discarded too.
        if (!(d > prev + gap)) discard;
    }
    out_depth = gl_FrontFacing ? d : -d;
#ifndef PEEL_DEPTH_ONLY
    out_normal = oct_encode(peel_normal(view_normal, towards_camera));
#endif
#ifdef PEEL_ALBEDO
    out_albedo = vec4(clamp(vertex_albedo, 0.0, 1.0), 1.0);
#endif
}

#endif
