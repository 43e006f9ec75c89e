#version 430 core
// Temporal anti-aliasing resolve (compute; engine/render/taa.py): this frame's jittered lit HDR
// (u_current) blended into the previous frames' resolve (u_history), reprojected by the G-buffer's
// motion vectors and clipped to what this frame's neighbourhood holds.
//
// 1. Reprojection. The motion of the nearest surface in the 3x3 neighbourhood (Karis 2014,
//    "High Quality Temporal Supersampling", SIGGRAPH Advances course: the closest depth's velocity,
//    so the edge of a moving object carries its motion) moves the pixel to where it was; the
//    history is read there with a Catmull-Rom filter in 5 bilinear taps (Jimenez 2016, "Filmic
//    SMAA: Sharp Morphological and Temporal Antialiasing", SIGGRAPH Advances course: the 9-tap
//    form of Pettineo 2016, "Catmull-Rom texture sampling in 9 taps", less its 4 corner taps, whose
//    weights are the products of the two small outer lobes, and renormalised): sharper than
//    bilinear, which blurs a little more each frame that something moves. At a texel's centre (a
//    still: the weights are 0, 1, 0, 0) it is exactly that texel. Off screen: no history.
// 2. Clipping. The history is clipped, in YCoCg (Karis 2014), toward the centre of the box mean +-
//    u_gamma * sigma of the 3x3 neighbourhood of this frame (Salvi 2016, "An Excursion in Temporal
//    Supersampling", GDC: variance clipping), so a colour this frame could not have produced there
//    (a disocclusion, a change of light) does not linger. Where the pixel moves less than STILL_PIXELS,
//    the box grows toward the neighbourhood's min and max (Karis's box): at an aliased, jittered
//    still edge the variance box is narrower than the pixel's own true average, which would be
//    clipped every frame and never converge (tests/test_taa.py measures it).
// 3. Blend: mix(history, current, u_alpha); u_alpha is 1 / frames for the first frames after a cut
//    (a running mean: a still converges to the exact average of its jittered samples), then
//    1 - TAA.feedback.
//
// Cost (engine/render/taa.py has the figures): one invocation resolves a 2x2 block of pixels from
// the 4x4 texels around it, each fetched, made finite and converted to YCoCg once (4 fetches a pixel
// instead of 9), the depths in 4 textureGathers, and the block's 3x3 sums share their column sums.
// (A work group's tile in shared memory was no faster on llvmpipe, whose shared loads are per lane,
// nor were 4x2 or 4x4 blocks.)
//
// Values are linear radiance; a value that is not finite is taken as 0 (current) or dropped
// (history), as the SSR history does. The first frame after a cut does not come here: the pass
// keeps it as the history unchanged, so it is exactly the frame without TAA.
//
// Defines: LOCAL_SIZE  work-group edge in pixels; STILL_PIXELS  motion (pixels) under which the
// box widens (engine/render/taa.py)

#include "common/math.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_current;     // this frame's lit HDR (nearest)
uniform sampler2D u_history;     // the previous resolve (bilinear)
uniform sampler2D u_motion;      // G-buffer motion: uv in the previous frame minus uv in this one
uniform sampler2D u_depth;       // depth buffer, 0..1
layout(rgba16f, binding = 0) writeonly uniform image2D u_resolved;

uniform float u_alpha;           // weight of this frame, (0, 1]
uniform float u_gamma;           // TAA.variance_gamma

vec3 rgb_to_ycocg(vec3 c) {
    return vec3(0.25 * c.r + 0.5 * c.g + 0.25 * c.b, 0.5 * c.r - 0.5 * c.b, -0.25 * c.r + 0.5 * c.g - 0.25 * c.b);
}

vec3 ycocg_to_rgb(vec3 c) {
    return vec3(c.x + c.y - c.z, c.x + c.z, c.x - c.y - c.z);
}

// This frame's texel `p` (inside the image), 0 where it is not finite.
vec4 current_at(ivec2 p) {
    vec4 c = texelFetch(u_current, p, 0);
    return (any(isnan(c)) || any(isinf(c))) ? vec4(0.0, 0.0, 0.0, c.a) : c;
}

vec3 history_at(vec2 uv) {
    return textureLod(u_history, uv, 0.0).rgb;
}

// Jimenez 2016: the 4x4 Catmull-Rom filter in 5 bilinear taps (the two middle texels of each axis
// folded into one tap between them, as in Pettineo's 9, and the 4 corner taps left out).
vec3 sample_catmull_rom(vec2 uv, vec2 size) {
    vec2 position = uv * size;
    vec2 center = floor(position - 0.5) + 0.5;
    vec2 f = position - center;
    vec2 w0 = f * (-0.5 + f * (1.0 - 0.5 * f));
    vec2 w1 = 1.0 + f * f * (-2.5 + 1.5 * f);
    vec2 w2 = f * (0.5 + f * (2.0 - 1.5 * f));
    vec2 w3 = f * f * (-0.5 + 0.5 * f);
    vec2 w12 = w1 + w2;
    vec2 t0 = (center - 1.0) / size;
    vec2 t12 = (center + w2 / w12) / size;
    vec2 t3 = (center + 2.0) / size;
    float wc = w12.x * w12.y;
    float wl = w0.x * w12.y;
    float wr = w3.x * w12.y;
    float wb = w12.x * w0.y;
    float wt = w12.x * w3.y;
    vec3 sum = history_at(t12) * wc
             + history_at(vec2(t0.x, t12.y)) * wl + history_at(vec2(t3.x, t12.y)) * wr
             + history_at(vec2(t12.x, t0.y)) * wb + history_at(vec2(t12.x, t3.y)) * wt;
    return max(sum / (wc + wl + wr + wb + wt), vec3(0.0));   // negative lobes can overshoot below 0
}

// Karis 2014 (after Playdead's INSIDE): move `value` toward the box's centre until it is inside.
vec3 clip_to_box(vec3 value, vec3 low, vec3 high) {
    vec3 center = 0.5 * (high + low);
    vec3 extent = 0.5 * (high - low) + 1e-6;
    vec3 offset = value - center;
    vec3 units = abs(offset / extent);
    float most = max(units.x, max(units.y, units.z));
    return most > 1.0 ? center + offset / most : value;
}

// Resolves `pixel` from its 3x3 neighbourhood's moments (m1, m2: sums of YCoCg and its square),
// YCoCg min and max, and the offset of its nearest depth; `current` is its own value.
vec4 resolve(ivec2 pixel, ivec2 size, vec4 current, vec3 m1, vec3 m2, vec3 low, vec3 high, ivec2 nearest_offset) {
    vec3 result = current.rgb;
    vec2 motion = texelFetch(u_motion, clamp(pixel + nearest_offset, ivec2(0), size - 1), 0).rg;
    vec2 uv = (vec2(pixel) + 0.5) / vec2(size) + motion;
    if (all(greaterThanEqual(uv, vec2(0.0))) && all(lessThanEqual(uv, vec2(1.0)))) {
        vec3 history = sample_catmull_rom(uv, vec2(size));
        if (!any(isnan(history)) && !any(isinf(history))) {
            m1 /= 9.0;
            vec3 sigma = sqrt(max(m2 / 9.0 - m1 * m1, 0.0));
            float still = 1.0 - clamp(length(motion * vec2(size)) / STILL_PIXELS, 0.0, 1.0);
            vec3 box_low = m1 - u_gamma * sigma;
            vec3 box_high = m1 + u_gamma * sigma;
            box_low = mix(box_low, min(box_low, low), still);
            box_high = mix(box_high, max(box_high, high), still);
            history = ycocg_to_rgb(clip_to_box(rgb_to_ycocg(history), box_low, box_high));
            result = mix(history, current.rgb, u_alpha);
        }
    }
    return vec4(clamp(result, vec3(0.0), vec3(HALF_MAX)), current.a);
}

// Pixel (BX, BY) of the block (constants, so that every array index below is one).
#define RESOLVE_PIXEL(BX, BY) {                                                                   \
    ivec2 pixel = base + ivec2(BX, BY);                                                           \
    if (pixel.x < size.x && pixel.y < size.y) {                                                   \
        /* The nearest depth, the first in raster order on ties (Karis 2014). */                  \
        float nearest = 2.0;                                                                      \
        ivec2 nearest_offset = ivec2(0);                                                          \
        for (int y = 0; y < 3; ++y) {                                                             \
            for (int x = 0; x < 3; ++x) {                                                         \
                float depth = d[(BY + y) * 4 + BX + x];                                           \
                if (depth < nearest) {                                                            \
                    nearest = depth;                                                              \
                    nearest_offset = ivec2(x - 1, y - 1);                                         \
                }                                                                                 \
            }                                                                                     \
        }                                                                                         \
        int k = BY * 4 + BX;                                                                      \
        imageStore(u_resolved, pixel, resolve(pixel, size, inner[BY * 2 + BX],                    \
            s1[k] + s1[k + 1] + s1[k + 2], s2[k] + s2[k + 1] + s2[k + 2],                        \
            min(lo[k], min(lo[k + 1], lo[k + 2])), max(hi[k], max(hi[k + 1], hi[k + 2])),        \
            nearest_offset));                                                                     \
    }                                                                                             \
}

// One invocation: the 2x2 block of pixels from `base` (engine/render/taa.py dispatches a
// quarter of the pixels, taa.BLOCK), from the 4x4 texels around it.
void main() {
    ivec2 size = imageSize(u_resolved);
    ivec2 base = ivec2(gl_GlobalInvocationID.xy) * 2;
    if (base.x >= size.x || base.y >= size.y) {
        return;
    }
    vec3 c[16];       // YCoCg of texel (x, y) of the 4x4, at [y * 4 + x]; (1, 1) is `base`
    float d[16];      // its depth
    vec4 inner[4];    // the block's own pixels, as stored
    for (int y = 0; y < 4; ++y) {
        for (int x = 0; x < 4; ++x) {
            ivec2 p = clamp(base + ivec2(x - 1, y - 1), ivec2(0), size - 1);
            vec4 value = current_at(p);
            if (x >= 1 && x <= 2 && y >= 1 && y <= 2) {
                inner[(y - 1) * 2 + x - 1] = value;
            }
            c[y * 4 + x] = rgb_to_ycocg(value.rgb);
        }
    }
    // The depths, 2x2 texels a textureGather at their shared corner (clamped at the edges as the
    // fetches above): its components are texels (0, 1), (1, 1), (1, 0), (0, 0) of the 2x2.
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            vec4 q = textureGather(u_depth, vec2(base + ivec2(2 * i, 2 * j)) / vec2(size), 0);
            d[(2 * j) * 4 + 2 * i] = q.w;
            d[(2 * j) * 4 + 2 * i + 1] = q.z;
            d[(2 * j + 1) * 4 + 2 * i] = q.x;
            d[(2 * j + 1) * 4 + 2 * i + 1] = q.y;
        }
    }
    // Each column's sums over 3 rows: rows 0..2 for the block's first row of pixels, 1..3 for its
    // second.
    vec3 s1[8], s2[8], lo[8], hi[8];
    for (int by = 0; by < 2; ++by) {
        for (int x = 0; x < 4; ++x) {
            vec3 a = c[by * 4 + x], b = c[(by + 1) * 4 + x], e = c[(by + 2) * 4 + x];
            s1[by * 4 + x] = a + b + e;
            s2[by * 4 + x] = a * a + b * b + e * e;
            lo[by * 4 + x] = min(a, min(b, e));
            hi[by * 4 + x] = max(a, max(b, e));
        }
    }
    RESOLVE_PIXEL(0, 0)
    RESOLVE_PIXEL(1, 0)
    RESOLVE_PIXEL(0, 1)
    RESOLVE_PIXEL(1, 1)
}
