#version 430 core
// The resolved frame back into the lit HDR target (compute; engine/render/taa.py): the resolve
// cannot write the target it reads a neighbourhood of, so it writes its history texture and this
// copies it over.
//
// Defines: LOCAL_SIZE  work-group edge in pixels

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_source;      // the resolve (RGBA16F)
layout(rgba16f, binding = 0) writeonly uniform image2D u_hdr;

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_hdr);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    imageStore(u_hdr, pixel, texelFetch(u_source, pixel, 0));
}
