#version 430 core
// Shadow pass, vertex stage: object space -> the light's clip space of one map (depth only).
//
// Defines (from engine/render/shadows.py draw_depth):
//   INSTANCED   1 for an instanced draw: in_instance is the instance -> entity matrix
//   ALPHA_TEST  1 for a cut-out material: the fragment stage reads its opacity at in_uv
//   HAS_UV      1 when the mesh has texture coordinates (with ALPHA_TEST)
//   SKINNED     1 for a skinned mesh (common/skinning.glsl; SKIN_DUAL_QUATERNION picks the method):
//               posed into skeleton space before u_model. Undefined (0) for every other mesh.

#ifndef SKINNED
#define SKINNED 0
#endif
#if SKINNED
#include "common/skinning.glsl"
#endif

in vec3 in_position;   // object space, metres
#if ALPHA_TEST && HAS_UV
in vec2 in_uv;
#endif
#if INSTANCED
in mat4 in_instance;   // instance -> entity
#endif

uniform mat4 u_model;              // object (instanced: entity) -> world
uniform mat4 u_light_projection;   // world -> the map's clip space

#if ALPHA_TEST
out vec2 v_uv;
#endif

void main() {
#if SKINNED
    vec3 position = in_position;
    vec3 normal = vec3(0.0, 0.0, 1.0);
    vec3 tangent = vec3(1.0, 0.0, 0.0);
    skin_vertex(position, normal, tangent);
    vec4 world = u_model * vec4(position, 1.0);
#elif INSTANCED
    vec4 world = u_model * (in_instance * vec4(in_position, 1.0));
#else
    vec4 world = u_model * vec4(in_position, 1.0);
#endif
#if ALPHA_TEST
#if HAS_UV
    v_uv = in_uv;
#else
    v_uv = vec2(0.0);
#endif
#endif
    gl_Position = u_light_projection * world;
}
