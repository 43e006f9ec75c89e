#version 430 core
// Shadow pass, vertex stage: object space -> the light's clip space of one cascade (depth only).
//
// Defines (from engine/render/shadows.py):
//   INSTANCED   1 for an instanced draw: in_instance is the instance -> entity matrix

in vec3 in_position;   // object space, metres
#if INSTANCED
in mat4 in_instance;   // instance -> entity
#endif

uniform mat4 u_model;              // object (instanced: entity) -> world
uniform mat4 u_light_projection;   // world -> the cascade's clip space (orthographic)

void main() {
#if INSTANCED
    vec4 world = u_model * (in_instance * vec4(in_position, 1.0));
#else
    vec4 world = u_model * vec4(in_position, 1.0);
#endif
    gl_Position = u_light_projection * world;
}
