// Directional outputs of the normal-reading AO kernels (gtao, hbao, ssao-normal): bent normals
// and screen-space directional occlusion (SSDO), taken from the same visibility the kernel's k_A
// integrates (a slice bitmask, or the marched rays), so nothing is sampled twice.
//
// For the receiver x with camera-facing normal n, radius R and visibility v_R (src/ao/directional.rs
// has the definitions):
// - bent normal b = normalize(Integral v_R w cos(theta) dw), b = n where everything is blocked;
// - E_sky = Integral v_R L_sky(w) cos(theta) dw, with L_sky(w) = L_h + (L_z - L_h) max(0, w . up);
// - E_bounce = Integral (1 - v_R) L_direct(h(x, w)) cos(theta) dw, h the surface that blocks w,
//   L_direct(y) = rho_y / pi E_sun max(0, n_y . l) with n_y facing x;
// - L_ssdo = rho_x / pi (E_sky + E_bounce).
//
// Variants: AO_BENT_NORMALS adds the bent normal output; AO_SSDO (which needs AO_BENT_NORMALS)
// adds SSDO, its inputs (every layer's normal and albedo) and its lighting. Their bindings follow
// the kernel's own, so a kernel without them keeps its layout. Included after ao_common.glsl and
// tiles.glsl.
#ifndef LAYERED_AO_DIRECTIONAL_GLSL
#define LAYERED_AO_DIRECTIONAL_GLSL

#define DIRECTIONAL_BINDING (TILE_LIST_BINDING + 1)

// xyz: the bent normal in view space, unit length; w: |Integral v_R w cos(theta) dw| / pi, the
// length of the mean unoccluded direction (2/3 on an open surface, 0 fully occluded). Sky: 0.
layout(set = 0, binding = DIRECTIONAL_BINDING, rgba16f) uniform writeonly image2D out_bent;

#ifdef AO_SSDO
// Lighting in view space and what the dispatch writes (src/ao/directional.rs `DirectionalPush`).
layout(push_constant) uniform DirectionalParams {
    // World +Y (the sky's up) and the unit direction towards the sun, in view space.
    vec4 up_view;
    vec4 sun_view;
    // E_sun, L_h and L_z, linear RGB.
    vec4 sun_irradiance;
    vec4 sky_horizon;
    vec4 sky_zenith;
    // x: 1 to write out_bent (0: it is a placeholder); y: 1 to write radiance and layer 0's
    // direct light, 0 to write the irradiances E_sky and E_bounce (dual resolution's terms);
    // z: 1 when layer 0's direct light is an image (an engine's), 0 to compute it; w: texels
    // of the surface images per pixel of this dispatch's G-buffer (1, or 2 at half resolution).
    ivec4 flags;
    // Size of the surface images (normals and albedo) in texels.
    ivec2 surface_size_px;
    ivec2 reserved;
} directional;

// Radiance L_ssdo (compose) or E_sky (irradiance mode), rgb; w 1 on surfaces.
layout(set = 0, binding = DIRECTIONAL_BINDING + 1, rgba16f) uniform writeonly image2D out_ssdo;
// Layer 0's L_direct (compose) or E_bounce (irradiance mode), rgb; w 1 on surfaces.
layout(set = 0, binding = DIRECTIONAL_BINDING + 2, rgba16f) uniform writeonly image2D out_aux;
// Every layer's normal (RG16F octahedral, view space, as stored) and albedo (rgb, linear).
layout(set = 0, binding = DIRECTIONAL_BINDING + 3) uniform sampler2D layer_normal[MAX_LAYERS];
layout(set = 0, binding = DIRECTIONAL_BINDING + 4) uniform sampler2D layer_albedo[MAX_LAYERS];
// An engine's direct light of layer 0 (flags.z), else any image, never read.
layout(set = 0, binding = DIRECTIONAL_BINDING + 5) uniform sampler2D layer0_direct;
#endif

// The antiderivatives, zero at theta = 0, of cos(theta - gamma) |sin theta| times cos theta
// (x) and sin theta (y): over a run of a slice's directions w(theta) = v cos theta + e sin theta
// they give Integral w cos dw / |n_p| along v (x) and e (y). With c = cos theta, s = sin theta,
// for theta >= 0: ((1 - c^3) cos gamma + s^3 sin gamma) / 3 and
// s^3 cos gamma / 3 + sin gamma (2/3 - c + c^3 / 3); negated for theta < 0, where |sin| = -sin.
vec2 slice_direction_integral(float theta, vec2 cos_sin_gamma) {
    float c = cos(theta);
    float s = sin(theta);
    float c3 = c * c * c;
    float s3 = s * s * s;
    vec2 f = vec2(((1.0 - c3) * cos_sin_gamma.x + s3 * cos_sin_gamma.y) / 3.0,
                  s3 * cos_sin_gamma.x / 3.0 + cos_sin_gamma.y * (2.0 / 3.0 - c + c3 / 3.0));
    return theta < 0.0 ? -f : f;
}

// x turned by the rotation that takes the unit vector `from` onto the unit vector `to`
// (Rodrigues, with a = from x to: x + a x x + a x (a x x) / (1 + from . to)).
vec3 rotate_onto(vec3 x, vec3 from, vec3 to) {
    vec3 a = cross(from, to);
    float c = dot(from, to);
    return c > -0.999 ? x + cross(a, x) + cross(a, cross(a, x)) / (1.0 + c) : x;
}

// The bent normal from the sum B of w cos over the unoccluded directions (any positive scale),
// the same sum B_open over every direction the pixel's slices or rays cover, and the scale
// that makes B Integral v_R w cos dw / pi: b = normalize(R B), or n where nothing is
// unoccluded. A few slices or rays cover the hemisphere unevenly, so B_open leans off n by
// up to several degrees; R, the rotation taking B_open onto n, takes that lean out of B
// (exact on an open surface at any sample count, as the k_A ratio is).
vec4 bent_normal_value(vec3 bent_sum, vec3 open_sum, float to_unit, vec3 n) {
    float open_len = length(open_sum);
    if (open_len > 1e-6 && !isnan(open_len) && !isinf(open_len)) bent_sum = rotate_onto(bent_sum, open_sum / open_len, n);
    float len = length(bent_sum);
    bool usable = len > 1e-6 && !isnan(len) && !isinf(len);
    vec3 b = usable ? bent_sum / len : n;
    float strength = usable ? clamp(len * to_unit, 0.0, 1.0) : 0.0;
    return vec4(b, isnan(strength) ? 0.0 : strength);
}

#ifdef AO_SSDO
// The lobe overlap J(alpha) = Integral over the sphere of max(0, w . n) max(0, w . up) dw, for
// cos(alpha) = n . up: (2/3) ((pi - alpha) cos alpha + sin alpha) (src/lighting.rs).
float lobe_overlap(float cos_alpha) {
    float c = clamp(cos_alpha, -1.0, 1.0);
    return (2.0 / 3.0) * ((PI - acos(c)) * c + sqrt(max(1.0 - c * c, 0.0)));
}

// E_open(n): the whole sky's irradiance on a surface of unit normal n (view space).
vec3 open_sky_irradiance(vec3 n) {
    return PI * directional.sky_horizon.rgb + (directional.sky_zenith.rgb - directional.sky_horizon.rgb) * lobe_overlap(dot(n, directional.up_view.xyz));
}

// L_direct = rho / pi E_sun max(0, n . l) for a normal already facing the viewer.
vec3 direct_radiance(vec3 albedo, vec3 n_facing) {
    return albedo / PI * directional.sun_irradiance.rgb * max(dot(n_facing, directional.sun_view.xyz), 0.0);
}

// The surface images' texel that holds image pixel q's surfaces (at half resolution the
// full-resolution texel at the top-left of q's 2x2 block).
ivec2 surface_texel(ivec2 q) {
    return clamp((q + ao.gbuffer_origin_px) * directional.flags.w, ivec2(0), directional.surface_size_px - 1);
}

// Layer k's stored normal (octahedral) and albedo at image pixel q. A switch keeps the array
// indices constant (as stored_depth in ao_common.glsl).
void fetch_surface(int k, ivec2 q, out vec2 normal_oct, out vec3 albedo) {
    ivec2 t = surface_texel(q);
    switch (k) {
    case 0: normal_oct = texelFetch(layer_normal[0], t, 0).xy; albedo = texelFetch(layer_albedo[0], t, 0).rgb; break;
    case 1: normal_oct = texelFetch(layer_normal[1], t, 0).xy; albedo = texelFetch(layer_albedo[1], t, 0).rgb; break;
    case 2: normal_oct = texelFetch(layer_normal[2], t, 0).xy; albedo = texelFetch(layer_albedo[2], t, 0).rgb; break;
    case 3: normal_oct = texelFetch(layer_normal[3], t, 0).xy; albedo = texelFetch(layer_albedo[3], t, 0).rgb; break;
    case 4: normal_oct = texelFetch(layer_normal[4], t, 0).xy; albedo = texelFetch(layer_albedo[4], t, 0).rgb; break;
    case 5: normal_oct = texelFetch(layer_normal[5], t, 0).xy; albedo = texelFetch(layer_albedo[5], t, 0).rgb; break;
    case 6: normal_oct = texelFetch(layer_normal[6], t, 0).xy; albedo = texelFetch(layer_albedo[6], t, 0).rgb; break;
    default: normal_oct = texelFetch(layer_normal[7], t, 0).xy; albedo = texelFetch(layer_albedo[7], t, 0).rgb; break;
    }
}

// The direct light that the surface of layer `layer` at pixel q, at view-space point y, sends
// towards the receiver at `receiver`: its normal turned to face the receiver (both sides of a
// surface reflect, as in the reference), or an engine's image for layer 0.
vec3 face_direct_radiance(int layer, vec2 normal_oct, vec3 albedo, vec3 y, vec3 receiver, ivec2 q) {
    if (layer == 0 && directional.flags.z != 0) return texelFetch(layer0_direct, surface_texel(q), 0).rgb;
    vec3 n = oct_decode(normal_oct);
    n = dot(n, receiver - y) < 0.0 ? -n : n;
    vec3 l = direct_radiance(albedo, n);
    return any(isnan(l)) || any(isinf(l)) ? vec3(0.0) : l;
}

// Which face of a solid interval a ray from the receiver meets first: the entry (a front face,
// which parts the solid from the camera's side) when the ray runs away from the camera along
// the sample's view ray, else the peeled exit (a back face) when there is one.
bool meets_exit(vec3 to_point, vec3 view_axis, bool exit_peeled) {
    return exit_peeled && dot(to_point, view_axis) < 0.0;
}

// Integral over [a, b] of max(0, w . up) cos(theta - gamma) |sin theta| d theta in a slice whose
// directions are w(theta) = v cos theta + e sin theta, with up's slice components
// up_ve = (up . v, up . e): w . up = |up_ve| cos(theta - beta), positive on
// (beta - pi/2, beta + pi/2) modulo 2 pi. [a, b] lies in [-pi, pi], which meets that interval
// and at most one of its copies shifted by 2 pi.
float slice_sky_integral(float a, float b, vec2 up_ve, vec2 cos_sin_gamma) {
    float beta = dot(up_ve, up_ve) > 0.0 ? atan(up_ve.y, up_ve.x) : 0.0;
    float lo = beta - 0.5 * PI;
    float hi = beta + 0.5 * PI;
    float shift = beta > 0.0 ? -2.0 * PI : 2.0 * PI;
    float sum = 0.0;
    for (int copy = 0; copy < 2; ++copy) {
        float o = copy == 0 ? 0.0 : shift;
        float x0 = max(a, lo + o);
        float x1 = min(b, hi + o);
        if (x1 > x0) {
            vec2 f = slice_direction_integral(x1, cos_sin_gamma) - slice_direction_integral(x0, cos_sin_gamma);
            sum += dot(up_ve, f);
        }
    }
    return max(sum, 0.0);
}

// E_sky from the visibility's two parts: pi L_h k (the uniform part) and the gradient's
// Integral v_R max(0, w . up) cos dw, estimated as J(alpha) times the ratio of its sum over the
// unoccluded directions to its sum over all of them (exact on an open surface at any sample
// count, as the kernels' k_A ratio is).
vec3 sky_irradiance(float k, float gradient_visible, float gradient_open, vec3 n) {
    float ratio = gradient_open > 1e-7 ? clamp(gradient_visible / gradient_open, 0.0, 1.0) : 0.0;
    vec3 e = PI * directional.sky_horizon.rgb * k
           + (directional.sky_zenith.rgb - directional.sky_horizon.rgb) * lobe_overlap(dot(n, directional.up_view.xyz)) * ratio;
    return max(e, vec3(0.0));
}

vec3 finite_or_zero(vec3 v) {
    return any(isnan(v)) || any(isinf(v)) ? vec3(0.0) : max(v, vec3(0.0));
}
#endif

// Writes the directional outputs of a surface pixel. bent: bent_normal_value's result;
// e_sky / e_bounce: the irradiances (SSDO only); n: the receiver's camera-facing normal.
void store_directional(ivec2 p, vec4 bent, vec3 e_sky, vec3 e_bounce, vec3 n) {
    bool bent_ok = !any(isnan(bent)) && !any(isinf(bent));
    bent = bent_ok ? bent : vec4(n, 0.0);
#ifdef AO_SSDO
    if (directional.flags.x != 0) imageStore(out_bent, p, bent);
    e_sky = finite_or_zero(e_sky);
    e_bounce = finite_or_zero(e_bounce);
    if (directional.flags.y != 0) {
        vec2 normal_oct;
        vec3 albedo;
        fetch_surface(0, p, normal_oct, albedo);
        vec3 direct = directional.flags.z != 0 ? texelFetch(layer0_direct, surface_texel(p), 0).rgb : direct_radiance(albedo, n);
        imageStore(out_ssdo, p, vec4(finite_or_zero(albedo / PI * (e_sky + e_bounce)), 1.0));
        imageStore(out_aux, p, vec4(finite_or_zero(direct), 1.0));
    } else {
        imageStore(out_ssdo, p, vec4(e_sky, 1.0));
        imageStore(out_aux, p, vec4(e_bounce, 1.0));
    }
#else
    imageStore(out_bent, p, bent);
#endif
}

// The directional outputs of a sky pixel: 0.
void store_directional_sky(ivec2 p) {
#ifdef AO_SSDO
    if (directional.flags.x != 0) imageStore(out_bent, p, vec4(0.0));
    imageStore(out_ssdo, p, vec4(0.0));
    imageStore(out_aux, p, vec4(0.0));
#else
    imageStore(out_bent, p, vec4(0.0));
#endif
}

// A receiver whose radius covers less than a pixel: nothing found, so everything is open.
void store_directional_open(ivec2 p, vec3 n) {
#ifdef AO_SSDO
    store_directional(p, vec4(n, 2.0 / 3.0), open_sky_irradiance(n), vec3(0.0), n);
#else
    store_directional(p, vec4(n, 2.0 / 3.0), vec3(0.0), vec3(0.0), n);
#endif
}

#endif
