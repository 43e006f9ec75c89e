#version 430 core
// Screen-space reflections (compute): G-buffer + depth + last frame's lit HDR -> reflected radiance
// and its confidence (engine/render/ssr.py).
//
// Per pixel: the view position rebuilt from depth, the G-buffer normal, the reflected direction
// (mirror, or GGX visible-normal samples in the stochastic mode); the ray is marched in screen space
// with the perspective-correct DDA of McGuire & Mara 2014 ("Efficient GPU Screen-Space Ray Tracing",
// JCGT 3(4)): its end points are projected, and 1/w and z/w, linear in screen space, are stepped
// with the pixel position, so the view depth of the ray is exact at every step. Every u_stride
// pixels along the major axis the ray's depth interval since the last step is tested against the
// depth buffer thickened by u_thickness; the first crossing is refined by REFINE_STEPS bisections
// (the seed's "recherche binaire"); the first step is jittered per pixel and per frame by
// interleaved gradient noise (Jimenez 2014, "Next Generation Post Processing in Call of Duty:
// Advanced Warfare"). A hit on a back face (its normal along the ray) is rejected. The history
// (engine/render/history.py) is read where the hit's surface was in the previous frame -- the hit
// pixel moved by its motion vector (gbuffer.MOTION: the camera's motion and the object's own) --
// at a mip level that covers the GGX lobe's footprint at the hit in the mip mode.
//
// Output: rgb = reflected radiance (linear), a = confidence in [0, 1], the product of the fades
// (steps, screen edge, rays toward the camera, roughness). 0 where nothing was found. The output
// image may be smaller than the frame (SSR.half_res): its pixel q traces the frame's pixel
// q * u_scale + u_offset, and ssr/upsample.comp resolves the frame's pixels from it.
//
// Defines (from engine/render/ssr.py, built from the SSR settings):
//   LOCAL_SIZE     work-group edge in pixels
//   MODE           MODE_MIP or MODE_STOCHASTIC
//   TRACER         TRACER_DDA (strided DDA) or TRACER_HIZ (min-depth pyramid)
//   MAX_STEPS      most depth tests per ray
//   REFINE_STEPS   bisection steps after a crossing
//   RAYS           rays per pixel (MODE_STOCHASTIC)
//   HALF_RES       1: one ray per 2 x 2 block, and the traced pixels' geometry written for the resolve

#include "common/math.glsl"
#include "common/camera.glsl"
#include "common/sampling.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_depth;               // depth buffer, 0..1, 1 = nothing drawn
uniform sampler2D u_normal_metallic;     // RT1: world normal, metallic
uniform sampler2D u_albedo_roughness;    // RT0: albedo, perceptual roughness
uniform sampler2D u_history;             // last frame's lit HDR, with mips
uniform sampler2D u_motion;              // gbuffer.MOTION: uv in the previous frame minus uv here
layout(rgba16f, binding = 0) writeonly uniform image2D u_reflection;
#if HALF_RES
// The traced pixels' geometry for ssr/upsample.comp: view normal, view depth (0: nothing drawn).
layout(rgba16f, binding = 1) writeonly uniform image2D u_geometry;
#endif
uniform int u_scale;                     // frame pixels per output pixel along each axis (1 or 2)
uniform ivec2 u_offset;                  // which frame pixel of its u_scale^2 block an output pixel traces
uniform int u_store_scale;               // output pixels per invocation along each axis (1, or 2 with reuse)
uniform ivec2 u_store_offset;            // the output pixel of its block this frame traces

uniform bool u_has_history;              // false: first frame, resize or camera cut -> all 0
uniform mat4 u_inverse_projection;       // clip -> view
uniform mat4 u_to_pixel;                 // view -> clip scaled so that xy / w are pixels (GL orientation)
uniform mat3 u_view_rotation;            // world -> view, for normals
uniform vec2 u_depth_params;             // (P[2][2], P[2][3]): view depth = y / (ndc_z + x)
uniform float u_near;                    // near plane, metres
uniform int u_frame;                     // frame counter, for the jitter
uniform float u_stride;                  // pixels
uniform float u_glossy_stride;           // stride multiplier at u_max_roughness
uniform float u_max_distance;            // metres
uniform float u_thickness;               // metres
uniform float u_jitter;                  // fraction of a stride
uniform float u_fade_steps;              // fraction of the march
uniform float u_fade_edge;               // fraction of the screen
uniform float u_fade_facing;             // cosine
uniform float u_max_roughness;           // perceptual
uniform float u_fade_roughness;          // perceptual
uniform float u_history_lods;            // mip levels of the history - 1
#if TRACER == TRACER_HIZ
uniform sampler2D u_hiz;                 // min-depth pyramid (hiz.comp), depth buffer values
uniform int u_hiz_levels;                // its mip levels
#endif

// This pixel's march: the stride, and the most iterations (MAX_STEPS at roughness 0). A rougher
// surface reads a wider cone of the history, so its ray is marched with a longer stride and
// proportionally fewer iterations (the same reach): u_glossy_stride times at u_max_roughness,
// linearly between. The refinement and the pixel-by-pixel march near a surface keep the hits.
float g_stride;
int g_steps;

// Positive view depth (metres) of the depth buffer at `p`; "infinitely far" where nothing was drawn,
// so that no ray is ever behind the sky.
float scene_depth(ivec2 p) {
    float d = texelFetch(u_depth, p, 0).r;
    if (d >= 1.0) {
        return 1e30;
    }
    return u_depth_params.y / (d * 2.0 - 1.0 + u_depth_params.x);
}

vec3 view_position(ivec2 p, ivec2 size) {
    float d = texelFetch(u_depth, p, 0).r;
    vec4 v = u_inverse_projection * vec4(pixel_center_uv(p, size) * 2.0 - 1.0, d * 2.0 - 1.0, 1.0);
    return v.xyz / v.w;
}

// Interleaved gradient noise in [0, 1) (Jimenez 2014), offset per frame by his 5.588238 pixel shift
// so that each frame's pattern differs.
float ign(vec2 pixel, int frame) {
    pixel += 5.588238 * float(frame & 63);
    return fract(52.9829189 * fract(dot(pixel, vec2(0.06711056, 0.00583715))));
}

// Product of the fades that do not depend on the ray: roughness cut-off.
float roughness_fade(float roughness) {
    if (u_fade_roughness <= 0.0) {
        return 1.0;
    }
    return clamp((u_max_roughness - roughness) / u_fade_roughness, 0.0, 1.0);
}

float edge_fade(vec2 uv) {
    if (u_fade_edge <= 0.0) {
        return 1.0;
    }
    vec2 e = min(uv, 1.0 - uv);
    return clamp(min(e.x, e.y) / u_fade_edge, 0.0, 1.0);
}

// The end of a trace that found a crossing between march positions `s_prev` (in front of the
// surface) and `s` (behind it), in pixels along the major axis from `p0`, at iteration `i`:
// REFINE_STEPS bisections, the back-face correction, the hit pixel and the march's progress.
bool finish(float s_prev, float s, int i, vec2 p0, vec2 dp, float q0, float dq, float k0, float dk, vec3 origin,
            vec3 dir, ivec2 size, out ivec2 hit, out float progress) {
    // Bisection between the last step in front of the surface and this one behind it.
    float lo = s_prev;
    float hi = s;
    for (int r = 0; r < REFINE_STEPS; ++r) {
        float mid = 0.5 * (lo + hi);
        float d_mid = -(q0 + dq * mid) / (k0 + dk * mid);
        // (never back into the first pixel: the ray's own surface is no hit)
        if (mid >= 1.0 && d_mid > scene_depth(ivec2(p0 + dp * mid))) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hit = ivec2(p0 + dp * hi);
    if (dot(u_view_rotation * texelFetch(u_normal_metallic, hit, 0).xyz, dir) > 0.0) {
        // A back face: at a convex edge the crossing may sit up to a pixel before `hi`, on
        // the face the ray really hits (the refinement's last interval is half a pixel).
        float back = max(hi - 1.0, 1.0);
        ivec2 before = ivec2(p0 + dp * back);
        float d_back = -(q0 + dq * back) / (k0 + dk * back);
        if (abs(d_back - scene_depth(before)) < u_thickness) {
            hit = before;
        }
    }
    float travelled = length(view_position(hit, size) - origin);
    progress = max(float(i + 1) / float(g_steps), travelled / u_max_distance);
    return true;
}

// McGuire & Mara 2014, traceScreenSpaceRay, in positive view depths and without the axis permute
// (the step is normalised by the major axis instead). `origin` and unit `dir` in view space.
// Returns whether it hit; `hit` is the hit pixel (GL orientation), `progress` the fraction of the
// march used (steps or distance, whichever is larger).
bool trace(vec3 origin, vec3 dir, float jitter, ivec2 size, out ivec2 hit, out float progress) {
    float len = u_max_distance;
    if (origin.z + dir.z * len > -u_near) {
        len = (-u_near - origin.z) / dir.z;   // cut where the ray leaves through the near plane
    }
    vec3 end = origin + dir * len;
    vec4 h0 = u_to_pixel * vec4(origin, 1.0);
    vec4 h1 = u_to_pixel * vec4(end, 1.0);
    float k0 = 1.0 / h0.w;
    float k1 = 1.0 / h1.w;
    vec2 p0 = h0.xy * k0;
    vec2 p1 = h1.xy * k1;
    float q0 = origin.z * k0;                 // z / w, linear in screen space
    float q1 = end.z * k1;
    vec2 delta = p1 - p0;
    if (dot(delta, delta) < 1e-4) {
        delta += vec2(0.01);                  // a ray straight into the screen: avoid dividing by 0
    }
    float major = max(abs(delta.x), abs(delta.y));
    vec2 dp = delta / major;                  // per pixel along the major axis
    float dq = (q1 - q0) / major;
    float dk = (k1 - k0) / major;
    vec2 bounds = vec2(size);

    // The strided DDA: step i tests the pixel at s = stride * (i + jitter) along the major axis.
    // With TRACER_HIZ (after Uludag 2014, GPU Pro 5, on this parameterisation) the march also tries
    // to skip 2^k steps at once: when the ray's depth over them (monotonic in s: the larger of its
    // ends) is in front of the nearest depth that the min-depth pyramid holds for the pixels under
    // them (the 2 x 2 texels of the level whose cells are at least as wide as the interval), none of
    // those steps -- nor the pixel-by-pixel march below -- could find a crossing, so the march
    // resumes after them with the same state. The hits are therefore the DDA's, in fewer
    // iterations where the ray crosses open space (sky, far background); k grows after each skip
    // and falls back after a refusal. MAX_STEPS counts iterations: the DDA's reach is MAX_STEPS
    // steps, the Hi-Z march's the whole ray (to the screen's edge, max_distance or the near plane)
    // when its skips leave iterations for it.
    float s_prev = 0.0;
    float d_prev = -origin.z;
    float scene_prev = scene_depth(ivec2(p0));
    int i = 0;
#if TRACER == TRACER_HIZ
    int k = 1;          // the next skip tries 2^k steps
    int wait = 0;       // plain steps before the next try
#endif
    for (int iteration = 0; iteration < g_steps; ++iteration) {
#if TRACER == TRACER_HIZ
        if (wait == 0) {
            int n = 1 << k;
            float s_end = max(g_stride * (float(i + n - 1) + jitter), 1.0);
            vec2 a = p0 + dp * (s_prev + 1.0);   // the first pixel a step or the pixel march can test
            vec2 b = p0 + dp * s_end;
            bool skipped = false;
            if (n > 1 && s_end <= major && all(greaterThanEqual(b, vec2(0.0))) && all(lessThan(b, bounds))) {
                ivec2 lo = ivec2(max(min(a, b), vec2(0.0)));
                ivec2 hi = ivec2(min(max(a, b), bounds - 1.0));
                int extent = max(hi.x - lo.x, hi.y - lo.y);
                int level = extent < 1 ? 0 : findMSB(extent) + 1;   // cells wider than the extent
                if (level < u_hiz_levels) {
                    // The level's last texel (GL halves each level, rounding down). Not
                    // textureSize(u_hiz, level): with a level that differs between invocations,
                    // llvmpipe (Mesa 22, LLVM 15) answers with another invocation's size.
                    ivec2 cells = max(size >> level, ivec2(1)) - 1;
                    ivec2 c0 = min(lo >> level, cells);
                    ivec2 c1 = min(hi >> level, cells);
                    float z = min(min(texelFetch(u_hiz, c0, level).r, texelFetch(u_hiz, ivec2(c1.x, c0.y), level).r),
                                  min(texelFetch(u_hiz, ivec2(c0.x, c1.y), level).r, texelFetch(u_hiz, c1, level).r));
                    float nearest = z >= 1.0 ? 1e30 : u_depth_params.y / (z * 2.0 - 1.0 + u_depth_params.x);
                    float d_end = -(q0 + dq * s_end) / (k0 + dk * s_end);
                    if (max(d_prev, d_end) < nearest) {
                        s_prev = s_end;
                        d_prev = d_end;
                        scene_prev = scene_depth(ivec2(b));
                        i += n;
                        k = min(k + 1, 8);
                        skipped = true;
                    }
                }
            }
            if (skipped) {
                continue;
            }
            k = 1;
            wait = 2;
        }
        wait = max(wait - 1, 0);
#endif
        float s = max(g_stride * (float(i) + jitter), 1.0);
        if (s > major) {
            break;
        }
        vec2 p = p0 + dp * s;
        if (any(lessThan(p, vec2(0.0))) || any(greaterThanEqual(p, bounds))) {
            break;
        }
        float d_ray = -(q0 + dq * s) / (k0 + dk * s);
        float d_scene = scene_depth(ivec2(p));
        bool found = max(d_prev, d_ray) > d_scene && min(d_prev, d_ray) < d_scene + u_thickness;
        float moved = abs(d_ray - d_prev);
        bool silhouette = abs(min(d_scene, 1e6) - min(scene_prev, 1e6)) > moved + u_thickness;
        bool close = min(scene_prev - d_prev, d_scene - d_ray) < moved;
        if (!found && s - s_prev > 1.0 && (silhouette || close)) {
            // The step crossed a silhouette (the depth buffer jumped by more than the ray moved), or
            // the ray passed within one step's depth of the surface (it may have grazed a convex
            // edge between the two samples): a stride can step over the crossing, so this segment
            // is marched again pixel by pixel. Beyond McGuire & Mara (who leave the stride's misses
            // to the jitter's noise): it costs only where a hit is near, and keeps the outline of a
            // reflection within a pixel at any stride.
            float f_prev = s_prev;
            float df_prev = d_prev;
            for (int j = 1; j < 64; ++j) {
                float f = s_prev + float(j);
                if (f >= s) {
                    break;
                }
                float df = -(q0 + dq * f) / (k0 + dk * f);
                float sf = scene_depth(ivec2(p0 + dp * f));
                if (max(df_prev, df) > sf && min(df_prev, df) < sf + u_thickness) {
                    found = true;
                    s = f;
                    break;
                }
                f_prev = f;
                df_prev = df;
            }
            if (found) {
                s_prev = f_prev;
            }
        }
        if (found) {
            return finish(s_prev, s, iteration, p0, dp, q0, dq, k0, dk, origin, dir, size, hit, progress);
        }
        s_prev = s;
        d_prev = d_ray;
        scene_prev = d_scene;
        i += 1;
    }
    return false;
}

// Radiance and weight of a ray from view position `origin` along unit view `dir`, reading the
// history at `lod` levels plus the level of a cone of half-angle tangent `cone_tan` at the hit (0:
// none). `normal` is the surface's view normal.
vec4 reflect_ray(vec3 origin, vec3 dir, float jitter, float cone_tan, ivec2 size) {
    ivec2 hit;
    float progress;
    if (!trace(origin, dir, jitter, size, hit, progress)) {
        return vec4(0.0);
    }
    vec3 hit_normal = u_view_rotation * texelFetch(u_normal_metallic, hit, 0).xyz;
    if (dot(hit_normal, dir) > 0.0) {
        return vec4(0.0);                     // the back of a surface: what is there is not on screen
    }
    vec3 hit_view = view_position(hit, size);
    vec2 uv = pixel_center_uv(hit, size) + texelFetch(u_motion, hit, 0).xy;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) {
        return vec4(0.0);                     // not in last frame's image
    }
    float lod = 0.0;
    if (cone_tan > 0.0) {
        // Footprint of the lobe at the hit, in pixels: 2 tan(angle) * distance, projected at the
        // hit's depth (focal length in pixels: u_to_pixel[1][1]).
        float diameter = 2.0 * cone_tan * length(hit_view - origin) * u_to_pixel[1][1] / max(-hit_view.z, 1e-4);
        lod = clamp(log2(max(diameter, 1.0)), 0.0, u_history_lods);
    }
    vec3 radiance = textureLod(u_history, uv, lod).rgb;
    if (any(isnan(radiance)) || any(isinf(radiance))) {
        return vec4(0.0);
    }
    float steps = u_fade_steps > 0.0 ? clamp((1.0 - progress) / u_fade_steps, 0.0, 1.0) : 1.0;
    vec2 here = (vec2(hit) + 0.5) / vec2(size);
    float weight = steps * min(edge_fade(here), edge_fade(uv));
    return vec4(min(radiance, vec3(HALF_MAX)), weight);
}

float facing_fade(vec3 dir, vec3 toward_camera) {
    if (u_fade_facing <= 0.0) {
        return 1.0;
    }
    return clamp(1.0 - dot(dir, toward_camera) / u_fade_facing, 0.0, 1.0);
}

void main() {
    // The output pixel this invocation traces: every one, or with SSR.reuse one of each 2 x 2
    // block of the half-resolution grid (u_store_scale 2, u_store_offset this frame's of the four).
    ivec2 out_pixel = ivec2(gl_GlobalInvocationID.xy) * u_store_scale + u_store_offset;
    ivec2 grid = imageSize(u_reflection);
    if (out_pixel.x >= grid.x || out_pixel.y >= grid.y) {
        return;
    }
    ivec2 size = textureSize(u_depth, 0);
    ivec2 pixel = min(out_pixel * u_scale + u_offset, size - 1);
    vec4 result = vec4(0.0);
    float depth = texelFetch(u_depth, pixel, 0).r;
    float roughness = texelFetch(u_albedo_roughness, pixel, 0).a;
    vec3 P = view_position(pixel, size);
    vec3 N = normalize(u_view_rotation * texelFetch(u_normal_metallic, pixel, 0).xyz);
#if HALF_RES
    imageStore(u_geometry, out_pixel, depth < 1.0 ? vec4(N, -P.z) : vec4(0.0));
#endif
    if (u_has_history && depth < 1.0 && roughness <= u_max_roughness) {
        vec3 V = normalize(-P);
        // Start a hair above the surface so that the depth buffer's rounding does not hit itself.
        vec3 origin = P + N * (1e-3 * -P.z);
        float jitter = u_jitter * ign(vec2(pixel), u_frame);
        float coarse = 1.0 + (u_glossy_stride - 1.0) * clamp(roughness / max(u_max_roughness, 1e-4), 0.0, 1.0);
        g_stride = u_stride * coarse;
        g_steps = max(1, int(ceil(float(MAX_STEPS) / coarse)));
        float rough = roughness_fade(roughness);
        // GGX alpha as the lighting pass computes it (common/brdf.glsl: clamped, squared).
        float pr = clamp(roughness, 0.045, 1.0);
        float a = pr * pr;
#if MODE == MODE_MIP
        vec3 R = reflect(-V, N);
        // Half-angle of a cone holding the GGX lobe: Uludag 2014, "Hi-Z Screen-Space Cone-Traced
        // Reflections" (GPU Pro 5), from the Phong exponent 2 / a^2 - 2 whose lobe matches GGX's:
        // cos(angle) = 0.244^(1 / (exponent + 1)).
        float exponent = 2.0 / (a * a) - 2.0;
        float cos_angle = pow(0.244, 1.0 / (exponent + 1.0));
        float cone_tan = sqrt(max(1.0 - cos_angle * cos_angle, 0.0)) / max(cos_angle, 1e-4);
        vec4 r = reflect_ray(origin, R, jitter, cone_tan, size);
        result = vec4(r.rgb, r.a * facing_fade(R, V) * rough);
#elif MODE == MODE_STOCHASTIC
        // The brute-force reference: RAYS directions from the GGX distribution of visible normals
        // (Heitz 2018; common/sampling.glsl), each weighted by G2 / G1 (the estimator of the
        // BRDF-times-cosine integral for that pdf, its F left to the split sum), averaged.
        mat3 tbn = basis_around(N);
        vec3 v_t = V * tbn;                  // to tangent space (tbn is orthonormal)
        float lambda_v = smith_lambda_ggx(clamp(v_t.z, 1e-4, 1.0), a);
        vec2 rotation = vec2(ign(vec2(pixel), u_frame), ign(vec2(pixel.yx) + 17.0, u_frame));
        float total = 0.0;
        float found = 0.0;
        vec3 radiance = vec3(0.0);
        for (int i = 0; i < RAYS; ++i) {
            vec2 xi = fract(hammersley(uint(i), uint(RAYS)) + rotation);   // Cranley-Patterson rotation
            vec3 h = tbn * sample_ggx_visible_normal(v_t, a, xi);
            vec3 L = reflect(-V, h);
            float NoL = dot(N, L);
            if (NoL <= 0.0) {
                continue;
            }
            float w = (1.0 + lambda_v) / (1.0 + lambda_v + smith_lambda_ggx(NoL, a));
            vec4 r = reflect_ray(origin, L, jitter, 0.0, size);
            float wr = w * r.a * facing_fade(L, V);
            total += w;
            found += wr;
            radiance += wr * r.rgb;
        }
        if (found > 0.0) {
            result = vec4(radiance / found, found / total * rough);
        }
#else
#error "unknown MODE"
#endif
    }
    imageStore(u_reflection, out_pixel, result);
}
