#version 430 core
// G-buffer pass, fragment stage: the surface's material (constants or UsdUVTexture maps) and its
// world-space shading normal (with tangent-space normal maps).
//   RT0 (RGBA8 UNORM):  albedo.rgb (linear), perceptual roughness
//   RT1 (RGBA16F):      world-space unit normal xyz, metallic
//   RT2 (RGBA16F):      emissive radiance rgb (linear), material ambient occlusion
// The layout is declared once in engine/render/gbuffer.py; keep them in step.
//
// Defines (from engine/render/gbuffer.py):
//   HAS_UV, HAS_TANGENT          as in gbuffer.vert
//   MAP_*                        the texture slot of each UsdPreviewSurface input, MAPS their count;
//                                MAP_*_PRESENT, _CHANNEL, _WRAP_S, _WRAP_T its texture (maps.glsl)
//   WRAP_*, CHANNEL_*            the TextureRef wrap modes and channels, as engine/render/textures.py numbers them

#include "maps.glsl"

in vec3 v_world_position;
in vec3 v_world_normal;
in vec2 v_uv;
in vec4 v_world_tangent;

uniform vec3 u_albedo;       // linear RGB in [0, 1]
uniform float u_roughness;   // perceptual roughness in [0, 1]
uniform float u_metallic;    // [0, 1]
uniform vec3 u_emissive;     // linear RGB radiance
uniform float u_occlusion;   // [0, 1]
uniform vec4 u_override;     // MaterialOverride: roughness scale, offset, metallic scale, offset
uniform bool u_double_sided; // back faces are drawn: shade them with the flipped normal

layout(location = 0) out vec4 out_albedo_roughness;
layout(location = 1) out vec4 out_normal_metallic;
layout(location = 2) out vec4 out_emissive;

// The cotangent frame of the surface at this pixel, from screen-space derivatives of the position
// and of the texture coordinate: Schüler 2006, "Normal Mapping without Precomputed Tangents"
// (ShaderX5, 2.6), the per-pixel construction Mikkelsen 2010 ("Bump Mapping Unparametrized
// Surfaces on the GPU") analyses. Solves dp = T du + B dv over the two screen axes, with T, B
// projected into the tangent plane of N; scaled by the larger of the two so the frame stays
// well conditioned. Zero columns when the uvs do not vary (no frame: the caller keeps N).
mat3 cotangent_frame(vec3 N, vec3 p, vec2 uv) {
    vec3 dp1 = dFdx(p);
    vec3 dp2 = dFdy(p);
    vec2 duv1 = dFdx(uv);
    vec2 duv2 = dFdy(uv);
    vec3 dp2perp = cross(dp2, N);
    vec3 dp1perp = cross(N, dp1);
    vec3 T = dp2perp * duv1.x + dp1perp * duv2.x;
    vec3 B = dp2perp * duv1.y + dp1perp * duv2.y;
    float m = max(dot(T, T), dot(B, B));
    float inv = m > 1e-30 ? inversesqrt(m) : 0.0;
    return mat3(T * inv, B * inv, N);
}

void main() {
    vec3 n = v_world_normal;
    float len2 = dot(n, n);
    if (len2 > 1e-20) {
        n *= inversesqrt(len2);
    } else {
        // A mesh with a zero normal: fall back to the face's geometric normal (never NaN).
        n = normalize(cross(dFdx(v_world_position), dFdy(v_world_position)));
    }

    vec3 albedo = u_albedo;
    float roughness = u_roughness;
    float metallic = u_metallic;
    vec3 emissive = u_emissive;
    float occlusion = u_occlusion;
#if MAP_DIFFUSECOLOR_PRESENT
    albedo = map_rgb(MAP_DIFFUSECOLOR, u_map_diffusecolor, v_uv, MAP_DIFFUSECOLOR_CHANNEL, MAP_DIFFUSECOLOR_WRAP_S, MAP_DIFFUSECOLOR_WRAP_T);
#endif
#if MAP_ROUGHNESS_PRESENT
    roughness = map_scalar(MAP_ROUGHNESS, u_map_roughness, v_uv, MAP_ROUGHNESS_CHANNEL, MAP_ROUGHNESS_WRAP_S, MAP_ROUGHNESS_WRAP_T);
#endif
#if MAP_METALLIC_PRESENT
    metallic = map_scalar(MAP_METALLIC, u_map_metallic, v_uv, MAP_METALLIC_CHANNEL, MAP_METALLIC_WRAP_S, MAP_METALLIC_WRAP_T);
#endif
#if MAP_EMISSIVECOLOR_PRESENT
    emissive = map_rgb(MAP_EMISSIVECOLOR, u_map_emissivecolor, v_uv, MAP_EMISSIVECOLOR_CHANNEL, MAP_EMISSIVECOLOR_WRAP_S, MAP_EMISSIVECOLOR_WRAP_T);
#endif
#if MAP_OCCLUSION_PRESENT
    occlusion = map_scalar(MAP_OCCLUSION, u_map_occlusion, v_uv, MAP_OCCLUSION_CHANNEL, MAP_OCCLUSION_WRAP_S, MAP_OCCLUSION_WRAP_T);
#endif
#if MAP_NORMAL_PRESENT
    {
        // Tangent-space normal, already remapped by the texture's scale and bias (typically 2, -1).
        vec3 t = map_rgb(MAP_NORMAL, u_map_normal, v_uv, MAP_NORMAL_CHANNEL, MAP_NORMAL_WRAP_S, MAP_NORMAL_WRAP_T);
        mat3 frame;
#if HAS_TANGENT
        vec3 T = v_world_tangent.xyz - n * dot(n, v_world_tangent.xyz);   // Gram-Schmidt against n
        float tt = dot(T, T);
        T = tt > 1e-20 ? T * inversesqrt(tt) : vec3(0.0);
        frame = mat3(T, cross(n, T) * (v_world_tangent.w < 0.0 ? -1.0 : 1.0), n);   // MikkTSpace's bitangent
#else
        frame = cotangent_frame(n, v_world_position, map_uv(MAP_NORMAL, v_uv));
#endif
        vec3 mapped = frame * t;
        float mm = dot(mapped, mapped);
        if (dot(frame[0], frame[0]) > 0.0 && mm > 1e-20) {
            n = mapped * inversesqrt(mm);
        }
    }
#endif
    if (u_double_sided && !gl_FrontFacing) {
        n = -n;   // the other side of a thin sheet: every normal of the front, reversed
    }
    roughness = roughness * u_override.x + u_override.y;
    metallic = metallic * u_override.z + u_override.w;
    out_albedo_roughness = vec4(clamp(albedo, 0.0, 1.0), clamp(roughness, 0.0, 1.0));
    out_normal_metallic = vec4(n, clamp(metallic, 0.0, 1.0));
    out_emissive = vec4(max(emissive, vec3(0.0)), clamp(occlusion, 0.0, 1.0));
}
