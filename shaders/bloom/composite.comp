#version 430 core
// Bloom, the mix into the frame (compute, full size). The chain's last upsampling step, to its
// first level, is done here rather than at half size: bloom = mix(level 0, level 1, u_radius), each
// read with one bilinear tap (levels 0 and 1 are already smooth: 13-tap blurs, level 1 blended with
// the coarser ones by upsample.comp). On llvmpipe the tent at half size and the 9-tap mix at full
// size cost more than the rest of the chain together; this costs one full-size pass. The bloom is
// mixed into the lit HDR frame in linear radiance: hdr = mix(hdr, bloom, u_intensity), which keeps
// the frame's light (what blooms is taken from where it was); with a threshold (only part of the
// light is in the chain) it is added instead, hdr + bloom * u_intensity.
//
// Defines: ADDITIVE (a threshold is set), VIEW (the ``bloom`` debug view: the chain's result
// alone, written over the frame), COARSER (the chain has a level 1).

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_chain;
uniform float u_intensity;
uniform float u_radius;
layout(rgba16f, binding = 0) uniform image2D u_hdr;

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_hdr);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    vec2 uv = (vec2(pixel) + 0.5) / vec2(size);
    vec3 bloom = textureLod(u_chain, uv, 0.0).rgb;
#if COARSER
    bloom = mix(bloom, textureLod(u_chain, uv, 1.0).rgb, u_radius);
#endif
    vec4 stored = imageLoad(u_hdr, pixel);
#if VIEW
    vec3 result = bloom;
#else
    vec3 hdr = stored.rgb;
#if ADDITIVE
    vec3 result = hdr + bloom * u_intensity;
#else
    vec3 result = mix(hdr, bloom, u_intensity);
#endif
#endif
    imageStore(u_hdr, pixel, vec4(result, stored.a));
}
