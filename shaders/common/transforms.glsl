// Matrix helpers shared by the raster passes.

// Cofactor matrix of m: det(m) * transpose(inverse(m)), without the division, and defined for every
// m. Normals transform with the inverse-transpose (they must stay perpendicular to transformed
// tangents); up to the factor det(m), that is the cofactor matrix, whose columns are cross products
// of m's columns (E. Lengyel, "Foundations of Game Engine Development, Volume 1", 2016, section
// 3.5). The caller normalises, and the sign of det(m) is folded in so that a mirroring matrix keeps
// normals pointing outward.
mat3 cofactor(mat3 m) {
    mat3 c = mat3(cross(m[1], m[2]), cross(m[2], m[0]), cross(m[0], m[1]));
    return determinant(m) < 0.0 ? -c : c;
}
