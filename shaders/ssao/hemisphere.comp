#version 430 core
// Hemisphere SSAO (compute), the seed's method: SAMPLES points in the hemisphere around the normal,
// each counted as occluded when it lies behind the depth buffer; AO = 1 - occluded / SAMPLES.
//
// * Directions are regular over the hemisphere: a Fibonacci spiral on the unit disk (Vogel 1979)
//   lifted onto the hemisphere (Malley's method), so that they are cosine-distributed and the
//   plain count estimates cosine-weighted visibility, the quantity the lighting uses;
// * each point is at a random distance up to u_radius along its direction: a golden-ratio sequence
//   over the samples, started at a per-pixel noise value. Distances follow sqrt(u), denser toward
//   the radius: a point at distance l behind an occluder at distance t < l counts, so P(count) =
//   1 - (t / R)^2 instead of uniform distances' 1 - t / R, nearer the binary "hit within the radius"
//   of the ray-traced reference (engine/render/raytrace_ao.py; tests/test_ssao.py bounds the error);
// * the spiral is rotated about the normal per pixel by interleaved gradient noise that changes
//   each frame (Jimenez 2014), turning banding into noise that the blur removes;
// * range check: an occluder whose depth differs from the point's by more than the radius does not
//   count (Crytek's, Mittring 2007), so a foreground object does not darken the wall behind it;
// * depth bias: the points start u_bias off the surface along the normal and must be u_bias behind
//   the buffer to count.
//
// Defines: LOCAL_SIZE, SCALE (ssao/common.glsl), SAMPLES

#include "ssao/common.glsl"
#include "common/sampling.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_geometry;   // view normal, view distance (ssao/prepare.comp)
uniform float u_radius;         // metres
uniform float u_bias;           // metres
uniform float u_intensity;      // exponent on the result
uniform int u_frame;            // frame counter, for the noise
layout(r16f, binding = 0) writeonly uniform image2D u_ao;

void main() {
    ivec2 q = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_ao);
    if (q.x >= size.x || q.y >= size.y) {
        return;
    }
    vec4 g = texelFetch(u_geometry, q, 0);
    if (g.w <= 0.0) {
        imageStore(u_ao, q, vec4(1.0));
        return;
    }
    vec3 P = view_position(texel_uv(q), g.w);
    vec3 N = g.xyz;
    mat3 frame = basis_around(N);
    float rotation = 2.0 * PI * interleaved_gradient_noise(vec2(q), u_frame);
    float start = interleaved_gradient_noise(vec2(q) + vec2(47.0, 17.0), u_frame);
    vec3 origin = P + N * u_bias;
    int occluded = 0;
    for (int i = 0; i < SAMPLES; ++i) {
        float u = (float(i) + 0.5) / float(SAMPLES);
        float r = sqrt(u);
        float phi = float(i) * GOLDEN_ANGLE + rotation;
        vec3 dir = frame * vec3(r * cos(phi), r * sin(phi), sqrt(1.0 - u));
        float len = u_radius * sqrt(fract(start + float(i) * INV_GOLDEN));
        vec3 S = origin + dir * len;
        if (S.z >= 0.0) {
            continue;
        }
        vec2 uv = project_uv(S);
        if (any(lessThan(uv, vec2(0.0))) || any(greaterThanEqual(uv, vec2(1.0)))) {
            continue;  // off screen: nothing known, counted as open
        }
        ivec2 t = min(ivec2(uv * u_full_size) / SCALE, size - 1);
        float d = texelFetch(u_geometry, t, 0).w;
        if (d <= 0.0) {
            continue;  // sky
        }
        bool behind = d < -S.z - u_bias;
        bool in_range = abs(g.w - d) < u_radius;
        occluded += int(behind && in_range);
    }
    float ao = 1.0 - float(occluded) / float(SAMPLES);
    imageStore(u_ao, q, vec4(pow(ao, u_intensity)));
}
