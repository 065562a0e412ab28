// The fragment stage of depth peeling, shared by peel.frag (depth + normal),
// peel_depth_only.frag (methods that need no normals get no normal buffer at all) and
// peel_albedo.frag (depth, normal and the albedo SSDO reads).
// The depth test keeps the nearest fragment that survives the discard below, so layer k is the
// nearest surface strictly behind layer k-1.
#ifndef LAYERED_AO_PEEL_FRAGMENT_GLSL
#define LAYERED_AO_PEEL_FRAGMENT_GLSL
#include "gbuffer.glsl"
#include "peel_params.glsl"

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
    // The face normal from the screen-space derivatives of the view position, for meshes whose
    // vertex normals are degenerate. Computed first, in uniform control flow: derivatives are
    // undefined after a non-uniform discard or branch. Screen x runs along view +X and screen
    // y (rows downwards) along view -Y, so dFdy x dFdx points towards the camera on every
    // visible surface; gl_FrontFacing turns that into the winding's normal, which is what the
    // ray caster falls back to (`Hit::shading_normal`).
    vec3 towards_camera = cross(dFdy(view_position), dFdx(view_position));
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
    vec3 n = view_normal;
    float len = length(n);
    if (len > 0.0 && !isnan(len) && !isinf(len)) {
        n /= len;
    } else {
        // Zero-length normals (GpuMesh::upload makes NaN ones zero) fall back to the face
        // normal, as the reference does; where the derivatives give no direction either (a
        // sliver), to facing the camera. Either way no NaN reaches a kernel.
        float face_len = length(towards_camera);
        n = (face_len > 0.0 && !isnan(face_len) && !isinf(face_len))
            ? (gl_FrontFacing ? 1.0 : -1.0) * towards_camera / face_len
            : vec3(0.0, 0.0, 1.0);
    }
    out_normal = oct_encode(n);
#endif
#ifdef PEEL_ALBEDO
    out_albedo = vec4(clamp(vertex_albedo, 0.0, 1.0), 1.0);
#endif
}

#endif
