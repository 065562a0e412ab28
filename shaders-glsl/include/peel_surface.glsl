// What a depth layer stores for one fragment of the peel's vertex stage, shared by the peel
// (peel_fragment.glsl) and the fragment generator's store pass (fragments_store.frag), so that
// both store the same bits for the same fragment.
#ifndef LAYERED_AO_PEEL_SURFACE_GLSL
#define LAYERED_AO_PEEL_SURFACE_GLSL

// The face normal from the screen-space derivatives of the view position, for meshes whose
// vertex normals are degenerate. Call it first, in uniform control flow: derivatives are
// undefined after a non-uniform discard or branch. Screen x runs along view +X and screen y
// (rows downwards) along view -Y, so dFdy x dFdx points towards the camera on every visible
// surface; gl_FrontFacing turns that into the winding's normal, which is what the ray caster
// falls back to (`Hit::shading_normal`).
vec3 peel_towards_camera(vec3 view_position) {
    return cross(dFdy(view_position), dFdx(view_position));
}

// The unit view-space normal a layer stores: the interpolated vertex normal, or where it has
// no length (GpuMesh::upload makes NaN ones zero) the face normal; where the derivatives give
// no direction either (a sliver), facing the camera. Either way no NaN reaches a kernel.
vec3 peel_normal(vec3 view_normal, vec3 towards_camera) {
    vec3 n = view_normal;
    float len = length(n);
    if (len > 0.0 && !isnan(len) && !isinf(len)) {
        return n / len;
    }
    float face_len = length(towards_camera);
    return (face_len > 0.0 && !isnan(face_len) && !isinf(face_len))
        ? (gl_FrontFacing ? 1.0 : -1.0) * towards_camera / face_len
        : vec3(0.0, 0.0, 1.0);
}

#endif
