#version 430 core
// IBL, step 3 (compute): the environment's order-2 spherical-harmonic coefficients (irradiance).
//
// Each invocation projects one texel of one level of the environment cube onto the 9 basis
// functions, L_lm += L(d) Y_lm(d) d_omega (Ramamoorthi & Hanrahan 2001, eq. 10, as a sum over
// texels); each work group sums its texels in shared memory and writes one partial sum; the CPU adds
// the partial sums (a few hundred) in float64. The tenth entry is the sum of the solid angles, by
// which the CPU normalises so that the discretised sphere measures exactly 4 pi.
//
// Defines (from engine/render/ibl.py):
//   LOCAL_SIZE   work-group edge in texels (LOCAL_SIZE^2 invocations per group); z runs over the faces

#include "common/cubemap.glsl"
#include "common/sh.glsl"

#define GROUP (LOCAL_SIZE * LOCAL_SIZE)

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE, local_size_z = 1) in;

uniform samplerCube u_env;
uniform int u_level;     // the level of u_env projected
uniform int u_size;      // its face edge, texels

// partial[group * 10 + k]: xyz the sum of coefficient k (k < 9) or of the solid angle (k = 9).
layout(std430, binding = 0) writeonly buffer Partials {
    vec4 partial[];
};

shared vec3 s_sum[GROUP][10];

void main() {
    ivec3 id = ivec3(gl_GlobalInvocationID);
    uint lane = gl_LocalInvocationIndex;
    for (int k = 0; k < 10; ++k) {
        s_sum[lane][k] = vec3(0.0);
    }
    if (id.x < u_size && id.y < u_size) {
        vec2 st = (vec2(id.xy) + 0.5) / float(u_size);
        vec3 d = normalize(cube_direction(id.z, st));
        float omega = cube_texel_solid_angle(st, float(u_size));
        vec3 radiance = textureLod(u_env, d, float(u_level)).rgb * omega;
        float y[9];
        sh_basis(d, y);
        for (int k = 0; k < 9; ++k) {
            s_sum[lane][k] = radiance * y[k];
        }
        s_sum[lane][9] = vec3(omega);
    }
    barrier();
    for (uint stride = uint(GROUP) / 2u; stride > 0u; stride /= 2u) {
        if (lane < stride) {
            for (int k = 0; k < 10; ++k) {
                s_sum[lane][k] += s_sum[lane + stride][k];
            }
        }
        barrier();
    }
    if (lane == 0u) {
        uint group = gl_WorkGroupID.x + gl_NumWorkGroups.x * (gl_WorkGroupID.y + gl_NumWorkGroups.y * gl_WorkGroupID.z);
        for (int k = 0; k < 10; ++k) {
            partial[group * 10u + uint(k)] = vec4(s_sum[0][k], 0.0);
        }
    }
}
