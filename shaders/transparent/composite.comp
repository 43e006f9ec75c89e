#version 430 core
// Weighted blended order-independent transparency, composite (compute): McGuire & Bavoil 2013,
// "Weighted Blended Order-Independent Transparency", JCGT 2(2). The accumulation target holds the
// sum of weighted premultiplied colours (rgb) and weighted coverages (a); the revealage target the
// sum of log(1 - alpha) (engine/render/transparent.py). Over the lit frame:
//   frame = average colour * (1 - revealed) + frame * revealed, revealed = exp(sum of log(1 - alpha))
//
// Defines: LOCAL_SIZE.

#include "common/math.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_accum;
uniform sampler2D u_reveal;
layout(rgba16f, binding = 0) uniform image2D u_hdr;

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_hdr);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    vec4 accum = texelFetch(u_accum, pixel, 0);
    float revealed = exp(texelFetch(u_reveal, pixel, 0).r);
    if (revealed >= 1.0) {
        return;   // nothing transparent here
    }
    vec3 average = accum.rgb / max(accum.a, 1e-5);
    vec4 behind = imageLoad(u_hdr, pixel);
    imageStore(u_hdr, pixel, vec4(min(average * (1.0 - revealed) + behind.rgb * revealed, vec3(HALF_MAX)), behind.a));
}
