// Directions of cube-map texels and of lat-long (equirectangular) images.

#include "math.glsl"

// The direction through texel coordinate `st` (0..1 across the face image, t = image row / size)
// of cube face `face` (0..5: +X, -X, +Y, -Y, +Z, -Z), not normalised. The inverse of the OpenGL
// cube-map face selection (OpenGL 4.5 core specification, table 8.19: major axis, sc, tc).
vec3 cube_direction(int face, vec2 st) {
    float sc = 2.0 * st.x - 1.0;
    float tc = 2.0 * st.y - 1.0;
    if (face == 0) return vec3(1.0, -tc, -sc);
    if (face == 1) return vec3(-1.0, -tc, sc);
    if (face == 2) return vec3(sc, 1.0, tc);
    if (face == 3) return vec3(sc, -1.0, -tc);
    if (face == 4) return vec3(sc, -tc, 1.0);
    return vec3(-sc, -tc, -1.0);
}

// Solid angle of the cube texel centred at face coordinate st (0..1) on a face of `size` texels:
// dA / r^3 with r^2 = 1 + sc^2 + tc^2 and dA = (2 / size)^2 (the differential form; its sum over the
// six faces approaches 4 pi, and callers normalise by that sum).
float cube_texel_solid_angle(vec2 st, float size) {
    vec2 c = 2.0 * st - 1.0;
    float r2 = 1.0 + dot(c, c);
    return (4.0 / (size * size)) * inversesqrt(r2 * r2 * r2);
}

// Texture coordinate, in a lat-long image uploaded with GL's t = 0 at the image's BOTTOM row, of
// the unit direction d. The OpenEXR latitude-longitude convention that UsdLux DomeLight adopts:
// the image's left edge is longitude +pi, its right edge -pi, longitude 0 looks along +Z and +pi/2
// along +X; the top row is latitude +pi/2 (+Y).
vec2 latlong_uv(vec3 d) {
    float longitude = atan(d.x, d.z);
    float latitude = asin(clamp(d.y, -1.0, 1.0));
    return vec2(0.5 - longitude / (2.0 * PI), 0.5 + latitude / PI);
}
