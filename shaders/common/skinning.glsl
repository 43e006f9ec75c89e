// Skinning on the GPU: a vertex moved by up to 4 joints of its Skin (engine/render/meshes.py
// uploads the joint records; engine/scene/skel.py reads them from UsdSkel).
//
// Defines:
//   SKIN_DUAL_QUATERNION  1: dual-quaternion skinning, else linear blend skinning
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

// Skin a position, normal and tangent direction from bind-pose mesh space into skeleton space.
void skin_vertex(inout vec3 position, inout vec3 normal, inout vec3 tangent) {
#if SKIN_DUAL_QUATERNION
    mat4 scale = mat4(0.0);
    vec4 real = vec4(0.0);
    vec4 dual = vec4(0.0);
    vec4 pivot = skin_joints[in_joints.x].real;
    for (int k = 0; k < 4; ++k) {
        float w = in_weights[k];
        SkinJoint joint = skin_joints[in_joints[k]];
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
    mat4 m = in_weights.x * skin_joints[in_joints.x].linear
           + in_weights.y * skin_joints[in_joints.y].linear
           + in_weights.z * skin_joints[in_joints.z].linear
           + in_weights.w * skin_joints[in_joints.w].linear;
    position = (m * vec4(position, 1.0)).xyz;
    normal = cofactor(mat3(m)) * normal;
    tangent = mat3(m) * tangent;
#endif
}
