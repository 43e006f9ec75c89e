// Image-based light, split sum: the terms the lighting pass combines (Karis 2013, "Real Shading in
// Unreal Engine 4"; Filament's light_indirect.fs for the energy compensation and occlusion).

// Texture coordinate of the DFG table (engine/render/ibl.py): columns hold NoV = (i + 0.5) / size,
// rows perceptual roughness = j / (size - 1), so that roughness 0 and 1 fall on texel centres.
vec2 dfg_uv(float NoV, float perceptual_roughness, float size) {
    return vec2(NoV, (perceptual_roughness * (size - 1.0) + 0.5) / size);
}

// Multi-scatter energy compensation of the single-scattering specular lobe: a GGX lobe loses the
// energy of light that bounces between microfacets more than once, 1 - E(NoV) for f0 = 1 where
// E = dfg.x + dfg.y is the lobe's directional albedo. Scaling the lobe by 1 + f0 (1 / E - 1)
// restores it: Kulla & Conty 2017, "Revisiting Physically Based Shading at Imageworks", as
// simplified in Filament ("Physically Based Rendering in Filament", section 4.7.2), whose LUT holds
// E in its second channel; ours holds (scale, bias), so E = scale + bias.
vec3 energy_compensation(vec3 f0, vec2 dfg) {
    return vec3(1.0) + f0 * (1.0 / max(dfg.x + dfg.y, 1e-4) - 1.0);
}

// Specular occlusion from ambient occlusion: Lagarde & de Rousiers 2014, "Moving Frostbite to
// Physically Based Rendering 3.0", section 4.10.2, eq. (computeSpecOcclusion); `a` is the GGX alpha
// (Filament's specularAO uses the same form). 1 when ao is 1.
float specular_occlusion(float NoV, float ao, float a) {
    return clamp(pow(NoV + ao, exp2(-16.0 * a - 1.0)) - 1.0 + ao, 0.0, 1.0);
}

// The direction to read the prefiltered environment in: the mirror direction pulled toward the
// normal as roughness grows, where the GGX lobe's energy actually lies (Filament's
// getSpecularDominantDirection, after Lagarde & de Rousiers 2014, section 4.9.3).
vec3 specular_dominant_direction(vec3 N, vec3 R, float a) {
    return normalize(mix(R, N, a * a));
}
