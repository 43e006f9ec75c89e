#version 430 core
// SSAO prepass (compute): depth buffer + G-buffer normal -> view-space normal and view distance, at
// the AO resolution (at half resolution, the bottom-left pixel of each 2 x 2 block: point sampling,
// so that every AO pixel is a real surface point and the upsample can compare against it).
//
// Defines: LOCAL_SIZE, SCALE (ssao/common.glsl)

#include "ssao/common.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_depth;            // window depth 0..1, 1 = nothing drawn
uniform sampler2D u_normal_metallic;  // RT1: world-space normal xyz
uniform vec2 u_depth_params;          // (P[2][2], P[2][3]): d = P23 / (ndc_z + P22)
uniform mat3 u_view_rotation;         // world -> view rotation
layout(rgba32f, binding = 0) writeonly uniform image2D u_geometry;

void main() {
    ivec2 q = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_geometry);
    if (q.x >= size.x || q.y >= size.y) {
        return;
    }
    ivec2 p = min(q * SCALE, ivec2(u_full_size) - 1);
    float depth = texelFetch(u_depth, p, 0).r;
    vec4 result = vec4(0.0, 0.0, 1.0, 0.0);
    if (depth < 1.0) {
        // Perspective: clip z = P22 z + P23, clip w = -z, so ndc_z (-z) = P22 z + P23.
        float d = u_depth_params.y / (depth * 2.0 - 1.0 + u_depth_params.x);
        vec3 n = texelFetch(u_normal_metallic, p, 0).xyz;
        float len = length(n);
        n = len > 0.0 ? u_view_rotation * (n / len) : vec3(0.0, 0.0, 1.0);
        result = vec4(n, max(d, 0.0));
    }
    imageStore(u_geometry, q, result);
}
