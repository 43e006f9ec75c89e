#version 430 core
// G-buffer pass, fragment stage: writes the surface's material and world-space normal.
//   RT0 (RGBA8 UNORM):  albedo.rgb (linear), perceptual roughness
//   RT1 (RGBA16F):      world-space unit normal xyz, metallic
//   RT2 (RGBA16F):      emissive radiance rgb (linear), unused
// The layout is declared once in engine/render/gbuffer.py; keep them in step.

in vec3 v_world_position;
in vec3 v_world_normal;

uniform vec3 u_albedo;       // linear RGB in [0, 1]
uniform float u_roughness;   // perceptual roughness in [0, 1]
uniform float u_metallic;    // [0, 1]
uniform vec3 u_emissive;     // linear RGB radiance

layout(location = 0) out vec4 out_albedo_roughness;
layout(location = 1) out vec4 out_normal_metallic;
layout(location = 2) out vec4 out_emissive;

void main() {
    vec3 n = v_world_normal;
    float len2 = dot(n, n);
    if (len2 > 1e-20) {
        n *= inversesqrt(len2);
    } else {
        // A mesh with a zero normal: fall back to the face's geometric normal (never NaN).
        n = normalize(cross(dFdx(v_world_position), dFdy(v_world_position)));
    }
    out_albedo_roughness = vec4(clamp(u_albedo, 0.0, 1.0), clamp(u_roughness, 0.0, 1.0));
    out_normal_metallic = vec4(n, clamp(u_metallic, 0.0, 1.0));
    out_emissive = vec4(max(u_emissive, vec3(0.0)), 0.0);
}
