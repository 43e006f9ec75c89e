#version 430 core
// Temporal reuse of the half-resolution reflection trace (compute; engine/render/ssr.py,
// SSR.reuse). Each frame traces one pixel of every 2 x 2 block of the half-resolution grid (a
// quarter of its rays; which one cycles over four frames) and this pass fills the grid first: each
// of its pixels takes the previous frame's trace where its surface was -- its full-resolution
// pixel moved by the motion vector (gbuffer.MOTION), to the nearest traced pixel there -- when the
// surface found there is the same one (its view depth, as the previous frame saw it, within
// u_depth_tolerance of this point's, moved to the previous frame's view) and it was seen from
// about the same direction: a reflection moves with the eye, so where the direction to the eye
// turned by more than a mirror allows (u_max_turn radians, widened by roughness, whose blurred
// reflection changes more slowly), last frame's is not this one's. Otherwise the pixel is
// marked unknown (confidence -1), and the resolve (ssr/upsample.comp) leaves it out: each
// full-resolution pixel's four nearest traced pixels hold one traced this frame. A pixel is so
// re-traced every fourth frame; the reflection it reuses in between is at most three frames old
// (Stachowiak 2015 reuses rays across frames in the same spirit; here whole results are reused).
// Also writes the grid's geometry (view normal, view depth; 0 where nothing was drawn) for the
// trace and the resolve.
//
// Defines: LOCAL_SIZE.

#include "common/math.glsl"
#include "common/camera.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_previous;            // the previous frame's grid: rgb radiance, a confidence (-1 unknown)
uniform sampler2D u_previous_geometry;   // its geometry: view normal, view depth (previous view)
uniform sampler2D u_depth;               // full-resolution depth, 0..1
uniform sampler2D u_normal_metallic;     // full-resolution RT1: world normal
uniform sampler2D u_albedo_roughness;    // full-resolution RT0: perceptual roughness in a
uniform sampler2D u_motion;              // gbuffer.MOTION: uv in the previous frame minus uv here
uniform mat4 u_inverse_projection;       // clip -> view
uniform mat3 u_view_rotation;            // world -> view
uniform mat4 u_view_to_previous_clip;    // this frame's view space -> the previous frame's clip space
uniform float u_depth_tolerance;         // fraction of the view depth
uniform vec3 u_previous_eye;             // the previous frame's eye, in this frame's view space
uniform float u_max_turn;                // radians the direction to the eye may turn at roughness 0
layout(rgba16f, binding = 0) writeonly uniform image2D u_reflection;
layout(rgba16f, binding = 1) writeonly uniform image2D u_geometry;

void main() {
    ivec2 q = ivec2(gl_GlobalInvocationID.xy);
    ivec2 grid = imageSize(u_reflection);
    if (q.x >= grid.x || q.y >= grid.y) {
        return;
    }
    ivec2 size = textureSize(u_depth, 0);
    ivec2 c = min(q * 2, size - 1);                       // the full-resolution pixel q stands for
    float depth = texelFetch(u_depth, c, 0).r;
    if (depth >= 1.0) {
        imageStore(u_geometry, q, vec4(0.0));
        imageStore(u_reflection, q, vec4(0.0));
        return;
    }
    vec3 P = world_position_from_depth(pixel_center_uv(c, size), depth, u_inverse_projection);   // view space
    vec3 N = normalize(u_view_rotation * texelFetch(u_normal_metallic, c, 0).xyz);
    imageStore(u_geometry, q, vec4(N, -P.z));

    vec4 result = vec4(0.0, 0.0, 0.0, -1.0);              // unknown
    vec2 was = (pixel_center_uv(c, size) + texelFetch(u_motion, c, 0).xy) * vec2(size) - 0.5;
    ivec2 from = ivec2(floor(was / 2.0 + 0.5));            // the nearest traced pixel there
    if (all(greaterThanEqual(from, ivec2(0))) && all(lessThan(from, grid))) {
        vec4 g = texelFetch(u_previous_geometry, from, 0);
        float expected = (u_view_to_previous_clip * vec4(P, 1.0)).w;   // this point's depth then
        float roughness = texelFetch(u_albedo_roughness, c, 0).a;
        float turn = acos(clamp(dot(normalize(-P), normalize(u_previous_eye - P)), -1.0, 1.0));
        bool seen_alike = turn <= u_max_turn * (1.0 + 16.0 * roughness);
        if (seen_alike && g.w > 0.0 && abs(g.w - expected) < u_depth_tolerance * expected) {
            vec4 r = texelFetch(u_previous, from, 0);
            if (r.a >= 0.0 && !any(isnan(r)) && !any(isinf(r))) {
                result = r;
            }
        }
    }
    imageStore(u_reflection, q, result);
}
