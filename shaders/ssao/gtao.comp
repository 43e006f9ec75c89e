#version 430 core
// Ground-truth ambient occlusion (compute): Jimenez, Wu, Pesce, Jarabo 2016, "Practical Real-Time
// Strategies for Accurate Indirect Occlusion" (SIGGRAPH course), following the structure of Intel's
// XeGTAO (Filip Strugar 2021, XeGTAO.hlsli, MIT licence) without its depth mips and bent normals.
//
// Per pixel, SLICES planes through the view vector (screen directions at angles (k + noise) pi /
// SLICES); in each, STEPS depth samples per side find the two horizon angles h1 <= n <= h2 around
// the angle n of the normal projected into the slice; the cosine-weighted visible arc between them
// has the closed form (the paper's eq. 10)
//     a = 1/4 (-cos(2 h1 - n) + cos n + 2 h1 sin n) + 1/4 (-cos(2 h2 - n) + cos n + 2 h2 sin n),
// weighted by the projected normal's length; the mean over slices is the cosine-weighted
// visibility, the quantity the lighting uses. That mean is 1 for an open surface only on average
// over slice angles (a slice of a tilted surface holds more or less than its share of the
// hemisphere: |n_p| (cos n + n sin n)), so with few slices an open floor came out as noise between
// 0.87 and 1.13, clamped to 1 -- a mean of 0.978. We divide instead by the same sum with both
// horizons at the tangent plane (a ratio estimator): exactly 1 where nothing occludes, and the
// same limit as the slices grow.
//
// * falloff: a sample's horizon is blended toward the lowest one as its distance goes from
//   (1 - u_falloff) radius to the radius (XeGTAO's falloff; 0: a hard cut at the radius);
// * thickness heuristic (the paper's section 4.3): a sample below the current horizon lowers it by
//   u_thickness of the difference, so that thin objects occlude less than height-field walls;
// * samples are spread as s^2 over the screen radius (XeGTAO's SampleDistributionPower 2) with a
//   golden-ratio jitter per step, starting 1.3 pixels out (XeGTAO's pixelTooCloseThreshold), and
//   the slice angle is interleaved gradient noise, changing each frame (Jimenez 2014).
//
// Defines: LOCAL_SIZE, SCALE (ssao/common.glsl), SLICES, STEPS

#include "ssao/common.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_geometry;   // view normal, view distance (ssao/prepare.comp)
uniform float u_radius;         // metres
uniform float u_thickness;      // [0, 1]
uniform float u_falloff;        // fraction of the radius
uniform float u_intensity;      // exponent on the result
uniform int u_frame;            // frame counter, for the noise
layout(r16f, binding = 0) writeonly uniform image2D u_ao;

// XeGTAO's pixelTooCloseThreshold: the first sample at least this many pixels out.
#define MIN_OFFSET_PIXELS 1.3

// Cosine of the horizon of the sample at AO pixel position `pixel` (in AO pixels) seen from P along the view vector V, blended
// toward `low` by the falloff; `low` too where nothing is known (off screen, sky).
float sample_horizon(vec2 pixel, ivec2 size, vec3 P, vec3 V, float low) {
    ivec2 t = ivec2(floor(pixel));
    vec2 uv = ((pixel - 0.5) * float(SCALE) + 0.5) / u_full_size;  // as texel_uv: AO centre q + 0.5 is pixel q * SCALE
    if (any(lessThan(t, ivec2(0))) || any(greaterThanEqual(t, size))) {
        return low;
    }
    vec4 g = texelFetch(u_geometry, t, 0);
    if (g.w <= 0.0) {
        return low;
    }
    // The point on the sample's tangent plane seen at the exact slice position `uv` (not at its pixel
    // centre, which lies off the slice's line and would raise a flat floor's horizon): the ray
    // through uv meets the plane of the texel's point and normal.
    vec3 Q = view_position(texel_uv(t), g.w);
    vec3 ray = view_position(uv, 1.0);
    float along = dot(g.xyz, ray);
    float d = abs(along) > 1e-4 ? dot(g.xyz, Q) / along : g.w;
    vec3 delta = (d > 0.5 * g.w && d < 2.0 * g.w ? ray * d : Q) - P;
    float dist = length(delta);
    if (dist < 1e-6) {
        return low;
    }
    float shc = dot(delta / dist, V);
    float weight = u_falloff > 0.0 ? clamp((u_radius - dist) / (u_falloff * u_radius), 0.0, 1.0)
                                   : (dist < u_radius ? 1.0 : 0.0);
    return mix(low, shc, weight);
}

// The horizon update of one side: the highest so far, lowered by the thickness heuristic.
float update_horizon(float h, float shc) {
    return shc > h ? shc : mix(h, shc, u_thickness);
}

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
    vec3 V = normalize(-P);
    // The radius in AO pixels at this depth (P[1][1] / d is the projected height of a metre per
    // half the viewport).
    float radius_pixels = u_radius * u_proj_scale.y * 0.5 * u_full_size.y / (g.w * float(SCALE));
    float min_s = MIN_OFFSET_PIXELS / max(radius_pixels, 1e-3);
    float slice_noise = interleaved_gradient_noise(vec2(q), u_frame);
    float step_noise = interleaved_gradient_noise(vec2(q) + vec2(47.0, 17.0), u_frame);
    vec2 origin = vec2(q) + 0.5;

    float visibility = 0.0;
    float open_total = 0.0;
    for (int slice = 0; slice < SLICES; ++slice) {
        float phi = (float(slice) + slice_noise) * PI / float(SLICES);
        vec2 omega = vec2(cos(phi), sin(phi));
        vec3 direction = vec3(omega, 0.0);
        vec3 ortho = direction - dot(direction, V) * V;
        vec3 axis = normalize(cross(ortho, V));
        vec3 projected = N - axis * dot(N, axis);
        float projected_length = length(projected);
        if (projected_length < 1e-4) {
            continue;  // the normal lies along the slice's axis: the slice holds none of its hemisphere
        }
        float sign_n = dot(ortho, projected) >= 0.0 ? 1.0 : -1.0;
        float cos_n = clamp(dot(projected, V) / projected_length, -1.0, 1.0);
        float n = sign_n * acos(cos_n);
        float low0 = cos(n + 0.5 * PI);  // side +omega: horizon at the tangent plane
        float low1 = cos(n - 0.5 * PI);  // side -omega
        float h0 = low0;
        float h1 = low1;
        for (int k = 0; k < STEPS; ++k) {
            float jitter = fract(step_noise + float(slice + k * SLICES) * INV_GOLDEN);
            float s = (float(k) + jitter) / float(STEPS);
            s = s * s + min_s;
            vec2 offset = omega * (s * radius_pixels);
            h0 = update_horizon(h0, sample_horizon(origin + offset, size, P, V, low0));
            h1 = update_horizon(h1, sample_horizon(origin - offset, size, P, V, low1));
        }
        // Angles from the view vector, positive toward +omega, within a quarter turn of the normal.
        float a0 = n + clamp(acos(clamp(h0, -1.0, 1.0)) - n, -0.5 * PI, 0.5 * PI);
        float a1 = n + clamp(-acos(clamp(h1, -1.0, 1.0)) - n, -0.5 * PI, 0.5 * PI);
        float sin_n = sin(n);
        float arc0 = 0.25 * (cos_n + 2.0 * a0 * sin_n - cos(2.0 * a0 - n));
        float arc1 = 0.25 * (cos_n + 2.0 * a1 * sin_n - cos(2.0 * a1 - n));
        visibility += projected_length * (arc0 + arc1);
        // The same with both horizons at the tangent plane: what this slice holds of the hemisphere.
        open_total += projected_length * (cos_n + n * sin_n);
    }
    float ao = open_total > 1e-4 ? clamp(visibility / open_total, 0.0, 1.0) : 1.0;
    imageStore(u_ao, q, vec4(pow(ao, u_intensity)));
}
