#version 430 core
// G-buffer pass, vertex stage: object space -> world space -> clip space.

in vec3 in_position;   // object space, metres
in vec3 in_normal;     // object space, unit

uniform mat4 u_model;              // object -> world
uniform mat3 u_normal_matrix;      // inverse-transpose of u_model's upper 3x3 (non-uniform scale)
uniform mat4 u_view_projection;    // world -> clip

out vec3 v_world_position;
out vec3 v_world_normal;

void main() {
    vec4 world = u_model * vec4(in_position, 1.0);
    v_world_position = world.xyz;
    v_world_normal = u_normal_matrix * in_normal;
    gl_Position = u_view_projection * world;
}
