#version 430 core
// Temporal accumulation of the stochastic SSR (compute; engine/render/ssr.py, SSR.temporal).
//
// This frame's traced reflection (u_current: rgb radiance, a confidence) is blended into the
// accumulation of the previous frames (u_accumulated), which is first reprojected — read where this
// pixel's surface was in the previous frame, by its motion vector (gbuffer.MOTION: the camera's
// motion and the object's own) — and then clipped to this frame's 3x3
// neighbourhood: the box mean +- u_clip * sigma of the neighbourhood's premultiplied values
// (Salvi 2016, "An Excursion in Temporal Supersampling", GDC: variance clipping, after Karis 2014,
// "High Quality Temporal Supersampling", SIGGRAPH course: neighbourhood clamp). History that the
// current frame's noise could not have produced — a reflection that moved or vanished — is pulled
// into the box, so it does not linger. The blend is exponential with weight u_alpha for the new
// frame, or 1 / frames while fewer than 1 / u_alpha frames are accumulated (a running mean, so the
// first frames converge as fast as an average).
//
// Values are premultiplied (rgb * a, a) so that a pixel without a hit (a = 0) averages as "no
// reflection" rather than as black radiance. Writes u_reflection (radiance un-premultiplied, a) for
// the lighting pass and u_next (premultiplied) for the next frame; a value that is not finite is
// stored as the current frame's.
//
// Defines: LOCAL_SIZE  work-group edge in pixels

#include "common/math.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_current;             // this frame's trace: rgb radiance, a confidence
uniform sampler2D u_accumulated;         // previous accumulation, premultiplied, bilinear
uniform sampler2D u_depth;               // depth buffer, 0..1
uniform sampler2D u_motion;              // gbuffer.MOTION: uv in the previous frame minus uv here
layout(rgba16f, binding = 0) writeonly uniform image2D u_reflection;
layout(rgba16f, binding = 1) writeonly uniform image2D u_next;

uniform bool u_has_accumulated;          // false: first frame, resize, camera cut -> this frame alone
uniform float u_alpha;                   // weight of the new frame, (0, 1]
uniform float u_clip;                    // half-width of the clipping box, in standard deviations

vec4 premultiplied(ivec2 p, ivec2 size) {
    vec4 c = texelFetch(u_current, clamp(p, ivec2(0), size - 1), 0);
    return vec4(c.rgb * c.a, c.a);
}

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_reflection);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    vec4 current = premultiplied(pixel, size);
    vec4 result = current;
    float depth = texelFetch(u_depth, pixel, 0).r;
    if (u_has_accumulated && depth < 1.0) {
        vec2 previous_uv = (vec2(pixel) + 0.5) / vec2(size) + texelFetch(u_motion, pixel, 0).xy;
        if (all(greaterThanEqual(previous_uv, vec2(0.0))) && all(lessThanEqual(previous_uv, vec2(1.0)))) {
            vec4 history = textureLod(u_accumulated, previous_uv, 0.0);
            // Salvi 2016: moments of the 3x3 neighbourhood.
            vec4 m1 = vec4(0.0);
            vec4 m2 = vec4(0.0);
            for (int y = -1; y <= 1; ++y) {
                for (int x = -1; x <= 1; ++x) {
                    vec4 c = premultiplied(pixel + ivec2(x, y), size);
                    m1 += c;
                    m2 += c * c;
                }
            }
            m1 /= 9.0;
            vec4 sigma = sqrt(max(m2 / 9.0 - m1 * m1, 0.0));
            history = clamp(history, m1 - u_clip * sigma, m1 + u_clip * sigma);
            result = mix(history, current, u_alpha);
        }
    }
    if (any(isnan(result)) || any(isinf(result))) {
        result = current;
    }
    result = clamp(result, vec4(0.0), vec4(HALF_MAX));
    imageStore(u_next, pixel, result);
    vec3 radiance = result.a > 1e-4 ? result.rgb / result.a : vec3(0.0);
    imageStore(u_reflection, pixel, vec4(min(radiance, vec3(HALF_MAX)), result.a));
}
