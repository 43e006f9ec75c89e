#version 430 core
// SSR debug views (compute), run after the history is kept: the HDR target is overwritten with the
// SSR buffer, so that the history stays the lit frame.
//   VIEW_SSR             the reflected radiance times its confidence (then exposed and tonemapped)
//   VIEW_SSR_CONFIDENCE  the confidence in [0, 1], grey (shown as stored)
//
// Defines: LOCAL_SIZE, VIEW (VIEW_SSR or VIEW_SSR_CONFIDENCE), HAS_SSR (0: the camera has no SSR: 0)

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

#if HAS_SSR
uniform sampler2D u_reflection;          // ssr.reflection: rgb radiance, a confidence
#endif
layout(rgba16f, binding = 0) writeonly uniform image2D u_hdr;

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_hdr);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    vec4 r = vec4(0.0);
#if HAS_SSR
    r = texelFetch(u_reflection, pixel, 0);
#endif
#if VIEW == VIEW_SSR
    vec3 color = r.rgb * r.a;
#else
    vec3 color = vec3(r.a);
#endif
    imageStore(u_hdr, pixel, vec4(color, 1.0));
}
