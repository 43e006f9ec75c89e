#version 430 core
// Sky pass, fragment stage: the environment's radiance along the view ray, into the HDR target.
// Runs only where the G-buffer's depth is 1 (depth test LEQUAL against the far plane, no writes).

#include "common/math.glsl"

in vec2 v_ndc;

uniform samplerCube u_prefiltered;           // the environment (level 0) and its blurred levels
uniform mat4 u_inverse_view_projection;      // clip -> world
uniform vec3 u_camera_position;              // world, metres
uniform mat3 u_env_from_world;               // world directions -> the environment's frame
uniform vec3 u_env_radiance;                 // radiance factor (color * intensity)
uniform float u_lod;                         // level read: Sky.blur * (levels - 1)

layout(location = 0) out vec4 out_hdr;

void main() {
    // The point on the far plane behind this pixel: its direction from the eye is the view ray.
    vec4 far_point = u_inverse_view_projection * vec4(v_ndc, 1.0, 1.0);
    vec3 d = normalize(far_point.xyz / far_point.w - u_camera_position);
    vec3 radiance = textureLod(u_prefiltered, u_env_from_world * d, u_lod).rgb * u_env_radiance;
    out_hdr = vec4(min(radiance, vec3(HALF_MAX)), 1.0);
}
