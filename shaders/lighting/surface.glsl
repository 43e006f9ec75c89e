// Lighting one surface point (included by lighting/lighting.comp for the G-buffer's pixels and by
// transparent/transparent.frag for the surfaces drawn after it): the directional lights with the
// cascaded shadows, the local lights of the point's cluster, and the image-based light, for a
// Surface (common/brdf.glsl) at a world position. Include-once.
//
//   direct  = sum over directional lights of shade_directional * visibility + sum of shade_local
//   diffuse = diffuse_color * irradiance / pi * (1 - E) * ao                (image-based diffuse)
//   specular= prefiltered(r, roughness) * E * compensation * specular_occlusion
// with E = f0 * dfg.x + dfg.y the split-sum specular albedo (Karis 2013) and the terms of
// common/ibl.glsl. The (1 - E) weight of the diffuse term is the image-based counterpart of the
// direct light's (1 - F) (Filament's evaluateIBL). A clear coat (coat_image_light) lets 1 - Fc of
// the base through and adds its own prefiltered reflection (Filament, section 4.9).
//
// Defines (from engine/render/lighting.py): MAX_DIRECTIONAL_LIGHTS, HAS_IBL, MULTISCATTER,
// SPECULAR_OCCLUSION, SHADOW_CASCADES (0: no shadows; with SHADOW_TILES, FILTER_SIZE),
// HAS_LOCAL_LIGHTS (with CLUSTERED, GRID_X/Y/Z, MAX_PER_CLUSTER, AREA_SPECULAR, LTC_SIZE,
// HAS_LOCAL_SHADOWS, LOCAL_FILTER_SIZE), and VIEW where the caller is the lighting pass.

#include "common/brdf.glsl"
#include "common/ibl.glsl"
#include "common/sh.glsl"
#if SHADOW_CASCADES > 0
#include "shadows/lookup.glsl"
#endif
#if HAS_LOCAL_LIGHTS
#include "lights/shade.glsl"
#endif

uniform vec3 u_camera_position;          // world, metres
uniform vec3 u_camera_forward;           // world, unit: the view axis (for view depth)
uniform int u_light_count;               // <= MAX_DIRECTIONAL_LIGHTS
uniform vec3 u_light_direction[MAX_DIRECTIONAL_LIGHTS];  // world, unit, from the surface toward the light
uniform vec3 u_light_radiance[MAX_DIRECTIONAL_LIGHTS];   // color * illuminance, linear RGB
uniform float u_light_sin_sigma[MAX_DIRECTIONAL_LIGHTS]; // sin of the disk's angular radius (half the angle)
uniform int u_shadow_light;              // index of the shadowed light in the arrays, -1 for none

uniform sampler2D u_dfg;                 // DFG table: scale, bias (engine/render/ibl.py)
uniform float u_dfg_size;                // its edge, texels
uniform samplerCube u_prefiltered;       // prefiltered environment, level k: roughness k / (levels - 1)
uniform float u_prefiltered_lods;        // levels - 1
uniform vec3 u_sh[9];                    // irradiance / pi, order-2 SH (common/sh.glsl)
uniform mat3 u_env_from_world;           // world directions -> the environment's frame
uniform vec3 u_env_radiance;             // radiance factor of the environment (color * intensity)

// Everything the views choose from, for one point.
struct Terms {
    vec3 direct;        // directional and local lights, shadowed
    vec3 diffuse;       // image-based diffuse
    vec3 specular;      // image-based specular
    vec3 irradiance;    // irradiance / pi: what a white Lambertian surface reflects of the environment
    vec3 prefiltered;   // the prefiltered radiance read for the specular term
    vec2 dfg;           // split-sum scale, bias
    vec3 compensation;  // multi-scatter energy compensation of the specular lobe (1: none)
    float specular_occlusion;
    float ao;           // material occlusion * screen-space occlusion
    float shadow;       // visibility of the shadowed light
    int cascade;        // its cascade, -1 outside all
};

// The lights on Surface `s` at world `position` (unit normal N, toward-eye V), seen at screen
// coordinate `uv` (0..1, for its light cluster), under ambient occlusion `ao`; `level_roughness`
// picks the prefiltered level (the stored roughness: 0 reads the mirror level).
Terms light_surface(Surface s, vec3 N, vec3 V, vec3 position, vec2 uv, float ao, float level_roughness) {
    Terms t;
    float NoV = clamp(dot(N, V), 1e-4, 1.0);
    t.dfg = texture(u_dfg, dfg_uv(NoV, s.perceptual_roughness, u_dfg_size)).rg;
#if MULTISCATTER
    t.compensation = energy_compensation(s.f0, t.dfg);
#else
    t.compensation = vec3(1.0);
#endif
    vec3 compensation = t.compensation;

    t.shadow = 1.0;
    t.cascade = -1;
    t.direct = vec3(0.0);
    for (int i = 0; i < u_light_count; ++i) {
        vec3 L = u_light_direction[i];
        vec3 c = shade_directional(s, N, V, L, u_light_sin_sigma[i], u_light_radiance[i], compensation);
#if SHADOW_CASCADES > 0
        // The shadow maps are read only where the light could add something (the shadow views
        // want the visibility everywhere).
#if defined(VIEW) && (VIEW == VIEW_SHADOW || VIEW == VIEW_CASCADES)
        bool lit = true;
#else
        bool lit = dot(N, L) > 0.0;
#endif
        if (i == u_shadow_light && lit) {
            float view_depth = dot(position - u_camera_position, u_camera_forward);
            t.shadow = shadow_visibility(position, N, L, view_depth, t.cascade);
            c *= t.shadow;
        }
#endif
        t.direct += c;
    }
#if HAS_LOCAL_LIGHTS
    Ltc ltc;
#if AREA_SPECULAR == AREA_SPECULAR_LTC
    ltc = ltc_frame(s, N, V);
#endif
#if CLUSTERED
    {
        float view_depth = dot(position - u_camera_position, u_camera_forward);
        int cluster = cluster_index(uv, view_depth);
        uint count = min(cluster_counts[cluster], uint(MAX_PER_CLUSTER));
        for (uint k = 0u; k < count; ++k) {
            LocalLight light = local_lights[cluster_lights[cluster * MAX_PER_CLUSTER + int(k)]];
            t.direct += shade_local(s, N, V, position, light, compensation, ltc);
        }
    }
#else
    for (int k = 0; k < u_local_light_count; ++k) {
        t.direct += shade_local(s, N, V, position, local_lights[k], compensation, ltc);
    }
#endif
#endif

    t.ao = ao;
#if SPECULAR_OCCLUSION
    t.specular_occlusion = specular_occlusion(NoV, t.ao, s.a);
#else
    t.specular_occlusion = 1.0;
#endif
#if HAS_IBL
    vec3 E = s.f0 * t.dfg.x + t.dfg.y;
    t.irradiance = sh_evaluate(u_sh, u_env_from_world * N) * u_env_radiance;
    t.diffuse = s.diffuse_color * t.irradiance * (vec3(1.0) - E) * t.ao;
    vec3 R = specular_dominant_direction(N, reflect(-V, N), s.a);
    t.prefiltered = textureLod(u_prefiltered, u_env_from_world * R, level_roughness * u_prefiltered_lods).rgb
                    * u_env_radiance;
    t.specular = t.prefiltered * E * compensation * t.specular_occlusion;
#else
    t.irradiance = vec3(0.0);
    t.diffuse = vec3(0.0);
    t.prefiltered = vec3(0.0);
    t.specular = vec3(0.0);
#endif
    return t;
}

// The clear coat's share of the image-based light, applied to `t` once its specular is final:
// the base lets 1 - Fc(NoV) through, and the coat adds the environment prefiltered at its own
// roughness times Fc (Filament's evaluateClearCoatIBL, without its specular occlusion split).
void coat_image_light(inout Terms t, Surface s, vec3 N, vec3 V) {
    if (s.clearcoat <= 0.0) {
        return;
    }
    float NoV = clamp(dot(N, V), 1e-4, 1.0);
    float Fc = F_Schlick(vec3(DIELECTRIC_F0), NoV).x * s.clearcoat;
    t.diffuse *= 1.0 - Fc;
    t.specular *= 1.0 - Fc;
#if HAS_IBL
    vec3 R = reflect(-V, N);
    vec3 coat = textureLod(u_prefiltered, u_env_from_world * R, s.coat_perceptual_roughness * u_prefiltered_lods).rgb
                * u_env_radiance;
    t.specular += coat * Fc * t.specular_occlusion;
#endif
}
