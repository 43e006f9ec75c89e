#version 430 core
// IBL, step 2 (compute): one roughness level of the prefiltered specular environment.
//
// Each texel holds the environment convolved with the GGX lobe of perceptual roughness u_roughness
// under Karis 2013's split-sum assumption n = v = r (so the lobe is isotropic around the texel's
// direction), weighted by n.l as Karis does:
//   P(r) = sum_k L(l_k) (n.l_k) / sum_k (n.l_k),  h_k ~ D(h) (n.h),  l_k = reflect(-v, h_k).
// Filtered importance sampling (Krivanek & Colbert 2008, "Real-time Shading with Filtered
// Importance Sampling", GPU Gems 3 ch. 20): each sample reads the environment's mip whose texel
// solid angle matches the sample's, lod = 0.5 log2(omega_s / omega_p) + LOD_BIAS, which removes
// the noise of a few dozen samples. Their bias of 1 (also Filament cmgen's log4(K = 4)) reads
// coarser mips than the footprint and, measured on a bright spot, darkens the roughest levels
// (26 % of the energy lost at roughness 1 with 64 samples); a bias of 0 with more samples on the
// rougher levels (engine/render/ibl.py: 4x per level, the same work per level) keeps it within
// a few percent (tests/test_ibl.py).
//
// Defines (from engine/render/ibl.py):
//   LOCAL_SIZE   work-group edge in texels; z runs over the six faces
//   LOD_BIAS     the filtered importance sampling bias, levels

#include "common/brdf.glsl"
#include "common/cubemap.glsl"
#include "common/sampling.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE, local_size_z = 1) in;

uniform samplerCube u_env;                                 // the environment, with its mip chain
layout(rgba16f, binding = 0) writeonly uniform imageCube u_out;   // one level of the prefiltered map
uniform float u_roughness;                                 // perceptual roughness of this level
uniform float u_env_size;                                  // face edge of u_env's level 0, texels
uniform float u_env_max_lod;                               // last mip of u_env
uniform int u_samples;                                     // samples per texel of this level

void main() {
    ivec3 id = ivec3(gl_GlobalInvocationID);
    int size = imageSize(u_out).x;
    if (id.x >= size || id.y >= size) {
        return;
    }
    vec3 N = normalize(cube_direction(id.z, (vec2(id.xy) + 0.5) / float(size)));
    vec3 color;
    if (u_roughness <= 0.0) {
        color = textureLod(u_env, N, log2(u_env_size / float(size))).rgb;   // a mirror: the environment
    } else {
        float a = u_roughness * u_roughness;
        mat3 frame = basis_around(N);
        // Solid angle of one texel of u_env's level 0 (the average over the sphere, 4 pi / (6 size^2)).
        float omega_p = 4.0 * PI / (6.0 * u_env_size * u_env_size);
        vec3 sum = vec3(0.0);
        float weight = 0.0;
        uint n = uint(u_samples);
        for (uint i = 0u; i < n; ++i) {
            vec3 H = frame * importance_sample_ggx(hammersley(i, n), a);
            float NoH = dot(N, H);
            vec3 L = 2.0 * NoH * H - N;     // reflect(-V, H) with V = N
            float NoL = dot(N, L);
            if (NoL > 0.0) {
                // pdf of l: D(h) (n.h) / (4 v.h), and v.h = n.h when v = n.
                float pdf = D_GGX(NoH, a) * 0.25;
                float omega_s = 1.0 / (float(n) * pdf + 1e-6);
                float lod = clamp(0.5 * log2(omega_s / omega_p) + LOD_BIAS, 0.0, u_env_max_lod);
                sum += textureLod(u_env, L, lod).rgb * NoL;
                weight += NoL;
            }
        }
        color = sum / max(weight, 1e-6);
    }
    imageStore(u_out, id, vec4(min(color, vec3(HALF_MAX)), 1.0));
}
