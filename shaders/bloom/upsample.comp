#version 430 core
// Bloom, upsampling (compute): level u_level of the chain becomes
// mix(itself, tent(level u_level + 1), u_radius) -- each step a convex blend, so the chain's result
// is a weighted mean of the levels' blurs (weights summing to 1: light is moved, not added; the
// "energy-conserving" blend, as Bevy's bloom does it), wider as u_radius grows. The tent's taps are
// one texel of the destination apart (shaders/bloom/tent.glsl).

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

#include "bloom/tent.glsl"

uniform sampler2D u_chain;    // the chain, bilinear within a level
uniform int u_level;          // the level written (read from level u_level + 1)
uniform float u_radius;
layout(rgba16f, binding = 0) uniform image2D u_out;  // level u_level of u_chain

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_out);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    vec2 uv = (vec2(pixel) + 0.5) / vec2(size);
    vec3 coarse = tent(u_chain, uv, 1.0 / vec2(size), float(u_level + 1));
    vec3 here = imageLoad(u_out, pixel).rgb;
    imageStore(u_out, pixel, vec4(mix(here, coarse, u_radius), 1.0));
}
