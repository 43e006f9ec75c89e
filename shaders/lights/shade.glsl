// Shading of one local light (engine/render/lights.py): its irradiance on a surface, exact where a
// closed form exists, and its specular lobe integrated over the light. Include-once.
//
//   Lo = radiance * shaping * window * (diffuse_color (1 - F) / pi * E * diffuse + specular)
//
// E is the irradiance per unit radiance the light gives the surface (its geometric term):
// * point: cos / d^2 (an intensity, exact);
// * sphere: the solid angle of the sphere weighted by the cosine, with the part below the horizon
//   cut (Snyder 1996, "Area Light Sources for Real-Time Graphics"; the closed form of Lagarde & de
//   Rousiers 2014, "Moving Frostbite to PBR", section 4.7.2, eq. 19);
// * rect: Lambert's polygon formula (Lambert 1760; Arvo 1995, "Applications of Irradiance
//   Tensors"), the polygon cut to the surface's hemisphere: exact;
// * disk: the same for a regular 12-gon of the disk's area (within 0.01 % of the disk's
//   irradiance over 200 random points, measured against quadrature);
// * cylinder: the same for a rectangle of its length by its diameter facing the point, moved
//   from the axis toward the point by pi/4 of the radius (the centroid of the half of the tube
//   the point sees, weighted by its projected area): within 4.2 % of the tube's irradiance, 1.4 %
//   in the median, for a tube 40 radii long, points up to 100 radii away (measured against
//   quadrature).
// The diffuse term's Fresnel weight is read toward the light's centre.
//
// specular, with AREA_SPECULAR_LTC (Lights.area_specular, the default): the lobe's linearly
// transformed cosine (Heitz, Dupuy, Hill & Neubelt 2016) integrated over the light's polygon (a
// sphere's is the disk of its silhouette) by the same formula, times the lobe's magnitude and
// Schlick's F toward the representative point below; a light whose angular radius is under
// POINT_LIKE of the lobe's alpha is read as a point instead (the lobe toward its centre times E).
// With AREA_SPECULAR_REPRESENTATIVE: D(a) V F (a / a')^2 * compensation * E, the lobe toward the
// point of the light closest to the reflected ray (Karis 2013, "Real Shading in Unreal Engine 4",
// section "Area Lights"; Drobot 2014, "Physically Based Area Lights", GPU Pro 5, for the
// rectangle), scaled by (a / a')^2, a' = a + r / (2 d), for the energy the lobe gains by sweeping
// the light (Karis 2013, eq. 14; r the light's radius, or that of a disk of the same area).
// tools/light_error.py measures both (docs/benchmarks.md).
//
// window is 1 up to half the light's reach and falls smoothly to 0 at it (rather than Karis 2013's
// eq. 9, which dims a light already at a third of its reach); shaping is UsdLux ShapingAPI's cone,
// focus, focus tint and IES profile, evaluated toward the surface from the light's centre; with
// HAS_LOCAL_SHADOWS, a shadowed light is also multiplied by its visibility (lights/shadow.glsl).

#include "common/brdf.glsl"
#include "common/form_factor.glsl"
#include "lights/lights.glsl"
#if HAS_LOCAL_SHADOWS
#include "lights/shadow.glsl"
#endif

// 1 within half the light's reach, then a smooth fall to 0 at its reach (a smoothstep of the
// distance), so that a light is exact where it gives more than 4x Lights.threshold.
float light_window(float d, float range) {
    return 1.0 - smoothstep(0.5 * range, range, d);
}

// UsdLux ShapingAPI toward unit direction `dir` from the light (openusd.org, ShapingAPI): zero
// beyond the cone's angle, a smoothstep over its softness, focus as a power of the cosine off the
// axis with the focus tint where it falls, and the IES profile.
vec3 light_shaping(LocalLight light, vec3 dir) {
    vec3 f = vec3(1.0);
    float cos_off = dot(dir, -light.axis_z_size_y.xyz);
    int ies = int(light.extra.y);
    if (light.cone.w > 0.5) {
        float cut = acos(clamp(light.cone.x, -1.0, 1.0));
        float start = acos(clamp(light.cone.y, -1.0, 1.0));
        float angle = acos(clamp(cos_off, -1.0, 1.0));
        float c = angle > cut ? 0.0 : (cut > start ? 1.0 - smoothstep(start, cut, angle) : 1.0);
        float focus = light.cone.z > 0.0 ? pow(max(cos_off, 0.0), light.cone.z) : 1.0;
        f = c * mix(light.tint_diffuse.rgb, vec3(1.0), focus);
    }
    if (ies >= 0) {
        float t = acos(clamp(cos_off, -1.0, 1.0)) / PI * float(IES_SAMPLES - 1);
        int i = min(int(t), IES_SAMPLES - 2);
        f *= mix(ies_profiles[ies + i], ies_profiles[ies + i + 1], t - float(i));
    }
    return f;
}

// Lights whose angular radius is under this fraction of the lobe's alpha are shaded as points (LTC).
#define POINT_LIKE 0.3

// theta / sin(theta) for cos(theta) = x, by the rational fit of Hill & Heitz 2016 ("Real-Time Area
// Lighting: a Journey from Research to Production", SIGGRAPH course; relative error below 1.5e-6
// over [-0.9999, 1], checked here against acos): no acos or sqrt for x > 0.
float theta_over_sin(float x) {
    float y = abs(x);
    float a = 0.8543985 + (0.4965155 + 0.0145206 * y) * y;
    float b = 3.4175940 + (4.1616724 + y) * y;
    float v = a / b;   // theta / (2 pi sin theta) for x > 0
    return 2.0 * PI * (x > 0.0 ? v : 0.5 * inversesqrt(max(1.0 - x * x, 1e-7)) - v);
}

// A light's shape as a polygon, relative to the shaded point: vertex i is
// centre + k_i.x * u + k_i.y * v with k_i the corners of the unit square (sides 4) or of a regular
// 12-gon of the unit disk's area (sides 12: circumradius sqrt(2 pi / (12 sin(2 pi / 12))) =
// 1.0233267), in order. A linear map of the polygon is the polygon of the mapped centre, u, v.
struct Polygon {
    vec3 centre;
    vec3 u;
    vec3 v;
    int sides;   // 0: none (a point, or a sphere read as one)
};

const vec2 SQUARE[4] = vec2[](vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0), vec2(-1.0, 1.0));
const vec2 CIRCLE_12[12] = vec2[](
    vec2(1.0233267, 0.0), vec2(0.8862269, 0.5116634), vec2(0.5116634, 0.8862269), vec2(0.0, 1.0233267),
    vec2(-0.5116634, 0.8862269), vec2(-0.8862269, 0.5116634), vec2(-1.0233267, 0.0),
    vec2(-0.8862269, -0.5116634), vec2(-0.5116634, -0.8862269), vec2(0.0, -1.0233267),
    vec2(0.5116634, -0.8862269), vec2(0.8862269, -0.5116634));

vec3 polygon_vertex(Polygon poly, int i) {
    vec2 k = poly.sides == 4 ? SQUARE[i] : CIRCLE_12[i];
    return poly.centre + k.x * poly.u + k.y * poly.v;
}

Polygon transformed(Polygon poly, mat3 m) {
    poly.centre = m * poly.centre;
    poly.u = m * poly.u;
    poly.v = m * poly.v;
    return poly;
}

// One edge's share of Lambert's formula: its angle times the unit normal of its plane.
vec3 edge_integral(vec3 a, vec3 b) {
    return cross(a, b) * theta_over_sin(dot(a, b));
}

// Lambert's formula for the convex polygon `poly`, cut to the hemisphere of `N`: the cosine-weighted
// solid angle it covers (Lambert 1760; Arvo 1995). The cut is made as the edges stream by, with no
// array (an edge leaving the hemisphere ends on the horizon, one entering starts there, and the
// horizon's own edge joins the two), so that a light costs no private memory.
float polygon_form_factor(Polygon poly, vec3 N) {
    vec3 sum = vec3(0.0);
    vec3 a = polygon_vertex(poly, 0);
    float da = dot(a, N);
    vec3 na = normalize(a);
    vec3 leave = vec3(0.0), enter = vec3(0.0);
    bool cut = false;
    for (int i = 0; i < poly.sides; ++i) {
        vec3 b = polygon_vertex(poly, i + 1 < poly.sides ? i + 1 : 0);
        float db = dot(b, N);
        vec3 nb = normalize(b);
        if (da >= 0.0 && db >= 0.0) {
            sum += edge_integral(na, nb);
        } else if (da >= 0.0 || db >= 0.0) {
            vec3 x = normalize(a + (b - a) * (da / (da - db)));
            if (da >= 0.0) {
                sum += edge_integral(na, x);
                leave = x;
            } else {
                sum += edge_integral(x, nb);
                enter = x;
            }
            cut = true;
        }
        a = b;
        da = db;
        na = nb;
    }
    if (cut) {
        sum += edge_integral(leave, enter);
    }
    return 0.5 * abs(dot(sum, N));
}

// What one light gives a surface point: E (per unit radiance), the direction the specular lobe
// is read in (the representative point), the light's size seen from the point (for the
// roughness widening), and its polygon (for LTC).
struct LightSample {
    float E;
    vec3 L;
    float radius;
    float dist;
    Polygon poly;
};

// The linearly transformed cosine of a surface point's specular lobe (Heitz, Dupuy, Hill & Neubelt
// 2016, "Real-Time Polygonal-Light Shading with Linearly Transformed Cosines"): Minv takes a
// direction relative to the point into the space where the lobe is a clamped cosine; magnitude is
// the lobe's integral, D V NoL with F = 1 (tables fitted by tools/fit_ltc.py).
struct Ltc {
    mat3 Minv;
    float magnitude;
};

#if AREA_SPECULAR == AREA_SPECULAR_LTC
uniform sampler2D u_ltc_1;   // (m00, m02, m20, m22) of M^-1 with m11 = 1, by (roughness, sqrt(1 - NoV))
uniform sampler2D u_ltc_2;   // (magnitude, Fresnel-weighted magnitude, 0, 0)

// LTC_SIZE: the tables' edge (engine/render/lights.py passes it).
Ltc ltc_frame(Surface s, vec3 N, vec3 V) {
    float NoV = clamp(dot(N, V), 1e-4, 1.0);
    vec2 uv = vec2(s.perceptual_roughness, sqrt(1.0 - NoV)) * (float(LTC_SIZE - 1) / float(LTC_SIZE))
              + 0.5 / float(LTC_SIZE);
    vec4 t1 = texture(u_ltc_1, uv);
    vec3 T1 = V - N * dot(N, V);
    T1 = dot(T1, T1) > 1e-10 ? normalize(T1) : normalize(cross(N, abs(N.x) < 0.9 ? vec3(1, 0, 0) : vec3(0, 1, 0)));
    vec3 T2 = cross(N, T1);
    Ltc o;
    o.Minv = mat3(vec3(t1.x, 0.0, t1.z), vec3(0.0, 1.0, 0.0), vec3(t1.y, 0.0, t1.w)) * transpose(mat3(T1, T2, N));
    o.magnitude = texture(u_ltc_2, uv).x;
    return o;
}
#endif

// The light's sample, with its polygon relative to P (none for a point light; a sphere's is the
// disk of its silhouette, only with LTC and when its angular radius is at least `point_like`).
LightSample sample_local(LocalLight light, vec3 P, vec3 N, vec3 R, float point_like) {
    LightSample o;
    vec3 c = light.position_range.xyz;
    vec3 ax = light.axis_x_shape.xyz, ay = light.axis_y_size_x.xyz, az = light.axis_z_size_y.xyz;
    int shape = int(light.axis_x_shape.w + 0.5);
    float sx = light.axis_y_size_x.w, sy = light.axis_z_size_y.w;
    vec3 toc = c - P;
    float d = max(length(toc), 1e-4);
    o.dist = d;
    o.radius = 0.0;
    o.L = toc / d;
    o.poly.sides = 0;
    if (shape == SHAPE_POINT) {
        o.E = max(dot(N, o.L), 0.0) / (d * d);
        return o;
    }
    if (shape == SHAPE_SPHERE) {
        float r = min(sx, d * 0.9999);
        o.E = sphere_form_factor(dot(N, o.L), (r * r) / (d * d));
        vec3 to_ray = dot(toc, R) * R - toc;  // Karis 2013, eq. 11
        vec3 closest = toc + to_ray * clamp(r / max(length(to_ray), 1e-6), 0.0, 1.0);
        o.L = normalize(closest);
        o.radius = r;
#if AREA_SPECULAR == AREA_SPECULAR_LTC
        if (r >= point_like * d) {
            // The silhouette: the disk through the tangent circle, which spans the sphere's cone.
            float k = 1.0 - (r * r) / (d * d);
            vec3 w = toc / d;
            vec3 e1 = normalize(cross(abs(w.y) < 0.9 ? vec3(0, 1, 0) : vec3(1, 0, 0), w));
            float rs = r * sqrt(k);
            o.poly = Polygon(toc * k, e1 * rs, cross(w, e1) * rs, 12);
        }
#endif
        return o;
    }
    vec3 normal = az;  // emitting toward -normal
    vec3 e1 = ax, e2 = ay;
    float h1 = sx, h2 = sy;
    if (shape == SHAPE_CYLINDER) {
        // A rectangle of its length by its diameter facing the point, at the centroid of the half
        // of the tube the point sees (see the header).
        vec3 w = -toc;
        vec3 across = w - dot(w, ax) * ax;
        across = dot(across, across) > 1e-12 ? normalize(across) : ay;
        normal = -across;
        e2 = cross(ax, across);
        h2 = sy;
        toc += across * (0.25 * PI * sy);
    }
    if (dot(-toc, -normal) <= 0.0) {  // behind an emitter that lights one side only
        o.E = 0.0;
        return o;
    }
    if (shape == SHAPE_DISK) {
        h1 = h2 = sx;
        o.poly = Polygon(toc, e1 * sx, e2 * sx, 12);
    } else {
        o.poly = Polygon(toc, e1 * h1, e2 * h2, 4);
    }
    o.E = polygon_form_factor(o.poly, N);
    // The representative point: where the reflected ray meets the light's plane, kept on the light
    // (Drobot 2014); away from the plane, the centre.
    float rn = dot(R, normal);
    vec3 rp = toc;
    if (abs(rn) > 1e-6) {
        float t = dot(toc, normal) / rn;
        if (t > 0.0) {
            vec3 hit = t * R - toc;  // from the centre
            vec2 uv = vec2(dot(hit, e1), dot(hit, e2));
            if (shape == SHAPE_DISK) {
                float l = length(uv);
                uv *= l > sx ? sx / l : 1.0;
            } else {
                uv = clamp(uv, -vec2(h1, h2), vec2(h1, h2));
            }
            rp = toc + uv.x * e1 + uv.y * e2;
        }
    }
    o.L = normalize(rp);
    o.dist = max(length(rp), 1e-4);
    o.radius = shape == SHAPE_DISK ? sx : sqrt(4.0 * h1 * h2 / PI);  // the disk of the same area
    return o;
}

// Radiance reflected toward V by local light `light` (see the file's header); `ltc` is the pixel's
// (ltc_frame; unused with AREA_SPECULAR_REPRESENTATIVE).
vec3 shade_local(Surface s, vec3 N, vec3 V, vec3 P, LocalLight light, vec3 compensation, Ltc ltc) {
    vec3 R = reflect(-V, N);
    vec3 from_centre = P - light.position_range.xyz;
    float d = length(from_centre);
    float window = light_window(d, light.position_range.w);
    if (window <= 0.0) {
        return vec3(0.0);
    }
    LightSample ls = sample_local(light, P, N, R, POINT_LIKE * s.a);
    if (ls.E <= 0.0) {
        return vec3(0.0);
    }
    vec3 emitted = light.radiance_size_z.rgb * light_shaping(light, from_centre / max(d, 1e-6)) * window;
#if HAS_LOCAL_SHADOWS
    emitted *= local_shadow(light, P, N);
#endif
    float NoV = max(dot(N, V), 1e-4);
    vec3 to_centre = -from_centre / max(d, 1e-6);
    vec3 Fd = F_Schlick(s.f0, clamp(dot(V, normalize(V + to_centre)), 0.0, 1.0));
    vec3 diffuse = s.diffuse_color * (vec3(1.0) - Fd) * Fd_Lambert() * light.tint_diffuse.a;
    vec3 H = normalize(V + ls.L);
    float NoL = dot(N, ls.L);
    float VoH = clamp(dot(V, H), 0.0, 1.0);
    vec3 F = F_Schlick(s.f0, VoH);
    vec3 specular = vec3(0.0);
#if AREA_SPECULAR == AREA_SPECULAR_LTC
    // A light small beside the lobe (its angular radius under POINT_LIKE of the lobe's alpha) is
    // read as a point: the lobe toward its centre times its irradiance, within 0.4 (r / (d a))^2
    // of its integral (3.6 % at POINT_LIKE = 0.3; by quadrature, tests/test_lights.py), where the
    // polygon costs a dozen edges.
    if (ls.poly.sides > 0 && ls.radius < POINT_LIKE * s.a * ls.dist) {
        ls.poly.sides = 0;
        ls.L = to_centre;
        H = normalize(V + ls.L);
        NoL = dot(N, ls.L);
        F = F_Schlick(s.f0, clamp(dot(V, H), 0.0, 1.0));
        ls.radius = 0.0;
    }
    if (ls.poly.sides > 0) {
        // The lobe's integral over the polygon: Lambert's formula in the cosine's space, times
        // the lobe's magnitude and Fresnel toward the representative point (measured closer than
        // the table's Fresnel average for dielectrics: tools/light_error.py).
        float I = polygon_form_factor(transformed(ls.poly, ltc.Minv), vec3(0.0, 0.0, 1.0)) / PI;
        float through;
        vec3 coat = clear_coat(s, N, V, ls.L, ls.radius / (2.0 * ls.dist), through) * light.extra.x;
        return ((diffuse * ls.E + I * ltc.magnitude * F * compensation * light.extra.x) * through + coat * ls.E)
               * emitted;
    }
#endif
    if (NoL > 0.0) {
        // Karis 2013, eq. 14: the energy the lobe gained by sweeping the light taken back.
        float a2 = clamp(s.a + ls.radius / (2.0 * ls.dist), s.a, 1.0);
        float norm = (s.a / a2) * (s.a / a2);
        float NoH = clamp(dot(N, H), 0.0, 1.0);
        specular = D_GGX(NoH, s.a) * norm * V_SmithGGXCorrelated(NoV, NoL, s.a) * F * compensation
                   * light.extra.x;
    }
    float through;
    vec3 coat = clear_coat(s, N, V, ls.L, ls.radius / (2.0 * ls.dist), through) * light.extra.x;
    return ((diffuse + specular) * through + coat) * emitted * ls.E;
}
