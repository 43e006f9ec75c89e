// Shared by the SSAO shaders (engine/render/ssao.py): the prepared geometry buffer, view-space
// reconstruction and the per-pixel noise.
//
// Defines: SCALE   full-resolution pixels per AO pixel along each axis (1, or 2 at half resolution)
//
// Conventions: view space is OpenGL's (x right, y up, the camera looks down -z), metres. "Depth" d
// is the positive view distance along the axis, d = -z. The geometry buffer holds, per AO pixel,
// the view-space unit normal (xyz) and d (w); w = 0 where nothing was drawn (sky / far plane).

#include "common/math.glsl"

uniform vec2 u_full_size;     // output size, full-resolution pixels
uniform vec2 u_proj_scale;    // (P[0][0], P[1][1]) of the (symmetric) perspective projection

// Texture coordinate (0..1 over the output, origin bottom left) of the full-resolution pixel that AO
// pixel `q` stands for: at half resolution, the bottom-left one of its 2 x 2 block.
vec2 texel_uv(ivec2 q) {
    return (vec2(q * SCALE) + 0.5) / u_full_size;
}

// View-space position of the point at texture coordinate `uv` and view distance `d`.
vec3 view_position(vec2 uv, float d) {
    vec2 ndc = uv * 2.0 - 1.0;
    return vec3(ndc * d / u_proj_scale, -d);
}

// Texture coordinate where view-space point `p` (p.z < 0) projects.
vec2 project_uv(vec3 p) {
    return (p.xy * u_proj_scale / -p.z) * 0.5 + 0.5;
}

// Interleaved gradient noise in [0, 1) at pixel `p`, offset each frame: Jimenez 2014, "Next
// Generation Post Processing in Call of Duty: Advanced Warfare" (SIGGRAPH course), whose constants
// these are; the per-frame shift of 5.588238 pixels (frame mod 64) is from the same talk.
float interleaved_gradient_noise(vec2 p, int frame) {
    p += 5.588238 * float(frame & 63);
    return fract(52.9829189 * fract(dot(p, vec2(0.06711056, 0.00583715))));
}

// 1 / golden ratio: the additive recurrence fract(x + i / phi) spreads any start evenly (the
// one-dimensional golden-ratio sequence; also XeGTAO's step jitter).
#define INV_GOLDEN 0.6180339887498949
// Golden angle pi (3 - sqrt 5) in radians: successive points of a Fibonacci spiral (Vogel 1979).
#define GOLDEN_ANGLE 2.399963229728653
