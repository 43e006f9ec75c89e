#version 430 core
// Resolve of the half-resolution reflection trace at full resolution (compute; engine/render/ssr.py,
// SSR.half_res). The trace (ssr/ssr.comp) cast one ray per 2 x 2 block of pixels, from the block's
// pixel q * 2 + u_offset. Each pixel here takes the four traced pixels nearest it, weighted
// bilinearly times how well their surface agrees with its own: the distance of their point from
// this pixel's tangent plane (relative to its view depth, u_depth_tolerance) and the agreement of
// the normals. Reusing the neighbours' rays at full resolution is Stachowiak's resolve (2015,
// "Stochastic Screen-Space Reflections", SIGGRAPH Advances in Real-Time Rendering), here with the
// joint bilateral weights of Kopf et al. 2007 (as ssao/upsample.comp) instead of his BRDF ratio:
// the mip mode has one mirror ray per pixel, not a sampled lobe. Radiance is blended weighted by
// confidence (premultiplied), so a reflection's edge does not darken toward the rays that missed;
// the confidence itself is blended plainly. A pixel no neighbour agrees with (a thin silhouette)
// gets no reflection (confidence 0): the environment alone, rather than another surface's. A
// traced pixel marked unknown (confidence < 0: SSR.reuse had nothing to reuse there) is left out.
//
// Defines: LOCAL_SIZE.

#include "common/math.glsl"
#include "common/camera.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_source;             // the trace: rgb radiance, a confidence, one texel per block
uniform sampler2D u_geometry;           // the traced pixels: view normal, view depth (0: nothing drawn)
uniform sampler2D u_depth;              // full-resolution depth, 0..1
uniform sampler2D u_normal_metallic;    // full-resolution RT1: world normal
uniform sampler2D u_albedo_roughness;   // full-resolution RT0: perceptual roughness in a
uniform mat4 u_inverse_projection;      // clip -> view
uniform mat3 u_view_rotation;           // world -> view
uniform vec2 u_depth_params;            // (P[2][2], P[2][3]): view depth = y / (ndc_z + x)
uniform int u_scale;                    // frame pixels per traced pixel along each axis (2)
uniform ivec2 u_offset;                 // the traced pixel of each block
uniform float u_depth_tolerance;        // plane distance, fraction of the view depth, weighing e^-1
uniform float u_max_roughness;          // above it nothing was traced
layout(rgba16f, binding = 0) writeonly uniform image2D u_target;


// The view-space point of pixel `p` at view depth `d` (a perspective camera: every pixel's ray
// passes through the eye, so the point on the near plane scales to depth d).
vec3 view_at(ivec2 p, ivec2 size, float d) {
    vec4 v = u_inverse_projection * vec4(pixel_center_uv(p, size) * 2.0 - 1.0, -1.0, 1.0);
    vec3 near = v.xyz / v.w;
    return near * (d / -near.z);
}

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_target);
    if (p.x >= size.x || p.y >= size.y) {
        return;
    }
    ivec2 low_size = textureSize(u_source, 0);
    // Traced pixel q sits at q * scale + offset: p is at (p - offset) / scale in traced-pixel units.
    vec2 f = vec2(p - u_offset) / float(u_scale);
    ivec2 base = ivec2(floor(f));
    vec2 frac_f = f - vec2(base);
    ivec2 q[4];
    vec4 r[4];
    bool any_hit = false;
    for (int k = 0; k < 4; ++k) {
        q[k] = clamp(base + ivec2(k & 1, k >> 1), ivec2(0), low_size - 1);
        r[k] = texelFetch(u_source, q[k], 0);
        any_hit = any_hit || r[k].a > 0.0;       // (a < 0: unknown, SSR.reuse found nothing to reuse)
    }
    float depth = texelFetch(u_depth, p, 0).r;
    // No neighbour found anything (most pixels whose rays leave the screen), the sky, or a surface
    // too rough to trace: nothing to resolve.
    if (!any_hit || depth >= 1.0 || texelFetch(u_albedo_roughness, p, 0).a > u_max_roughness) {
        imageStore(u_target, p, vec4(0.0));
        return;
    }
    float d = u_depth_params.y / (depth * 2.0 - 1.0 + u_depth_params.x);
    vec3 P = view_at(p, size, d);
    vec3 N = texelFetch(u_normal_metallic, p, 0).xyz;
    float len = length(N);
    N = len > 0.0 ? u_view_rotation * (N / len) : vec3(0.0, 0.0, 1.0);
    float inv_tolerance = 1.0 / (u_depth_tolerance * max(d, 1e-4));
    // A floor under the bilinear weights: a pixel on a traced pixel whose ray is unknown (with
    // SSR.reuse) takes its neighbours', weighted by their agreement; elsewhere it changes nothing
    // that a half float keeps.
    vec3 radiance = vec3(0.0);
    float confidence = 0.0;
    float total = 0.0;
    float agreement = 0.0;                      // the best agreement of a known neighbour
    for (int k = 0; k < 4; ++k) {
        vec4 g = texelFetch(u_geometry, q[k], 0);
        if (g.w <= 0.0 || r[k].a < 0.0) {
            continue;
        }
        ivec2 c = min(q[k] * u_scale + u_offset, size - 1);
        float plane = abs(dot(N, view_at(c, size, g.w) - P));
        vec2 b = mix(1.0 - frac_f, frac_f, vec2(k & 1, k >> 1));
        float facing = max(dot(N, g.xyz), 0.0);
        facing *= facing;
        facing *= facing;
        float agree = exp(-plane * inv_tolerance) * facing * facing;   // cos^8 of the normals
        agreement = max(agreement, agree);
        float w = max(b.x * b.y, 1e-4) * agree;
        radiance += w * r[k].a * r[k].rgb;
        confidence += w * r[k].a;
        total += w;
    }
    vec4 result = vec4(0.0);
    if (agreement > 1e-3 && confidence > 0.0) {
        result = vec4(radiance / confidence, confidence / total);
    }
    imageStore(u_target, p, result);
}
