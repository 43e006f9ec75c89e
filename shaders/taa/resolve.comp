#version 430 core
// Temporal anti-aliasing resolve (compute; engine/render/taa.py): this frame's jittered lit HDR
// (u_current) blended into the previous frames' resolve (u_history), reprojected by the G-buffer's
// motion vectors and clipped to what this frame's neighbourhood holds.
//
// 1. Reprojection. The motion of the nearest surface in the 3x3 neighbourhood (Karis 2014,
//    "High Quality Temporal Supersampling", SIGGRAPH Advances course: the closest depth's velocity,
//    so the edge of a moving object carries its motion) moves the pixel to where it was; the
//    history is read there with a Catmull-Rom filter, in 9 bilinear taps (Pettineo 2016, "Catmull-
//    Rom texture sampling in 9 taps", after Jimenez 2016, "Filmic SMAA", SIGGRAPH course): sharper
//    than bilinear, which blurs a little more each frame that something moves. At a texel's centre
//    (a still) it is exactly that texel. Off screen: no history.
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
// Values are linear radiance; a value that is not finite is taken as 0 (current) or dropped
// (history), as the SSR history does. The first frame after a cut does not come here: the pass
// keeps it as the history unchanged (copy.comp), so it is exactly the frame without TAA.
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

vec4 current_at(ivec2 p, ivec2 size) {
    vec4 c = texelFetch(u_current, clamp(p, ivec2(0), size - 1), 0);
    return (any(isnan(c)) || any(isinf(c))) ? vec4(0.0, 0.0, 0.0, c.a) : c;
}

// Pettineo 2016: the 4x4 Catmull-Rom filter as 9 bilinear taps (the weights of the two middle
// texels of each axis folded into one tap between them).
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
    vec3 sum = vec3(0.0);
    sum += textureLod(u_history, vec2(t0.x, t0.y), 0.0).rgb * w0.x * w0.y;
    sum += textureLod(u_history, vec2(t12.x, t0.y), 0.0).rgb * w12.x * w0.y;
    sum += textureLod(u_history, vec2(t3.x, t0.y), 0.0).rgb * w3.x * w0.y;
    sum += textureLod(u_history, vec2(t0.x, t12.y), 0.0).rgb * w0.x * w12.y;
    sum += textureLod(u_history, vec2(t12.x, t12.y), 0.0).rgb * w12.x * w12.y;
    sum += textureLod(u_history, vec2(t3.x, t12.y), 0.0).rgb * w3.x * w12.y;
    sum += textureLod(u_history, vec2(t0.x, t3.y), 0.0).rgb * w0.x * w3.y;
    sum += textureLod(u_history, vec2(t12.x, t3.y), 0.0).rgb * w12.x * w3.y;
    sum += textureLod(u_history, vec2(t3.x, t3.y), 0.0).rgb * w3.x * w3.y;
    return max(sum, vec3(0.0));   // the filter's negative lobes can overshoot below 0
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

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_resolved);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    vec4 current = current_at(pixel, size);
    vec3 result = current.rgb;
    {
        vec3 m1 = vec3(0.0);
        vec3 m2 = vec3(0.0);
        vec3 low = vec3(HALF_MAX);
        vec3 high = vec3(-HALF_MAX);
        float nearest = 2.0;
        ivec2 nearest_pixel = pixel;
        for (int y = -1; y <= 1; ++y) {
            for (int x = -1; x <= 1; ++x) {
                ivec2 p = pixel + ivec2(x, y);
                vec3 c = rgb_to_ycocg(current_at(p, size).rgb);
                m1 += c;
                m2 += c * c;
                low = min(low, c);
                high = max(high, c);
                float d = texelFetch(u_depth, clamp(p, ivec2(0), size - 1), 0).r;
                if (d < nearest) {
                    nearest = d;
                    nearest_pixel = clamp(p, ivec2(0), size - 1);
                }
            }
        }
        vec2 motion = texelFetch(u_motion, nearest_pixel, 0).rg;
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
    }
    imageStore(u_resolved, pixel, vec4(clamp(result, vec3(0.0), vec3(HALF_MAX)), current.a));
}
