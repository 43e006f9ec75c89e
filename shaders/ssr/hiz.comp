#version 430 core
// Min-depth pyramid for the SSR's hierarchical-Z tracer (compute; engine/render/ssr.py, SSR.tracer).
// Level 0 is the depth buffer; each texel of level L is the minimum (the nearest surface) of the
// texels 2x .. 2x + 2 by 2y .. 2y + 2 of level L - 1 (clamped): the third row and column take the
// odd edge of a level GL halves by rounding down, so every texel of L is conservative for the
// pixels p with p >> L equal to it (clamped to the level's size). After Uludag 2014, "Hi-Z
// Screen-Space Cone-Traced Reflections" (GPU Pro 5).
//
// Defines: LOCAL_SIZE  work-group edge in pixels
//          FROM_DEPTH  1: build level 0 from u_depth; 0: level L from u_source (level L - 1)

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

#if FROM_DEPTH
uniform sampler2D u_depth;               // depth buffer, 0..1
#else
layout(r32f, binding = 1) readonly uniform image2D u_source;
#endif
layout(r32f, binding = 0) writeonly uniform image2D u_level;

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_level);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
#if FROM_DEPTH
    float z = texelFetch(u_depth, pixel, 0).r;
#else
    ivec2 last = imageSize(u_source) - 1;
    float z = 1.0;
    for (int y = 0; y <= 2; ++y) {
        for (int x = 0; x <= 2; ++x) {
            z = min(z, imageLoad(u_source, min(pixel * 2 + ivec2(x, y), last)).r);
        }
    }
#endif
    imageStore(u_level, pixel, vec4(z));
}
