#version 430 core
// IBL (compute): one mip level of the environment cube from the level above, weighting each of the
// four texels it covers by its solid angle.
//
// glGenerateMipmap averages texels with equal weights, but a cube-map texel at a face's centre
// spans about five times the solid angle of one in its corner (common/cubemap.glsl
// cube_texel_solid_angle), so a plain box filter dims whatever lies near face centres: a sun there
// lost a quarter of its energy by the time filtered importance sampling read it from a coarse
// level. Weighting by solid angle keeps every level's integral over the sphere that of level 0.
//
// Defines (from engine/render/ibl.py):
//   LOCAL_SIZE   work-group edge in texels; z runs over the six faces

#include "common/cubemap.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE, local_size_z = 1) in;

layout(rgba16f, binding = 0) readonly uniform imageCube u_src;    // level k
layout(rgba16f, binding = 1) writeonly uniform imageCube u_dst;   // level k + 1

void main() {
    ivec3 id = ivec3(gl_GlobalInvocationID);
    int size = imageSize(u_dst).x;
    if (id.x >= size || id.y >= size) {
        return;
    }
    float src_size = float(imageSize(u_src).x);
    vec3 sum = vec3(0.0);
    float weight = 0.0;
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            ivec2 child = 2 * id.xy + ivec2(i, j);
            float omega = cube_texel_solid_angle((vec2(child) + 0.5) / src_size, src_size);
            sum += imageLoad(u_src, ivec3(child, id.z)).rgb * omega;
            weight += omega;
        }
    }
    imageStore(u_dst, id, vec4(sum / weight, 1.0));
}
