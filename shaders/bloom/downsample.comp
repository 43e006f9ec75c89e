#version 430 core
// Bloom, downsampling (compute): one level of the chain from the one above it, with the 13-tap
// filter of Jimenez 2014 ("Next Generation Post Processing in Call of Duty: Advanced Warfare",
// SIGGRAPH course, slides 150-160): five overlapping 2 x 2 boxes of bilinear taps, the centre box
// weighted 0.5 and the four corner boxes 0.125 each (the weights sum to 1, so light is kept). At
// the destination's centre, which sits on a corner of the source's texels, taps 1 and 2 source
// texels away cover a 6 x 6 footprint without the aliasing of a plain 2 x 2 box.
//
// FIRST (the full-size HDR frame -> the chain's first level): each box is weighted by Karis's
// average, 1 / (1 + luma) of its exposed luminance (Karis 2013, "Tone mapping", graphicrants.blogspot
// .com; Jimenez's slide 156), so that one very bright pixel (a firefly) does not flicker as it
// moves; with u_threshold > 0 each box keeps only its light above the threshold (exposed
// brightness, a quadratic soft knee of half the threshold, as Unity's and Unreal's prefilter);
// values that are not finite count as 0.
//
// Defines: FIRST (0 or 1), EXPOSURE_BUFFER (exposure/exposure.glsl).

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

#include "exposure/exposure.glsl"

uniform sampler2D u_source;  // bilinear, clamped to the edge; level u_level is read
uniform int u_level;
uniform float u_threshold;   // exposed brightness; 0: everything blooms
layout(rgba16f, binding = 0) writeonly uniform image2D u_out;

const vec3 LUMA = vec3(0.2126, 0.7152, 0.0722);  // Rec. 709 luminance (ITU-R BT.709-6)

vec3 tap(vec2 uv) {
    vec3 c = textureLod(u_source, uv, float(u_level)).rgb;
#if FIRST
    c = any(isnan(c)) || any(isinf(c)) ? vec3(0.0) : max(c, vec3(0.0));
#endif
    return c;
}

#if FIRST
vec3 prefilter(vec3 c) {
    if (u_threshold <= 0.0) {
        return c;
    }
    float brightness = max(c.r, max(c.g, c.b)) * EXPOSURE;
    float knee = 0.5 * u_threshold;
    float soft = clamp(brightness - u_threshold + knee, 0.0, 2.0 * knee);
    soft = soft * soft / (4.0 * knee + 1e-5);
    return c * max(soft, brightness - u_threshold) / max(brightness, 1e-5);
}

float karis(vec3 c) {
    return 1.0 / (1.0 + dot(c, LUMA) * EXPOSURE);
}
#endif

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_out);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    vec2 uv = (vec2(pixel) + 0.5) / vec2(size);
    vec2 t = 1.0 / vec2(textureSize(u_source, u_level));
    vec3 a = tap(uv + vec2(-2.0, 2.0) * t);
    vec3 b = tap(uv + vec2(0.0, 2.0) * t);
    vec3 c = tap(uv + vec2(2.0, 2.0) * t);
    vec3 d = tap(uv + vec2(-2.0, 0.0) * t);
    vec3 e = tap(uv);
    vec3 f = tap(uv + vec2(2.0, 0.0) * t);
    vec3 g = tap(uv + vec2(-2.0, -2.0) * t);
    vec3 h = tap(uv + vec2(0.0, -2.0) * t);
    vec3 i = tap(uv + vec2(2.0, -2.0) * t);
    vec3 j = tap(uv + vec2(-1.0, 1.0) * t);
    vec3 k = tap(uv + vec2(1.0, 1.0) * t);
    vec3 l = tap(uv + vec2(-1.0, -1.0) * t);
    vec3 m = tap(uv + vec2(1.0, -1.0) * t);
    vec3 box0 = (j + k + l + m) * 0.25;
    vec3 box1 = (a + b + d + e) * 0.25;
    vec3 box2 = (b + c + e + f) * 0.25;
    vec3 box3 = (d + e + g + h) * 0.25;
    vec3 box4 = (e + f + h + i) * 0.25;
#if FIRST
    box0 = prefilter(box0);
    box1 = prefilter(box1);
    box2 = prefilter(box2);
    box3 = prefilter(box3);
    box4 = prefilter(box4);
    float w0 = 0.5 * karis(box0);
    float w1 = 0.125 * karis(box1);
    float w2 = 0.125 * karis(box2);
    float w3 = 0.125 * karis(box3);
    float w4 = 0.125 * karis(box4);
    vec3 result = (box0 * w0 + box1 * w1 + box2 * w2 + box3 * w3 + box4 * w4) / (w0 + w1 + w2 + w3 + w4);
#else
    vec3 result = box0 * 0.5 + (box1 + box2 + box3 + box4) * 0.125;
#endif
    imageStore(u_out, pixel, vec4(result, 1.0));
}
