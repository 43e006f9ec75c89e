#version 430 core
// Deferred lighting (compute): G-buffer + depth -> linear HDR radiance.
//
// Defines (from engine/render/lighting.py, built from the Lighting settings):
//   LOCAL_SIZE                 work-group edge in pixels
//   MAX_DIRECTIONAL_LIGHTS     length of the light arrays
//   VIEW                       one of the VIEW_* debug views below

#include "common/brdf.glsl"
#include "common/camera.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_albedo_roughness;   // RT0
uniform sampler2D u_normal_metallic;    // RT1
uniform sampler2D u_emissive;           // RT2
uniform sampler2D u_depth;              // depth buffer, 0..1, 1 = nothing drawn
layout(rgba16f, binding = 0) writeonly uniform image2D u_hdr;

uniform mat4 u_inverse_view_projection;  // clip -> world
uniform vec3 u_camera_position;          // world, metres
uniform vec3 u_sky_radiance;             // ambient * ambient_color, linear RGB
uniform int u_light_count;               // <= MAX_DIRECTIONAL_LIGHTS
uniform vec3 u_light_direction[MAX_DIRECTIONAL_LIGHTS];  // world, unit, from the surface toward the light
uniform vec3 u_light_radiance[MAX_DIRECTIONAL_LIGHTS];   // color * illuminance, linear RGB

vec3 lit(vec4 g0, vec4 g1, vec3 emissive, vec3 position) {
    vec3 N = normalize(g1.xyz);
    vec3 V = normalize(u_camera_position - position);
    Surface s = make_surface(g0.rgb, g0.a, g1.a);
    vec3 color = emissive + shade_uniform_sky(s, N, V, u_sky_radiance);
    for (int i = 0; i < u_light_count; ++i) {
        color += shade_directional(s, N, V, u_light_direction[i], u_light_radiance[i]);
    }
    return color;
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

    vec3 color;
#if VIEW == VIEW_LIT
    if (sky) {
        color = u_sky_radiance;
    } else {
        vec3 position = world_position_from_depth(pixel_center_uv(pixel, size), depth, u_inverse_view_projection);
        color = lit(g0, g1, texelFetch(u_emissive, pixel, 0).rgb, position);
    }
#elif VIEW == VIEW_ALBEDO
    color = g0.rgb;
#elif VIEW == VIEW_NORMAL
    color = sky ? vec3(0.0) : g1.xyz * 0.5 + 0.5;
#elif VIEW == VIEW_ROUGHNESS
    color = vec3(g0.a);
#elif VIEW == VIEW_METALLIC
    color = vec3(g1.a);
#elif VIEW == VIEW_DEPTH
    color = vec3(depth);
#else
#error "unknown VIEW"
#endif
    // Clamp to what RGBA16F holds, so a hot highlight saturates instead of becoming Inf.
    imageStore(u_hdr, pixel, vec4(min(color, vec3(HALF_MAX)), 1.0));
}
