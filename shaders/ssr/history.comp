#version 430 core
// History copy (compute): the lit HDR frame -> level 0 of the SSR history (engine/render/history.py).
// A texel that is not finite (NaN or Inf from any pass) is stored as 0, so that it neither reaches
// the next frame's reflections nor spreads through the mip chain GL builds after this pass.
//
// Defines: LOCAL_SIZE  work-group edge in pixels

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_hdr;                                   // lighting.hdr, linear radiance
layout(rgba16f, binding = 0) writeonly uniform image2D u_history;

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_history);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    vec3 c = texelFetch(u_hdr, pixel, 0).rgb;
    bool finite = !any(isnan(c)) && !any(isinf(c));
    imageStore(u_history, pixel, vec4(finite ? c : vec3(0.0), 1.0));
}
