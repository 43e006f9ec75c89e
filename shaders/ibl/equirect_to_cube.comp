#version 430 core
// IBL, step 1 (compute): a lat-long (equirectangular) environment image -> level 0 of a cube map.
//
// Defines (from engine/render/ibl.py):
//   LOCAL_SIZE   work-group edge in texels; z runs over the six faces

#include "common/cubemap.glsl"

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE, local_size_z = 1) in;

uniform sampler2D u_latlong;                               // linear radiance, mipmapped, repeat in s
layout(rgba16f, binding = 0) writeonly uniform imageCube u_cube;
uniform float u_lod;   // mip of u_latlong whose texels are about as large as the cube's (no aliasing)

void main() {
    ivec3 id = ivec3(gl_GlobalInvocationID);
    int size = imageSize(u_cube).x;
    if (id.x >= size || id.y >= size) {
        return;
    }
    vec3 d = normalize(cube_direction(id.z, (vec2(id.xy) + 0.5) / float(size)));
    vec3 radiance = textureLod(u_latlong, latlong_uv(d), u_lod).rgb;
    imageStore(u_cube, id, vec4(min(max(radiance, vec3(0.0)), vec3(HALF_MAX)), 1.0));
}
