#version 430 core
// Depth- and normal-aware separable blur of the AO buffer (compute), one axis per dispatch: a
// Gaussian of 2 BLUR_RADIUS + 1 taps (sigma BLUR_RADIUS / 2) whose taps are weighed down by
// * the distance of the tap's point from the centre's tangent plane, relative to the centre's view
//   distance: exp(-|N . (P_tap - P)| / (u_depth_tolerance d)) -- a plane distance, not a depth
//   difference, so that slanted floors blur as much as walls facing the camera;
// * the agreement of the normals, max(N . N_tap, 0)^NORMAL_POWER,
// a cross-bilateral filter (Eisemann & Durand 2004; Petschnigg et al. 2004) guided by the geometry,
// as SSAO blurs have done since Crytek (Mittring 2007). Sky taps weigh 0; sky pixels stay 1.
//
// Defines: LOCAL_SIZE, SCALE (ssao/common.glsl), BLUR_RADIUS (taps per side)

#include "ssao/common.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_geometry;     // view normal, view distance (ssao/prepare.comp)
uniform sampler2D u_source;       // AO, r
uniform ivec2 u_axis;             // (1, 0) or (0, 1)
uniform float u_depth_tolerance;  // fraction of the view distance (SSAO.blur_depth)
layout(r16f, binding = 0) writeonly uniform image2D u_target;

// Exponent on the normals' cosine: taps 30 degrees off weigh 0.32, 45 degrees off 0.06 (chosen so
// that the faces of a box do not mix while a tessellated sphere's do).
#define NORMAL_POWER 8.0

void main() {
    ivec2 q = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_target);
    if (q.x >= size.x || q.y >= size.y) {
        return;
    }
    vec4 g = texelFetch(u_geometry, q, 0);
    float centre = texelFetch(u_source, q, 0).r;
    if (g.w <= 0.0) {
        imageStore(u_target, q, vec4(1.0));
        return;
    }
    vec3 P = view_position(texel_uv(q), g.w);
    float inv_tolerance = 1.0 / (u_depth_tolerance * g.w);
    float inv_two_sigma2 = 2.0 / float(BLUR_RADIUS * BLUR_RADIUS);  // 1 / (2 sigma^2), sigma = r / 2
    float sum = centre;
    float total = 1.0;
    for (int i = -BLUR_RADIUS; i <= BLUR_RADIUS; ++i) {
        if (i == 0) {
            continue;
        }
        ivec2 t = q + u_axis * i;
        if (any(lessThan(t, ivec2(0))) || any(greaterThanEqual(t, size))) {
            continue;
        }
        vec4 gt = texelFetch(u_geometry, t, 0);
        if (gt.w <= 0.0) {
            continue;
        }
        float plane = abs(dot(g.xyz, view_position(texel_uv(t), gt.w) - P));
        float w = exp(-float(i * i) * inv_two_sigma2 - plane * inv_tolerance);
        w *= pow(max(dot(g.xyz, gt.xyz), 0.0), NORMAL_POWER);
        sum += w * texelFetch(u_source, t, 0).r;
        total += w;
    }
    imageStore(u_target, q, vec4(sum / total));
}
