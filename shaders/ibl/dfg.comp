#version 430 core
// IBL, step 4 (compute): the DFG table of the split sum, for the height-correlated Smith GGX BRDF.
//
// The specular integral of a uniform white environment, f0 * scale + bias (Karis 2013, "Real
// Shading in Unreal Engine 4", the second sum):
//   scale = integral of (1 - Fc) f / F (n.l) dl,  bias = integral of Fc f / F (n.l) dl,  Fc = (1 - v.h)^5
// estimated by sampling the GGX normals visible from v (Heitz 2018, common/sampling.glsl), so each
// sample weighs f (n.l) / pdf(l) = G2(v, l) / G1(v), with G2 the height-correlated Smith
// masking-shadowing (Heitz 2014) -- the same BRDF as common/brdf.glsl V_SmithGGXCorrelated, whose
// V = G2 / (4 n.l n.v). (Sampling D(h) alone, as Karis does, needs 30x the samples for 1 % at
// grazing angles and low roughness: most of its samples fall below the horizon.) Texel (i, j): NoV =
// (i + 0.5) / size, perceptual roughness = j / (size - 1) (common/ibl.glsl dfg_uv reads it back).
// At roughness 0, h = n for every sample, so scale = 1 - (1 - NoV)^5 and bias = (1 - NoV)^5 exactly.
//
// Defines (from engine/render/ibl.py):
//   LOCAL_SIZE   work-group edge in texels
//   SAMPLES      samples per texel (IBL.dfg_samples)

#include "common/brdf.glsl"
#include "common/sampling.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

layout(rg32f, binding = 0) writeonly uniform image2D u_dfg;

void main() {
    ivec2 id = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_dfg);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    float NoV = (float(id.x) + 0.5) / float(size.x);
    float roughness = float(id.y) / float(size.y - 1);
    float a = roughness * roughness;
    vec3 V = vec3(sqrt(1.0 - NoV * NoV), 0.0, NoV);   // tangent space, n = +Z
    float lambda_v = smith_lambda_ggx(NoV, a);
    vec2 sum = vec2(0.0);
    for (uint i = 0u; i < uint(SAMPLES); ++i) {
        vec3 H = sample_ggx_visible_normal(V, a, hammersley(i, uint(SAMPLES)));
        float VoH = dot(V, H);
        vec3 L = 2.0 * VoH * H - V;
        float NoL = L.z;
        if (NoL > 0.0 && VoH > 0.0) {
            float w = (1.0 + lambda_v) / (1.0 + lambda_v + smith_lambda_ggx(NoL, a));   // G2 / G1(v)
            float Fc = pow(1.0 - VoH, 5.0);
            sum += vec2(1.0 - Fc, Fc) * w;
        }
    }
    imageStore(u_dfg, id, vec4(sum / float(SAMPLES), 0.0, 0.0));
}
