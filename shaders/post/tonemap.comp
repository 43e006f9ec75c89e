#version 430 core
// Tone mapping (compute): linear HDR radiance -> exposure -> filmic curve -> sRGB -> RGBA8.
//
// Defines (from engine/render/tonemap.py, built from the Tonemap settings):
//   LOCAL_SIZE   work-group edge in pixels
//   CURVE        CURVE_ACES (filmic) or CURVE_LINEAR (clamp only), then the sRGB OETF
//                or CURVE_RAW (debug views: clamp only, no exposure, no OETF: output = round(value * 255))

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_hdr;                                   // linear RGB radiance
layout(rgba8, binding = 0) writeonly uniform image2D u_ldr;
uniform float u_exposure;                                  // stops (EV): radiance is scaled by 2^u_exposure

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
    vec3 x = hdr * exp2(u_exposure);
#if CURVE == CURVE_ACES
    x = aces_narkowicz(x);
#elif CURVE == CURVE_LINEAR
    x = clamp(x, 0.0, 1.0);
#else
#error "unknown CURVE"
#endif
    vec3 display = srgb_oetf(x);
#endif
    imageStore(u_ldr, pixel, vec4(display, 1.0));
}
