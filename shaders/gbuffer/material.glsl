// A surface's material at one fragment: UsdPreviewSurface's constants or their UsdUVTexture maps
// (gbuffer/maps.glsl), and the world-space shading normal with tangent-space normal maps. Read by
// the G-buffer pass (gbuffer.frag, which stores it) and the transparent pass (which lights it
// there and then). Include-once.
//
// Defines (from engine/render/gbuffer.py): HAS_TANGENT, the MAP_* slots and their _PRESENT,
// _CHANNEL, _WRAP_S, _WRAP_T, WRAP_*, CHANNEL_* (maps.glsl); VERTEX_COLOR (gbuffer.vert: v_color
// is the mesh's colour, else 1).

#include "maps.glsl"

in vec3 v_world_position;
in vec3 v_world_normal;
in vec2 v_uv;
in vec4 v_world_tangent;
in vec4 v_color;             // the mesh's per-vertex colour and opacity (VERTEX_COLOR), else 1

uniform vec3 u_albedo;       // linear RGB in [0, 1]
uniform float u_roughness;   // perceptual roughness in [0, 1]
uniform float u_metallic;    // [0, 1]
uniform vec3 u_emissive;     // linear RGB radiance
uniform float u_occlusion;   // [0, 1]
uniform vec3 u_f0;           // dielectric reflectance at normal incidence (specularColor, or from ior)
uniform float u_clearcoat;   // [0, 1]
uniform float u_clearcoat_roughness;   // perceptual, [0, 1]
uniform float u_opacity;     // [0, 1]
uniform float u_opacity_threshold;     // ALPHA_TEST: the cut
uniform vec4 u_override;     // MaterialOverride: roughness scale, offset, metallic scale, offset
uniform bool u_double_sided; // back faces are drawn: shade them with the flipped normal

struct MaterialSample {
    vec3 albedo;
    float roughness;         // perceptual, after the override
    float metallic;
    vec3 emissive;
    float occlusion;
    vec3 f0;                 // dielectric reflectance
    float clearcoat;
    float clearcoat_roughness;
    float opacity;
    vec3 normal;             // world space, unit
};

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

// The opacity at this fragment (its map where it has one, times the vertex opacity).
float material_opacity() {
    float opacity = u_opacity;
#if MAP_OPACITY_PRESENT
    opacity = map_scalar(MAP_OPACITY, u_map_opacity, v_uv, MAP_OPACITY_CHANNEL, MAP_OPACITY_WRAP_S, MAP_OPACITY_WRAP_T);
#endif
    return opacity * v_color.a;
}

MaterialSample sample_material() {
    MaterialSample m;
    vec3 n = v_world_normal;
    float len2 = dot(n, n);
    if (len2 > 1e-20) {
        n *= inversesqrt(len2);
    } else {
        // A mesh with a zero normal: fall back to the face's geometric normal (never NaN).
        n = normalize(cross(dFdx(v_world_position), dFdy(v_world_position)));
    }

    m.albedo = u_albedo;
    m.roughness = u_roughness;
    m.metallic = u_metallic;
    m.emissive = u_emissive;
    m.occlusion = u_occlusion;
    m.f0 = u_f0;
    m.clearcoat = u_clearcoat;
    m.clearcoat_roughness = u_clearcoat_roughness;
    m.opacity = material_opacity();
#if MAP_SPECULARCOLOR_PRESENT
    m.f0 = map_rgb(MAP_SPECULARCOLOR, u_map_specularcolor, v_uv, MAP_SPECULARCOLOR_CHANNEL, MAP_SPECULARCOLOR_WRAP_S, MAP_SPECULARCOLOR_WRAP_T);
#endif
#if MAP_CLEARCOAT_PRESENT
    m.clearcoat = map_scalar(MAP_CLEARCOAT, u_map_clearcoat, v_uv, MAP_CLEARCOAT_CHANNEL, MAP_CLEARCOAT_WRAP_S, MAP_CLEARCOAT_WRAP_T);
#endif
#if MAP_CLEARCOATROUGHNESS_PRESENT
    m.clearcoat_roughness = map_scalar(MAP_CLEARCOATROUGHNESS, u_map_clearcoatroughness, v_uv, MAP_CLEARCOATROUGHNESS_CHANNEL, MAP_CLEARCOATROUGHNESS_WRAP_S, MAP_CLEARCOATROUGHNESS_WRAP_T);
#endif
#if MAP_DIFFUSECOLOR_PRESENT
    m.albedo = map_rgb(MAP_DIFFUSECOLOR, u_map_diffusecolor, v_uv, MAP_DIFFUSECOLOR_CHANNEL, MAP_DIFFUSECOLOR_WRAP_S, MAP_DIFFUSECOLOR_WRAP_T);
#endif
    m.albedo *= v_color.rgb;
#if MAP_ROUGHNESS_PRESENT
    m.roughness = map_scalar(MAP_ROUGHNESS, u_map_roughness, v_uv, MAP_ROUGHNESS_CHANNEL, MAP_ROUGHNESS_WRAP_S, MAP_ROUGHNESS_WRAP_T);
#endif
#if MAP_METALLIC_PRESENT
    m.metallic = map_scalar(MAP_METALLIC, u_map_metallic, v_uv, MAP_METALLIC_CHANNEL, MAP_METALLIC_WRAP_S, MAP_METALLIC_WRAP_T);
#endif
#if MAP_EMISSIVECOLOR_PRESENT
    m.emissive = map_rgb(MAP_EMISSIVECOLOR, u_map_emissivecolor, v_uv, MAP_EMISSIVECOLOR_CHANNEL, MAP_EMISSIVECOLOR_WRAP_S, MAP_EMISSIVECOLOR_WRAP_T);
#endif
#if MAP_OCCLUSION_PRESENT
    m.occlusion = map_scalar(MAP_OCCLUSION, u_map_occlusion, v_uv, MAP_OCCLUSION_CHANNEL, MAP_OCCLUSION_WRAP_S, MAP_OCCLUSION_WRAP_T);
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
    m.roughness = clamp(m.roughness * u_override.x + u_override.y, 0.0, 1.0);
    m.metallic = clamp(m.metallic * u_override.z + u_override.w, 0.0, 1.0);
    m.albedo = clamp(m.albedo, 0.0, 1.0);
    m.emissive = max(m.emissive, vec3(0.0));
    m.occlusion = clamp(m.occlusion, 0.0, 1.0);
    m.f0 = clamp(m.f0, 0.0, 1.0);
    m.clearcoat = clamp(m.clearcoat, 0.0, 1.0);
    m.clearcoat_roughness = clamp(m.clearcoat_roughness, 0.0, 1.0);
    m.opacity = clamp(m.opacity, 0.0, 1.0);
    m.normal = n;
    return m;
}
