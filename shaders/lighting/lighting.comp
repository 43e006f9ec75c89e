#version 430 core
// Deferred lighting (compute): G-buffer + depth -> linear HDR radiance.
//
//   radiance = emissive + direct + image-based diffuse + image-based specular
// the terms of lighting/surface.glsl for the G-buffer's surface, the specular's radiance taken from
// SSR where it hit. Sky pixels (depth 1) are left at 0 for the sky pass in the views that show the
// sky.
//
// Defines (from engine/render/lighting.py: the Lighting settings, and what earlier passes produced):
//   LOCAL_SIZE                 work-group edge in pixels
//   MAX_DIRECTIONAL_LIGHTS     length of the light arrays
//   VIEW                       one of the VIEW_* views of LightingPass.views (VIEW_ALL when the frame
//                              shows another pass's view: that pass draws it over the lit frame)
//   HAS_IBL                    1: image-based light (the IBL pass published its maps)
//   HAS_AO                     1: u_ao holds ambient occlusion (a pass produced it this frame)
//   AO_FINAL                   1: u_ao multiplies the whole lit colour, direct light included (the
//                              seed's way; its producer says so), not the ambient terms
//   HAS_SSR                    1: u_ssr holds screen-space reflections (rgb radiance, a confidence):
//                              the specular radiance where they hit (a pass produced them)
//   MULTISCATTER               1: multi-scatter energy compensation (Lighting.multiscatter)
//   SPECULAR_OCCLUSION         1: specular occlusion from ambient occlusion (Lighting.specular_occlusion)
//   SHADOW_CASCADES, SHADOW_TILES, FILTER_SIZE   shadows/lookup.glsl (SHADOW_CASCADES 0: no shadows)
//   HAS_LOCAL_LIGHTS           1: local lights (lights/shade.glsl), with CLUSTERED (1: the lights of
//                              the pixel's cluster; 0: all of them), GRID_X/Y/Z, MAX_PER_CLUSTER

#include "common/camera.glsl"
#include "lighting/surface.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_albedo_roughness;   // RT0
uniform sampler2D u_normal_metallic;    // RT1
uniform sampler2D u_emissive;           // RT2: emissive rgb, material occlusion
uniform sampler2D u_specular;           // RT3: dielectric f0 rgb, clearcoat weight
uniform sampler2D u_coat;               // RT4: clearcoat roughness
uniform sampler2D u_depth;              // depth buffer, 0..1, 1 = nothing drawn
#if HAS_AO
uniform sampler2D u_ao;                 // screen-space ambient occlusion, r in [0, 1], any size
#endif
#if HAS_SSR
uniform sampler2D u_ssr;                // screen-space reflections: rgb radiance, a confidence; full size
#endif
layout(rgba16f, binding = 0) writeonly uniform image2D u_hdr;

uniform mat4 u_inverse_view_projection;  // clip -> world

// The G-buffer's surface at `pixel`, lit (lighting/surface.glsl), with SSR where it hit.
Terms shade(vec4 g0, vec4 g1, vec4 g2, vec4 g3, float coat_roughness, vec3 position, ivec2 pixel, ivec2 size) {
    vec3 N = normalize(g1.xyz);
    vec3 V = normalize(u_camera_position - position);
    Surface s = make_surface_layers(g0.rgb, g0.a, g1.a, g3.rgb, g3.a, coat_roughness);
    float ao = g2.a;
#if HAS_AO && !AO_FINAL
    ao *= texture(u_ao, pixel_center_uv(pixel, size)).r;
#endif
    Terms t = light_surface(s, N, V, position, pixel_center_uv(pixel, size), ao, g0.a);
#if HAS_SSR
    // Where SSR hit, what the reflected ray saw is the split sum's specular radiance, blended by its
    // confidence with the prefiltered environment where it missed (the seed: "fournie au modèle
    // d'éclairage PBR comme une source de radiance spéculaire"). The ray found its own occluders, so
    // specular occlusion darkens only the environment's share.
    vec4 ssr = texelFetch(u_ssr, pixel, 0);
    vec3 ssr_E = s.f0 * t.dfg.x + t.dfg.y;
    t.specular = mix(t.prefiltered * t.specular_occlusion, ssr.rgb, ssr.a) * ssr_E * t.compensation;
#endif
    coat_image_light(t, s, N, V);
    return t;
}

// Tints of the cascades in the "cascades" view: red, green, blue, yellow.
vec3 cascade_tint(int cascade) {
    if (cascade == 0) return vec3(1.0, 0.25, 0.25);
    if (cascade == 1) return vec3(0.25, 1.0, 0.25);
    if (cascade == 2) return vec3(0.25, 0.25, 1.0);
    if (cascade == 3) return vec3(1.0, 1.0, 0.25);
    return vec3(0.25);
}

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_hdr);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    float depth = texelFetch(u_depth, pixel, 0).r;
    bool sky = depth >= 1.0;
    vec4 g0 = texelFetch(u_albedo_roughness, pixel, 0);
    vec4 g1 = texelFetch(u_normal_metallic, pixel, 0);
    vec4 g2 = texelFetch(u_emissive, pixel, 0);
    vec4 g3 = texelFetch(u_specular, pixel, 0);
    float coat_roughness = texelFetch(u_coat, pixel, 0).r;

    vec3 color = vec3(0.0);
#if VIEW == VIEW_NONE
    color = sky ? vec3(0.0) : g2.rgb + g0.rgb;
#else
    if (!sky) {
        vec3 position = world_position_from_depth(pixel_center_uv(pixel, size), depth, u_inverse_view_projection);
        Terms t = shade(g0, g1, g2, g3, coat_roughness, position, pixel, size);
#if VIEW == VIEW_ALL
        color = g2.rgb + t.direct + t.diffuse + t.specular;
#elif VIEW == VIEW_DIRECT
        color = g2.rgb + t.direct;
#elif VIEW == VIEW_DIRECT_DIFFUSE
        color = g2.rgb + t.direct + t.diffuse;
#elif VIEW == VIEW_IBL_DIFFUSE
        color = t.diffuse;
#elif VIEW == VIEW_IBL_SPECULAR
        color = t.specular;
#elif VIEW == VIEW_IRRADIANCE
        color = t.irradiance;
#elif VIEW == VIEW_PREFILTERED
        color = t.prefiltered;
#elif VIEW == VIEW_DFG
        color = vec3(t.dfg, 0.0);
#elif VIEW == VIEW_SPECULAR_OCCLUSION
        color = vec3(t.specular_occlusion);
#elif VIEW == VIEW_SHADOW
        color = vec3(t.shadow);
#elif VIEW == VIEW_CASCADES
        color = cascade_tint(t.cascade) * (0.4 + 0.6 * t.shadow);
#else
#error "unknown VIEW"
#endif
#if HAS_AO && AO_FINAL && (VIEW == VIEW_ALL || VIEW == VIEW_DIRECT || VIEW == VIEW_DIRECT_DIFFUSE || VIEW == VIEW_IBL_DIFFUSE || VIEW == VIEW_IBL_SPECULAR)
        color *= texture(u_ao, pixel_center_uv(pixel, size)).r;
#endif
    }
#endif
    // Clamp to what RGBA16F holds, so a hot highlight saturates instead of becoming Inf.
    imageStore(u_hdr, pixel, vec4(min(color, vec3(HALF_MAX)), 1.0));
}
