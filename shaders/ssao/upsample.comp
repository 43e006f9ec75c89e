#version 430 core
// Depth- and normal-aware upsampling of the half-resolution AO (compute): each full-resolution
// pixel blends the 2 x 2 nearest AO pixels with bilinear weights times the geometric agreement of
// their points with its own (the joint bilateral upsampling of Kopf et al. 2007, with the plane
// distance and normal terms of ssao/blur.comp), so that occlusion does not leak across silhouettes.
// Where no neighbour agrees, the one whose point is nearest the pixel's tangent plane is taken.
//
// Defines: LOCAL_SIZE, SCALE (ssao/common.glsl; 2 here)

#include "ssao/common.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_geometry;      // half resolution: view normal, view distance
uniform sampler2D u_source;        // half-resolution AO, r
uniform sampler2D u_depth;         // full-resolution window depth
uniform sampler2D u_normal_metallic;  // full-resolution RT1: world normal
uniform vec2 u_depth_params;       // (P[2][2], P[2][3])
uniform mat3 u_view_rotation;      // world -> view
uniform float u_depth_tolerance;   // fraction of the view distance
layout(r16f, binding = 0) writeonly uniform image2D u_target;

#define NORMAL_POWER 8.0

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_target);
    if (p.x >= size.x || p.y >= size.y) {
        return;
    }
    float depth = texelFetch(u_depth, p, 0).r;
    if (depth >= 1.0) {
        imageStore(u_target, p, vec4(1.0));
        return;
    }
    float d = u_depth_params.y / (depth * 2.0 - 1.0 + u_depth_params.x);
    vec3 P = view_position((vec2(p) + 0.5) / u_full_size, d);
    vec3 N = texelFetch(u_normal_metallic, p, 0).xyz;
    float len = length(N);
    N = len > 0.0 ? u_view_rotation * (N / len) : vec3(0.0, 0.0, 1.0);

    ivec2 low_size = textureSize(u_source, 0);
    // AO pixel q stands for full-resolution pixel 2q: p sits at (p - 0.0) / 2 in AO pixel units.
    vec2 f = vec2(p) / float(SCALE);
    ivec2 base = ivec2(floor(f));
    vec2 frac_f = f - vec2(base);
    float inv_tolerance = 1.0 / (u_depth_tolerance * d);
    float sum = 0.0;
    float total = 0.0;
    float best = 1e30;
    float best_ao = 1.0;
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            ivec2 t = clamp(base + ivec2(i, j), ivec2(0), low_size - 1);
            vec4 g = texelFetch(u_geometry, t, 0);
            if (g.w <= 0.0) {
                continue;
            }
            float ao = texelFetch(u_source, t, 0).r;
            float plane = abs(dot(N, view_position(texel_uv(t), g.w) - P));
            vec2 b = mix(1.0 - frac_f, frac_f, vec2(i, j));
            float w = b.x * b.y * exp(-plane * inv_tolerance) * pow(max(dot(N, g.xyz), 0.0), NORMAL_POWER);
            sum += w * ao;
            total += w;
            if (plane < best) {
                best = plane;
                best_ao = ao;
            }
        }
    }
    imageStore(u_target, p, vec4(total > 1e-4 ? sum / total : best_ao));
}
