// Order-2 real spherical harmonics (9 coefficients): the diffuse irradiance of an environment.
// Ramamoorthi & Hanrahan 2001, "An Efficient Representation for Irradiance Environment Maps",
// SIGGRAPH: E(n) = sum over l <= 2, |m| <= l of A_l L_lm Y_lm(n), A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4.

// The 9 basis functions at unit direction d, in the order (0,0), (1,-1), (1,0), (1,1), (2,-2),
// (2,-1), (2,0), (2,1), (2,2). Constants from Ramamoorthi & Hanrahan 2001, eq. 3:
// 0.282095 = 1 / (2 sqrt(pi)), 0.488603 = sqrt(3 / (4 pi)), 1.092548 = sqrt(15 / (4 pi)),
// 0.315392 = sqrt(5 / (16 pi)), 0.546274 = sqrt(15 / (16 pi)).
void sh_basis(vec3 d, out float y[9]) {
    y[0] = 0.282095;
    y[1] = 0.488603 * d.y;
    y[2] = 0.488603 * d.z;
    y[3] = 0.488603 * d.x;
    y[4] = 1.092548 * d.x * d.y;
    y[5] = 1.092548 * d.y * d.z;
    y[6] = 0.315392 * (3.0 * d.z * d.z - 1.0);
    y[7] = 1.092548 * d.x * d.z;
    y[8] = 0.546274 * (d.x * d.x - d.y * d.y);
}

// sum_k c[k] Y_k(d): with c = A_l L_lm / pi, the radiance a white Lambertian surface of normal d
// reflects (irradiance / pi). Clamped at 0: a truncated series rings below zero opposite a sun.
vec3 sh_evaluate(vec3 c[9], vec3 d) {
    float y[9];
    sh_basis(d, y);
    vec3 sum = vec3(0.0);
    for (int k = 0; k < 9; ++k) {
        sum += c[k] * y[k];
    }
    return max(sum, vec3(0.0));
}
