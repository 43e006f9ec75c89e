// Microfacet BRDF terms of the metallic/roughness model (Cook-Torrance specular + Lambert diffuse).
//
// Conventions: all vectors are unit length, in one space; NoX = dot(N, X) clamped as each caller
// documents. `a` is the GGX width alpha = perceptual_roughness^2 (Burley 2012, "Physically-Based
// Shading at Disney"; the remapping Karis 2013 adopts in "Real Shading in Unreal Engine 4").

#include "math.glsl"
#include "form_factor.glsl"

// Smallest perceptual roughness used for shading: below it a point light's highlight becomes
// sub-pixel and D overflows half-float targets. 0.045 is Filament's desktop MIN_PERCEPTUAL_ROUGHNESS
// (filament shaders/src/common_material.fs), i.e. alpha >= 0.002025.
#define MIN_PERCEPTUAL_ROUGHNESS 0.045

// Reflectance at normal incidence of common dielectrics: IOR 1.5 gives ((1.5 - 1) / (1.5 + 1))^2 = 0.04
// (Fresnel equations at normal incidence; Karis 2013 and Filament use the same default).
#define DIELECTRIC_F0 0.04

// GGX / Trowbridge-Reitz normal distribution function.
// Trowbridge & Reitz 1975, "Average irregularity representation of a rough surface for ray
// reflection"; Walter et al. 2007, "Microfacet Models for Refraction through Rough Surfaces", eq. 33:
//   D(h) = a^2 / (pi * ((n.h)^2 (a^2 - 1) + 1)^2)
// written as in Filament's D_GGX (factored to save a multiply).
float D_GGX(float NoH, float a) {
    float a2 = a * a;
    float f = (NoH * a2 - NoH) * NoH + 1.0;
    return a2 / (PI * f * f);
}

// Height-correlated Smith masking-shadowing, folded with the 1 / (4 NoV NoL) of the microfacet BRDF:
//   V = G2(v, l) / (4 NoV NoL) = 0.5 / (NoL sqrt(NoV^2 (1 - a^2) + a^2) + NoV sqrt(NoL^2 (1 - a^2) + a^2))
// Heitz 2014, "Understanding the Masking-Shadowing Function in Microfacet-Based BRDFs", JCGT 3(2)
// (the height-correlated G2 with the GGX Lambda); this form is Filament's V_SmithGGXCorrelated
// ("Physically Based Rendering in Filament", section 4.4.2). Needs NoV > 0 and NoL > 0.
float V_SmithGGXCorrelated(float NoV, float NoL, float a) {
    float a2 = a * a;
    float ggx_v = NoL * sqrt(NoV * NoV * (1.0 - a2) + a2);
    float ggx_l = NoV * sqrt(NoL * NoL * (1.0 - a2) + a2);
    return 0.5 / (ggx_v + ggx_l);
}

// Fresnel reflectance, Schlick's approximation:
//   F = f0 + (1 - f0) (1 - v.h)^5
// Schlick 1994, "An Inexpensive BRDF Model for Physically-based Rendering", Computer Graphics Forum 13(3).
vec3 F_Schlick(vec3 f0, float VoH) {
    float f = pow(1.0 - VoH, 5.0);
    return f0 + (vec3(1.0) - f0) * f;
}

// Lambertian diffuse lobe, 1 / pi (Lambert 1760, "Photometria"): a surface of albedo 1 reflects
// all the irradiance E it receives as radiance E / pi in every direction.
float Fd_Lambert() {
    return 1.0 / PI;
}

// Visibility of the clear coat lobe: Kelemen & Szirmay-Kalos 2001, "A Microfacet Based Coupled
// Specular-Matte BRDF Model with Importance Sampling", V = 1 / (4 LoH^2) (Filament's V_Kelemen).
float V_Kelemen(float LoH) {
    return 0.25 / max(LoH * LoH, 1e-4);
}

// A G-buffer surface ready for shading (linear values).
struct Surface {
    vec3 diffuse_color;        // albedo * (1 - metallic)
    vec3 f0;                   // specular reflectance at normal incidence
    float perceptual_roughness;// clamped to [MIN_PERCEPTUAL_ROUGHNESS, 1]
    float a;                   // GGX alpha = perceptual_roughness^2
    float clearcoat;           // weight of the clear coat lobe, [0, 1] (0: none)
    float coat_perceptual_roughness;
    float coat_a;              // its GGX alpha
};

// albedo, roughness, metallic as UsdPreviewSurface's; f0_dielectric: what the non-metal part
// reflects head-on (RT3; DIELECTRIC_F0 by default); clearcoat and its perceptual roughness.
Surface make_surface_layers(vec3 albedo, float perceptual_roughness, float metallic, vec3 f0_dielectric,
                            float clearcoat, float coat_roughness) {
    Surface s;
    s.diffuse_color = albedo * (1.0 - metallic);
    s.f0 = mix(f0_dielectric, albedo, metallic);
    s.perceptual_roughness = clamp(perceptual_roughness, MIN_PERCEPTUAL_ROUGHNESS, 1.0);
    s.a = s.perceptual_roughness * s.perceptual_roughness;
    s.clearcoat = clamp(clearcoat, 0.0, 1.0);
    s.coat_perceptual_roughness = clamp(coat_roughness, MIN_PERCEPTUAL_ROUGHNESS, 1.0);
    s.coat_a = s.coat_perceptual_roughness * s.coat_perceptual_roughness;
    return s;
}

Surface make_surface(vec3 albedo, float perceptual_roughness, float metallic) {
    return make_surface_layers(albedo, perceptual_roughness, metallic, vec3(DIELECTRIC_F0), 0.0, 1.0);
}

// The clear coat on top of a lobe lit from direction L (representative direction Ls, `widen` the
// light's angular size over 2, 0 for a point): its own specular, a dielectric lobe of f0
// DIELECTRIC_F0 with Kelemen visibility (Filament, "Physically Based Rendering in Filament",
// section 4.9, clear coat model), and in `attenuation` what it lets through to the base, 1 - Fc.
// Per unit irradiance E, like the base lobes.
vec3 clear_coat(Surface s, vec3 N, vec3 V, vec3 Ls, float widen, out float attenuation) {
    attenuation = 1.0;
    if (s.clearcoat <= 0.0) {
        return vec3(0.0);
    }
    vec3 h = V + Ls;
    float hh = dot(h, h);
    vec3 H = hh > 1e-12 ? h * inversesqrt(hh) : N;
    float NoH = clamp(dot(N, H), 0.0, 1.0);
    float LoH = clamp(dot(Ls, H), 0.0, 1.0);
    float Fc = F_Schlick(vec3(DIELECTRIC_F0), LoH).x * s.clearcoat;
    attenuation = 1.0 - Fc;
    if (dot(N, Ls) <= 0.0) {
        return vec3(0.0);
    }
    float a = clamp(s.coat_a + widen, s.coat_a, 1.0);
    float norm = (s.coat_a / a) * (s.coat_a / a);   // Karis 2013, eq. 14, as for the base lobe
    return vec3(D_GGX(NoH, s.coat_a) * norm * V_Kelemen(LoH) * Fc);
}

// Radiance reflected towards V from a directional light of illuminance `radiance` (per unit area
// facing it) whose disk, of angular radius sigma (sin_sigma = sin(sigma); UsdLux DistantLight's
// `angle` is 2 sigma), is centred on L:
//   Lo = (diffuse_color (1 - F(L)) / pi + D(a) V F (a / a')^2 * compensation) * radiance * E
// E is the disk's form factor over pi sin^2(sigma): NoL while the disk is above the horizon, a smooth
// fall across it (common/form_factor.glsl). The specular lobe is read toward the point of the disk
// nearest the reflected ray (a representative point) and scaled by (a / a')^2, a' = a + sin(sigma)
// / 2, for the energy the lobe gained by sweeping the disk (Karis 2013, "Real Shading in Unreal
// Engine 4", eq. 14, a sphere light at infinity): a 4 degree sun on a glossy metal reflects 95 % of
// what quadrature over its disk gives (tests/test_lights.py). The (1 - F) weight keeps the sum of
// the lobes below 1 (the energy the specular lobe reflects is not diffused again), as in Karis
// 2013; `compensation` is the multi-scatter energy compensation of the specular lobe (common/ibl.glsl
// energy_compensation; vec3(1) for none). sin_sigma = 0: a
// point-like sun, exactly 0 when the light is below the surface (NoL <= 0).
vec3 shade_directional(Surface s, vec3 N, vec3 V, vec3 L, float sin_sigma, vec3 radiance, vec3 compensation) {
    float NoL = dot(N, L);
    float sin2 = sin_sigma * sin_sigma;
    float E = sin_sigma > 0.0 ? sphere_form_factor(NoL, sin2) / (PI * sin2) : NoL;
    if (E <= 0.0) {
        return vec3(0.0);
    }
    // Normals interpolated across a silhouette can face slightly away from the eye; clamp as
    // Neubelt and Pettineo 2013, "Crafting a Next-gen Material Pipeline for The Order: 1886" (and Filament).
    float NoV = max(dot(N, V), 1e-4);
    vec3 hd = V + L;
    float hdd = dot(hd, hd);
    vec3 Hd = hdd > 1e-12 ? hd * inversesqrt(hdd) : N;
    vec3 diffuse = s.diffuse_color * (vec3(1.0) - F_Schlick(s.f0, clamp(dot(V, Hd), 0.0, 1.0))) * Fd_Lambert();
    vec3 Ls = L;
    float a = s.a;
    if (sin_sigma > 0.0) {
        vec3 R = reflect(-V, N);
        float cos_sigma = sqrt(max(1.0 - sin2, 0.0));
        float c = dot(R, L);
        vec3 across = R - c * L;
        float length_across = length(across);
        Ls = c >= cos_sigma ? R : (length_across > 1e-6 ? L * cos_sigma + across * (sin_sigma / length_across) : L);
        a = clamp(s.a + 0.5 * sin_sigma, s.a, 1.0);
    }
    float NoLs = dot(N, Ls);
    vec3 specular = vec3(0.0);
    if (NoLs > 0.0) {
        vec3 h = V + Ls;
        float hh = dot(h, h);
        vec3 H = hh > 1e-12 ? h * inversesqrt(hh) : N;   // V == -L: no half vector, any H gives D*V*F ~ 0
        float NoH = clamp(dot(N, H), 0.0, 1.0);
        float VoH = clamp(dot(V, H), 0.0, 1.0);
        float norm = (s.a / a) * (s.a / a);
        specular = D_GGX(NoH, s.a) * norm * V_SmithGGXCorrelated(NoV, NoLs, s.a) * F_Schlick(s.f0, VoH) * compensation;
    }
    float attenuation;
    vec3 coat = clear_coat(s, N, V, Ls, 0.5 * sin_sigma, attenuation);
    return ((diffuse + specular) * attenuation + coat) * radiance * E;
}
