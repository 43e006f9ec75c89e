#version 430 core
// Transparent pass, fragment stage (engine/render/transparent.py): a surface the G-buffer leaves out,
// its material read as the G-buffer reads it (gbuffer/material.glsl) and lit here by the deferred
// pixels' own code (lighting/surface.glsl).
//
// Defines: those of gbuffer.frag's material and of lighting/surface.glsl, and
//   TRANSPARENCY      TRANSPARENCY_SORTED or TRANSPARENCY_WEIGHTED (Transparency.mode)
//   WEIGHTED          1: write the weighted blended OIT targets (accumulation, log revealage)
//   GLASS             1: transmission: reflection plus the refracted frame behind (u_background)

#include "gbuffer/material.glsl"
#include "lighting/surface.glsl"

uniform vec2 u_size;                 // the frame, pixels
uniform mat4 u_view_projection;      // world -> clip (also gbuffer.vert's)
uniform float u_transmission;        // [0, 1]
uniform float u_ior;                 // index of refraction
uniform vec3 u_transmission_color;   // linear RGB tint of what passes through
uniform float u_glass_thickness;     // metres the refracted ray runs before the frame is read
#if GLASS
uniform sampler2D u_background;      // the lit frame before the glass, with mips
uniform float u_background_lods;     // its levels - 1
#endif

#if WEIGHTED
layout(location = 0) out vec4 out_accum;
layout(location = 1) out vec4 out_reveal;
#else
layout(location = 0) out vec4 out_color;
#endif

void main() {
    MaterialSample m = sample_material();
    Surface s = make_surface_layers(m.albedo, m.roughness, m.metallic, m.f0, m.clearcoat, m.clearcoat_roughness);
    float transmission = clamp(u_transmission, 0.0, 1.0);
    s.diffuse_color *= 1.0 - transmission;   // what passes through is not diffused
    vec3 N = m.normal;
    vec3 V = normalize(u_camera_position - v_world_position);
    vec2 uv = gl_FragCoord.xy / u_size;
    Terms t = light_surface(s, N, V, v_world_position, uv, m.occlusion, m.roughness);
    coat_image_light(t, s, N, V);
    vec3 lit = m.emissive + t.direct + t.diffuse + t.specular;
#if GLASS
    // The ray through the surface, bent by Snell's law (air to ior), read where it lands after the
    // glass's thickness; rougher glass reads a blurrier level. Fresnel splits reflection and
    // transmission (Schlick, at the view angle).
    float NoV = clamp(dot(N, V), 1e-4, 1.0);
    vec3 refracted = refract(-V, N, 1.0 / max(u_ior, 1e-3));
    vec4 clip = u_view_projection * vec4(v_world_position + refracted * u_glass_thickness, 1.0);
    vec2 behind = clip.w > 0.0 ? clip.xy / clip.w * 0.5 + 0.5 : uv;
    behind = clamp(behind, vec2(0.0), vec2(1.0));
    vec3 seen = textureLod(u_background, behind, m.roughness * u_background_lods).rgb;
    vec3 F = F_Schlick(s.f0, NoV);
    lit += (vec3(1.0) - F) * transmission * u_transmission_color * seen;
    out_color = vec4(min(lit, vec3(HALF_MAX)), 1.0);
#elif WEIGHTED
    // McGuire & Bavoil 2013: colour and coverage weighted by a function falling with view depth z
    // (their eq. 9's shape), and log(1 - alpha) summed so the product of (1 - alpha) is its exp.
    float alpha = clamp(m.opacity, 0.0, 0.999);
    float z = dot(v_world_position - u_camera_position, u_camera_forward);
    float w = alpha * clamp(10.0 / (1e-5 + pow(z / 5.0, 2.0) + pow(z / 200.0, 6.0)), 1e-2, 3e3);
    out_accum = vec4(min(lit, vec3(HALF_MAX)) * alpha, alpha) * w;
    out_reveal = vec4(log(1.0 - alpha));
#else
    out_color = vec4(min(lit, vec3(HALF_MAX)), m.opacity);
#endif
}
