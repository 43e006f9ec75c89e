#version 430 core
// Inspector, picking and selection mask, vertex stage: object space -> clip space, one instance per
// entity (engine/inspector/picking.py draws every entity that shares a mesh as one instanced draw).

in vec3 in_position;   // object space
in mat4 in_instance;   // object -> world of this instance's entity

uniform mat4 u_view_projection;  // world -> clip
uniform uint u_first_id;         // the id of instance 0; instance i is u_first_id + i

flat out uint v_id;

void main() {
    v_id = u_first_id + uint(gl_InstanceID);
    gl_Position = u_view_projection * in_instance * vec4(in_position, 1.0);
}
