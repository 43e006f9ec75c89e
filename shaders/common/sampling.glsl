// Quasi-random sampling of the GGX lobe, shared by the IBL precomputations.

#include "math.glsl"

// Point i of the n-point Hammersley set in [0, 1)^2: (i / n, radical inverse of i in base 2).
// Hammersley 1960, "Monte Carlo Methods for Solving Multivariable Problems"; the bit-reversal form
// of the base-2 radical inverse (van der Corput) as in Karis 2013 and Holger Dammertz's notes.
vec2 hammersley(uint i, uint n) {
    return vec2(float(i) / float(n), float(bitfieldReverse(i)) * 2.3283064365386963e-10);   // / 2^32
}

// Half vector of the GGX distribution (alpha `a`) sampled from `xi`, in tangent space (+Z = normal):
// pdf(h) = D(h) (n.h). Karis 2013, "Real Shading in Unreal Engine 4", ImportanceSampleGGX, from
// Walter et al. 2007, eq. 35-36: cos(theta)^2 = (1 - xi) / (1 + (a^2 - 1) xi).
vec3 importance_sample_ggx(vec2 xi, float a) {
    float phi = 2.0 * PI * xi.x;
    float cos_theta = sqrt((1.0 - xi.y) / (1.0 + (a * a - 1.0) * xi.y));
    float sin_theta = sqrt(max(1.0 - cos_theta * cos_theta, 0.0));
    return vec3(sin_theta * cos(phi), sin_theta * sin(phi), cos_theta);
}

// An orthonormal basis (t, b, n) around unit n: Duff et al. 2017, "Building an Orthonormal Basis,
// Revisited", JCGT 6(1) (branchless, continuous but for the sign switch at n.z = 0).
mat3 basis_around(vec3 n) {
    float s = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (s + n.z);
    float b = n.x * n.y * a;
    vec3 t = vec3(1.0 + s * n.x * n.x * a, s * b, -s * n.x);
    vec3 bt = vec3(b, s + n.y * n.y * a, -n.y);
    return mat3(t, bt, n);
}

// Half vector sampled from the distribution of GGX normals visible from v (tangent space, +Z the
// normal, v.z > 0), isotropic alpha `a`: pdf(h) = G1(v) max(v.h, 0) D(h) / v.z. Heitz 2018,
// "Sampling the GGX Distribution of Visible Normals", JCGT 7(4), listing 1: stretch v to the
// hemisphere configuration, sample the projected disk, unstretch. With it the estimator of a
// BRDF-times-cosine integral weighs each sample by G2(v, l) / G1(v) <= 1, so few samples suffice
// even at grazing angles, where sampling D alone wastes most samples below the horizon.
vec3 sample_ggx_visible_normal(vec3 v, float a, vec2 xi) {
    vec3 vh = normalize(vec3(a * v.x, a * v.y, v.z));
    float lensq = vh.x * vh.x + vh.y * vh.y;
    vec3 t1 = lensq > 0.0 ? vec3(-vh.y, vh.x, 0.0) * inversesqrt(lensq) : vec3(1.0, 0.0, 0.0);
    vec3 t2 = cross(vh, t1);
    float r = sqrt(xi.x);
    float phi = 2.0 * PI * xi.y;
    float p1 = r * cos(phi);
    float p2 = r * sin(phi);
    float s = 0.5 * (1.0 + vh.z);
    p2 = (1.0 - s) * sqrt(max(1.0 - p1 * p1, 0.0)) + s * p2;
    vec3 nh = p1 * t1 + p2 * t2 + sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2)) * vh;
    return normalize(vec3(a * nh.x, a * nh.y, max(nh.z, 1e-7)));
}

// Smith's Lambda of the GGX distribution for a direction at cos(theta) = mu (Heitz 2014, eq. 72):
// (-1 + sqrt(1 + a^2 tan^2 theta)) / 2. G1 = 1 / (1 + Lambda); the height-correlated G2 of v and
// l is 1 / (1 + Lambda(v) + Lambda(l)).
float smith_lambda_ggx(float mu, float a) {
    float mu2 = mu * mu;
    return 0.5 * (-1.0 + sqrt(1.0 + a * a * (1.0 - mu2) / max(mu2, 1e-12)));
}
