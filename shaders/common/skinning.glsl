// Skinning on the GPU: a vertex moved by up to 4 joints of its Skin (engine/render/meshes.py
// uploads the joint records; engine/scene/skel.py reads them from UsdSkel).
//
// Defines:
//   SKIN_DUAL_QUATERNION  1: dual-quaternion skinning, else linear blend skinning
//   MOTION_VECTORS        1: also the previous frame's joints (skin_previous_position), binding 9
//
// Each joint record (std430, engine/render/meshes.py JOINT_FLOATS = 40 floats):
//   linear  skinning * geomBindTransform: bind-pose mesh space -> posed skeleton space
//   real    the rotation of the skinning transform's rigid part, quaternion (x, y, z, w)
//   dual    its dual part, 0.5 * (translation, 0) * real
//   scale   what the rigid part leaves of the skinning transform (scale, shear) * geomBindTransform
//
// Linear blend: the weighted sum of the joints' matrices, normals through its cofactor (the
// inverse-transpose up to a positive factor, common/transforms.glsl). Dual quaternions: Kavan,
// Collins, Zara and O'Sullivan 2007, "Skinning with Dual Quaternions" (I3D), dual quaternion linear
// blending: the joints' unit dual quaternions are summed with their weights, each first flipped onto
// the hemisphere of the heaviest joint's (influences come heaviest first), normalised, and applied
// as a rotation and a translation; the scale part is blended linearly before it, as UsdSkel's
// dual-quaternion skinning does (pxr/usd/usdSkel/utils.cpp, _SkinPointsDQS), so that a rigid
// skeleton's points match UsdSkel's to float precision.

#include "common/transforms.glsl"

struct SkinJoint {
    mat4 linear;
    vec4 real;
    vec4 dual;
    mat4 scale;
};

layout(std430, binding = 8) readonly buffer SkinJoints { SkinJoint skin_joints[]; };

in ivec4 in_joints;    // indices into skin_joints, heaviest first
in vec4 in_weights;    // summing to 1

// Rotate v by unit quaternion q (x, y, z, w).
vec3 quat_rotate(vec4 q, vec3 v) {
    return v + 2.0 * cross(q.xyz, cross(q.xyz, v) + q.w * v);
}

// Skin a position, normal and tangent direction from bind-pose mesh space into skeleton space by
// the records `joints` of the vertex's four influences (heaviest first, weights in_weights).
void skin_by(SkinJoint joints[4], inout vec3 position, inout vec3 normal, inout vec3 tangent) {
#if SKIN_DUAL_QUATERNION
    mat4 scale = mat4(0.0);
    vec4 real = vec4(0.0);
    vec4 dual = vec4(0.0);
    vec4 pivot = joints[0].real;
    for (int k = 0; k < 4; ++k) {
        float w = in_weights[k];
        SkinJoint joint = joints[k];
        scale += w * joint.scale;
        float s = dot(joint.real, pivot) < 0.0 ? -w : w;
        real += s * joint.real;
        dual += s * joint.dual;
    }
    float len = length(real);
    real /= len;
    dual /= len;
    vec3 p = (scale * vec4(position, 1.0)).xyz;
    vec3 t = 2.0 * (real.w * dual.xyz - dual.w * real.xyz + cross(real.xyz, dual.xyz));
    position = quat_rotate(real, p) + t;
    normal = quat_rotate(real, cofactor(mat3(scale)) * normal);
    tangent = quat_rotate(real, mat3(scale) * tangent);
#else
    mat4 m = in_weights.x * joints[0].linear
           + in_weights.y * joints[1].linear
           + in_weights.z * joints[2].linear
           + in_weights.w * joints[3].linear;
    position = (m * vec4(position, 1.0)).xyz;
    normal = cofactor(mat3(m)) * normal;
    tangent = mat3(m) * tangent;
#endif
}

// Skin a position, normal and tangent direction from bind-pose mesh space into skeleton space.
void skin_vertex(inout vec3 position, inout vec3 normal, inout vec3 tangent) {
    SkinJoint joints[4] = SkinJoint[4](skin_joints[in_joints.x], skin_joints[in_joints.y],
                                       skin_joints[in_joints.z], skin_joints[in_joints.w]);
    skin_by(joints, position, normal, tangent);
}

#if defined(MOTION_VECTORS) && MOTION_VECTORS
// The previous frame's joint records (engine/render/meshes.py SKIN_PREVIOUS_BINDING; the current
// ones when the pose did not change), for the G-buffer's motion vectors.
layout(std430, binding = 9) readonly buffer SkinJointsPrevious { SkinJoint skin_joints_previous[]; };

// The position `position` had in the previous frame's pose (skeleton space).
vec3 skin_previous_position(vec3 position) {
    SkinJoint joints[4] = SkinJoint[4](skin_joints_previous[in_joints.x], skin_joints_previous[in_joints.y],
                                       skin_joints_previous[in_joints.z], skin_joints_previous[in_joints.w]);
    vec3 normal = vec3(0.0, 0.0, 1.0);
    vec3 tangent = vec3(1.0, 0.0, 0.0);
    skin_by(joints, position, normal, tangent);
    return position;
}
#endif
