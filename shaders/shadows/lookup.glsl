// Reading the cascaded shadow maps of engine/render/shadows.py (included by the lighting pass).
//
// Defines (from engine/render/shadows.py, through the lighting pass):
//   SHADOW_CASCADES   number of cascades (> 0 when this file is used)
//   SHADOW_TILES      tiles per side of the atlas (1 or 2)
//   FILTER_SIZE       1, 3, 5 or 7: edge of the filter in texels (Shadows.filter_size)

uniform sampler2DShadow u_shadow_atlas;               // depth, compared with GL_LEQUAL, bilinear
uniform mat4 u_shadow_matrix[SHADOW_CASCADES];        // world -> cascade tile [0, 1]^3 (depth 0 at the light)
uniform float u_shadow_split[SHADOW_CASCADES];        // view depth (m) where each cascade ends
uniform float u_shadow_texel[SHADOW_CASCADES];        // metres per texel of each cascade
uniform float u_shadow_texels;                        // texels per tile edge (Shadows.resolution)
uniform float u_shadow_depth_bias;                    // texels (Shadows.depth_bias)
uniform float u_shadow_normal_bias;                   // texels beyond the filter's reach (Shadows.normal_bias)
uniform vec2 u_shadow_fade;                           // view depth (m) where shadows start fading, and end

// The cascade of a point at view depth d: the first whose slice reaches past d (each tile is fitted
// to its slice's bounding sphere plus the filter's reach, so the point and its filter taps are
// inside the tile), or -1 beyond the last.
int shadow_cascade(float view_depth) {
    for (int i = 0; i < SHADOW_CASCADES; ++i) {
        if (view_depth <= u_shadow_split[i]) {
            return i;
        }
    }
    return -1;
}

float shadow_compare(vec2 uv, float depth) {
    return texture(u_shadow_atlas, vec3(uv, depth));
}

// Percentage-closer filtering (Reeves, Salesin & Cook 1987, "Rendering Antialiased Shadows with
// Depth Maps") over a FILTER_SIZE x FILTER_SIZE texel tent-like kernel, from 1, 4, 9 or 16 hardware
// bilinear comparisons whose positions and weights fold the kernel's weights into the bilinear
// ones: I. Castano 2013, "Shadow Mapping Summary - Part 1" (The Witness's "optimized PCF"),
// FilterSize 3, 5, 7; the weights sum to 16, 144 and 2704. `uv`, `texel`: atlas coordinate and
// texel size.
float shadow_pcf(vec2 uv_atlas, float depth, float texel) {
#if FILTER_SIZE == 1
    return shadow_compare(uv_atlas, depth);
#else
    vec2 uv = uv_atlas / texel;   // in texels
    vec2 base = floor(uv + 0.5);
    float s = uv.x + 0.5 - base.x;
    float t = uv.y + 0.5 - base.y;
    base = (base - 0.5) * texel;
    float sum = 0.0;
#if FILTER_SIZE == 3
    vec2 uw = vec2(3.0 - 2.0 * s, 1.0 + 2.0 * s);
    vec2 u = vec2((2.0 - s) / uw.x - 1.0, s / uw.y + 1.0);
    vec2 vw = vec2(3.0 - 2.0 * t, 1.0 + 2.0 * t);
    vec2 v = vec2((2.0 - t) / vw.x - 1.0, t / vw.y + 1.0);
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            sum += uw[i] * vw[j] * shadow_compare(base + vec2(u[i], v[j]) * texel, depth);
        }
    }
    return sum / 16.0;
#elif FILTER_SIZE == 5
    vec3 uw = vec3(4.0 - 3.0 * s, 7.0, 1.0 + 3.0 * s);
    vec3 u = vec3((3.0 - 2.0 * s) / uw.x - 2.0, (3.0 + s) / uw.y, s / uw.z + 2.0);
    vec3 vw = vec3(4.0 - 3.0 * t, 7.0, 1.0 + 3.0 * t);
    vec3 v = vec3((3.0 - 2.0 * t) / vw.x - 2.0, (3.0 + t) / vw.y, t / vw.z + 2.0);
    for (int j = 0; j < 3; ++j) {
        for (int i = 0; i < 3; ++i) {
            sum += uw[i] * vw[j] * shadow_compare(base + vec2(u[i], v[j]) * texel, depth);
        }
    }
    return sum / 144.0;
#elif FILTER_SIZE == 7
    vec4 uw = vec4(5.0 * s - 6.0, 11.0 * s - 28.0, -(11.0 * s + 17.0), -(5.0 * s + 1.0));
    vec4 u = vec4((4.0 * s - 5.0) / uw.x - 3.0, (4.0 * s - 16.0) / uw.y - 1.0, -(7.0 * s + 5.0) / uw.z + 1.0, -s / uw.w + 3.0);
    vec4 vw = vec4(5.0 * t - 6.0, 11.0 * t - 28.0, -(11.0 * t + 17.0), -(5.0 * t + 1.0));
    vec4 v = vec4((4.0 * t - 5.0) / vw.x - 3.0, (4.0 * t - 16.0) / vw.y - 1.0, -(7.0 * t + 5.0) / vw.z + 1.0, -t / vw.w + 3.0);
    for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 4; ++i) {
            sum += uw[i] * vw[j] * shadow_compare(base + vec2(u[i], v[j]) * texel, depth);
        }
    }
    return sum / 2704.0;
#else
#error "FILTER_SIZE must be 1, 3, 5 or 7"
#endif
#endif
}

// Visibility (1 = lit) of the shadowed light at world point p with geometric normal n, light
// direction L (toward the light), at view depth `view_depth` metres; `cascade` receives the
// cascade used (-1 beyond all).
//
// Biases (Holbert 2011, "Saying Goodbye to Shadow Acne", normal offset): the receiver is moved
// along n by d = texel * (normal_bias + (FILTER_SIZE + 1) / 2) * sin(theta), theta the angle between
// n and L. Moved d off a flat receiver, the point is d / cos(theta) nearer the light than the
// receiver's own depth under it, while the receiver's depth changes by x tan(theta) over a lateral
// distance x: the filter's farthest comparison, (FILTER_SIZE + 1) / 2 texels away with its bilinear
// footprint, then still compares above the receiver, at any angle. Then a constant depth_bias
// texels toward the light. Both are in texels of the point's cascade, so one setting suits all.
float shadow_visibility(vec3 p, vec3 n, vec3 L, float view_depth, out int cascade) {
    cascade = shadow_cascade(view_depth);
    if (cascade < 0 || view_depth >= u_shadow_fade.y) {
        return 1.0;
    }
    float texel = u_shadow_texel[cascade];
    float NoL = clamp(dot(n, L), -1.0, 1.0);
    float sin_theta = sqrt(max(1.0 - NoL * NoL, 0.0));
    float reach = u_shadow_normal_bias + 0.5 * float(FILTER_SIZE + 1);
    vec3 offset = n * (texel * reach * sin_theta) + L * (texel * u_shadow_depth_bias);
    vec3 coord = (u_shadow_matrix[cascade] * vec4(p + offset, 1.0)).xyz;
    vec2 tile = vec2(cascade % SHADOW_TILES, cascade / SHADOW_TILES);
    float atlas_texel = 1.0 / (u_shadow_texels * float(SHADOW_TILES));
    float visibility = shadow_pcf((clamp(coord.xy, 0.0, 1.0) + tile) / float(SHADOW_TILES), coord.z, atlas_texel);
    float fade = clamp((view_depth - u_shadow_fade.x) / max(u_shadow_fade.y - u_shadow_fade.x, 1e-6), 0.0, 1.0);
    return mix(visibility, 1.0, fade);
}
