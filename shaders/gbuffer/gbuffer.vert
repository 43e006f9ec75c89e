#version 430 core
// G-buffer pass, vertex stage: object space -> world space -> clip space.
//
// Defines (from engine/render/gbuffer.py, per mesh):
//   HAS_UV        1 when the mesh has texture coordinates (in_uv)
//   HAS_TANGENT   1 when the mesh has tangents (in_tangent, w = handedness)
//   INSTANCED     1 for an instanced draw: in_instance is the instance -> entity matrix
//   VERTEX_COLOR  1 when the material reads the mesh's per-vertex colours (in_color: rgb, opacity)
//   SKINNED       1 for a skinned mesh (in_joints, in_weights; common/skinning.glsl): the vertex is
//                 posed into skeleton space first, u_model then places the skeleton; with
//                 SKIN_DUAL_QUATERNION 1 by dual quaternions, else by linear blend. Left undefined
//                 (0) for every other mesh, whose program is then the same as before skinning existed.
//   MOTION_VECTORS  1 (the G-buffer pass): v_clip and v_previous_clip, this and the previous frame's
//                 unjittered clip positions of the vertex, from u_previous_view_projection,
//                 u_previous_model, in_previous_instance and the previous skinned pose. 0 (the
//                 transparent pass, which shares this stage): none of them.

#include "common/transforms.glsl"
#ifndef MOTION_VECTORS
#define MOTION_VECTORS 0
#endif
#ifndef SKINNED
#define SKINNED 0
#endif
#if SKINNED
#include "common/skinning.glsl"
#endif

in vec3 in_position;   // object space, metres
in vec3 in_normal;     // object space, unit
#if HAS_UV
in vec2 in_uv;         // v up, (0, 0) at the bottom left of the texture
#endif
#if HAS_TANGENT
in vec4 in_tangent;    // object space, xyz along +u, w = +-1 (bitangent = w * cross(normal, tangent))
#endif
#if INSTANCED
in mat4 in_instance;   // instance -> entity, one per instance
#endif
#if VERTEX_COLOR
in vec4 in_color;      // linear RGB, opacity
#endif
#if INSTANCED && MOTION_VECTORS
in mat4 in_previous_instance;   // in_instance as the previous frame drew it
#endif

uniform mat4 u_model;              // object (instanced: entity) -> world
uniform mat3 u_normal_matrix;      // inverse-transpose of u_model's upper 3x3 (non-uniform scale)
uniform float u_handedness;        // sign of det(u_model's 3x3): a mirroring matrix flips tangent frames
uniform mat4 u_view_projection;    // world -> clip (unjittered)
uniform vec2 u_jitter;             // this frame's sub-pixel jitter as a clip-space offset per unit w
                                   // (engine/render/frame.py jitter_matrix: column 3 of x and y)
#if MOTION_VECTORS
uniform mat4 u_previous_view_projection;   // the previous frame's world -> clip (unjittered)
uniform mat4 u_previous_model;             // u_model as the previous frame drew it
out vec4 v_clip;
out vec4 v_previous_clip;
#endif

out vec3 v_world_position;
out vec3 v_world_normal;
out vec2 v_uv;
out vec4 v_world_tangent;
out vec4 v_color;

void main() {
#if INSTANCED
    mat4 model = u_model * in_instance;
    mat3 linear = mat3(model);
    mat3 normal_matrix = cofactor(linear);   // proportional to the inverse-transpose; normalised later
    float handedness = sign(determinant(linear));
#else
    mat4 model = u_model;
    mat3 linear = mat3(model);
    mat3 normal_matrix = u_normal_matrix;
    float handedness = u_handedness;
#endif
#if SKINNED
    vec3 position = in_position;
    vec3 normal = in_normal;
#if HAS_TANGENT
    vec3 tangent = in_tangent.xyz;
#else
    vec3 tangent = vec3(0.0);
#endif
    skin_vertex(position, normal, tangent);
    vec4 world = model * vec4(position, 1.0);
    v_world_position = world.xyz;
    v_world_normal = normal_matrix * normal;
#else
    vec4 world = model * vec4(in_position, 1.0);
    v_world_position = world.xyz;
    v_world_normal = normal_matrix * in_normal;
#endif
#if HAS_UV
    v_uv = in_uv;
#else
    v_uv = vec2(0.0);
#endif
#if HAS_TANGENT && SKINNED
    v_world_tangent = vec4(linear * tangent, in_tangent.w * handedness);
#elif HAS_TANGENT
    v_world_tangent = vec4(linear * in_tangent.xyz, in_tangent.w * handedness);
#else
    v_world_tangent = vec4(0.0);
#endif
#if VERTEX_COLOR
    v_color = in_color;
#else
    v_color = vec4(1.0);
#endif
    vec4 clip = u_view_projection * world;
#if MOTION_VECTORS
#if INSTANCED
    mat4 previous_model = u_previous_model * in_previous_instance;
#else
    mat4 previous_model = u_previous_model;
#endif
#if SKINNED
    vec4 previous_world = previous_model * vec4(skin_previous_position(in_position), 1.0);
#else
    vec4 previous_world = previous_model * vec4(in_position, 1.0);
#endif
    v_clip = clip;
    v_previous_clip = u_previous_view_projection * previous_world;
#endif
    gl_Position = vec4(clip.xy + u_jitter * clip.w, clip.zw);
}
