#version 430 core
// Tone mapping (compute): linear HDR radiance -> exposure -> filmic curve -> sRGB -> RGBA8.
//
// Defines (from engine/render/tonemap.py, built from the Tonemap settings):
//   LOCAL_SIZE   work-group edge in pixels
//   CURVE        CURVE_ACES (filmic), CURVE_AGX (filmic) or CURVE_LINEAR (clamp only), then the
//                sRGB OETF; or CURVE_RAW (debug views: clamp only, no exposure, no OETF:
//                output = round(value * 255))
//   EXPOSURE_BUFFER  1: the exposure is read from the exposure pass's buffer (exposure/exposure.glsl)

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

#include "exposure/exposure.glsl"

uniform sampler2D u_hdr;                                   // linear RGB radiance
layout(rgba8, binding = 0) writeonly uniform image2D u_ldr;

// ACES filmic curve, fitted: Narkowicz 2016 (blog post of 2016-01-06), "ACES Filmic Tone Mapping
// Curve", a fit of ACES ODT(RRT(x)) for Rec.709 without its 2.4 gamma (max fit error 0.0138).
// The fit is pre-exposed (1 maps to about 0.8); multiply x by 0.6 for the original ACES exposure.
vec3 aces_narkowicz(vec3 x) {
    const float a = 2.51;
    const float b = 0.03;
    const float c = 2.43;
    const float d = 0.59;
    const float e = 0.14;
    return clamp((x * (a * x + b)) / (x * (c * x + d) + e), 0.0, 1.0);
}

// AgX (T. J. Sobotka, 2022, github.com/sobotka/AgX), the view transform Blender 4 ships, in the
// polynomial form of B. Wrensch 2023, "Minimal AgX Implementation" (iolite-engine.com): an inset
// matrix toward the achromatic axis, a log2 encoding of [-12.47393, +4.026069] stops around 0.18,
// a 6th-order fit of AgX's default-contrast sigmoid (mean squared error 3.67e-6), and the outset
// matrix; the result is display-referred with a 2.2 power, linearised here so the sRGB OETF
// below encodes it as it does the other curves. Matrices and coefficients are Wrensch's.
vec3 agx_contrast(vec3 x) {
    vec3 x2 = x * x;
    vec3 x4 = x2 * x2;
    return 15.5 * x4 * x2 - 40.14 * x4 * x + 31.96 * x4 - 6.868 * x2 * x + 0.4298 * x2 + 0.1191 * x - 0.00232;
}

vec3 agx(vec3 x) {
    const mat3 inset = mat3(0.842479062253094, 0.0423282422610123, 0.0423756549057051,
                            0.0784335999999992, 0.878468636469772, 0.0784336,
                            0.0792237451477643, 0.0791661274605434, 0.879142973793104);
    const mat3 outset = mat3(1.19687900512017, -0.0528968517574562, -0.0529716355144438,
                             -0.0980208811401368, 1.15190312990417, -0.0980434501171241,
                             -0.0990297440797205, -0.0989611768448433, 1.15107367264116);
    const float min_ev = -12.47393;
    const float max_ev = 4.026069;
    vec3 v = inset * x;
    v = clamp(log2(max(v, vec3(1e-10))), min_ev, max_ev);
    v = (v - min_ev) / (max_ev - min_ev);
    v = agx_contrast(v);
    v = outset * v;
    return pow(clamp(v, 0.0, 1.0), vec3(2.2));
}

// sRGB opto-electronic transfer function, linear [0, 1] -> encoded [0, 1] (IEC 61966-2-1:1999).
vec3 srgb_oetf(vec3 linear) {
    vec3 lo = linear * 12.92;
    vec3 hi = 1.055 * pow(linear, vec3(1.0 / 2.4)) - 0.055;
    return mix(hi, lo, lessThanEqual(linear, vec3(0.0031308)));
}

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_ldr);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    vec3 hdr = max(texelFetch(u_hdr, pixel, 0).rgb, vec3(0.0));
#if CURVE == CURVE_RAW
    vec3 display = clamp(hdr, 0.0, 1.0);
#else
    vec3 x = hdr * EXPOSURE;
#if CURVE == CURVE_ACES
    x = aces_narkowicz(x);
#elif CURVE == CURVE_AGX
    x = agx(x);
#elif CURVE == CURVE_LINEAR
    x = clamp(x, 0.0, 1.0);
#else
#error "unknown CURVE"
#endif
    vec3 display = srgb_oetf(x);
#endif
    imageStore(u_ldr, pixel, vec4(display, 1.0));
}
