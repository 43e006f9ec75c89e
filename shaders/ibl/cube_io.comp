#version 430 core
// IBL cache (compute): copies one level of a cube map to or from a buffer (moderngl reads and writes
// only level 0 of cube maps, and the prefiltered map's levels are what the disk cache keeps).
//
// Texel (x, y) of face f of a level of edge `size` is entry u_offset + (f * size + y) * size + x,
// its RGBA as four half floats packed in two uints (packHalf2x16; bit-exact for RGBA16F).
//
// Defines (from engine/render/ibl.py):
//   LOCAL_SIZE   work-group edge in texels; z runs over the six faces
//   TO_BUFFER    1: image -> buffer; 0: buffer -> image

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE, local_size_z = 1) in;

#if TO_BUFFER
layout(rgba16f, binding = 0) readonly uniform imageCube u_cube;
#else
layout(rgba16f, binding = 0) writeonly uniform imageCube u_cube;
#endif
layout(std430, binding = 0) buffer Texels {
    uvec2 texels[];
};
uniform int u_offset;

void main() {
    ivec3 id = ivec3(gl_GlobalInvocationID);
    int size = imageSize(u_cube).x;
    if (id.x >= size || id.y >= size) {
        return;
    }
    int index = u_offset + (id.z * size + id.y) * size + id.x;
#if TO_BUFFER
    vec4 v = imageLoad(u_cube, id);
    texels[index] = uvec2(packHalf2x16(v.rg), packHalf2x16(v.ba));
#else
    uvec2 p = texels[index];
    imageStore(u_cube, id, vec4(unpackHalf2x16(p.x), unpackHalf2x16(p.y)));
#endif
}
