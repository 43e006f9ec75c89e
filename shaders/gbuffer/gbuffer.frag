#version 430 core
// G-buffer pass, fragment stage: the surface's material (gbuffer/material.glsl: constants or
// UsdUVTexture maps, and the shading normal with normal maps), stored.
//   RT0 (RGBA8 UNORM):  albedo.rgb (linear), perceptual roughness
//   RT1 (RGBA16F):      world-space unit normal xyz, metallic
//   RT2 (RGBA16F):      emissive radiance rgb (linear), material ambient occlusion
//   RT3 (RGBA8 UNORM):  dielectric reflectance f0 rgb, clearcoat weight
//   RT4 (R8 UNORM):     clearcoat perceptual roughness
//   motion (RG16F):     screen-space motion, uv of the previous frame minus uv of this one
//                       (unjittered; 0 on a cut: the pass then gives the current matrices as previous)
// The layout is declared once in engine/render/gbuffer.py; keep them in step.
//
// Defines (from engine/render/gbuffer.py):
//   HAS_UV, HAS_TANGENT          as in gbuffer.vert
//   MAP_*                        the texture slot of each UsdPreviewSurface input, MAPS their count;
//                                MAP_*_PRESENT, _CHANNEL, _WRAP_S, _WRAP_T its texture (maps.glsl)
//   WRAP_*, CHANNEL_*            the TextureRef wrap modes and channels, as engine/render/textures.py numbers them
//   ALPHA_TEST                   1: discard where opacity < u_opacity_threshold (UsdPreviewSurface opacityThreshold)
//   MOTION_VECTORS               1 (the G-buffer pass always): write the motion target (gbuffer.vert)

#include "material.glsl"

layout(location = 0) out vec4 out_albedo_roughness;
layout(location = 1) out vec4 out_normal_metallic;
layout(location = 2) out vec4 out_emissive;
layout(location = 3) out vec4 out_specular;
layout(location = 4) out vec4 out_coat;
#ifndef MOTION_VECTORS
#define MOTION_VECTORS 0
#endif
#if MOTION_VECTORS
layout(location = 5) out vec4 out_motion;

in vec4 v_clip;            // this frame's unjittered clip position (gbuffer.vert, MOTION_VECTORS)
in vec4 v_previous_clip;   // the previous frame's
#endif

void main() {
#if ALPHA_TEST
    if (material_opacity() < u_opacity_threshold) {
        discard;
    }
#endif
    MaterialSample m = sample_material();
    out_albedo_roughness = vec4(m.albedo, m.roughness);
    out_normal_metallic = vec4(m.normal, m.metallic);
    out_emissive = vec4(m.emissive, m.occlusion);
    out_specular = vec4(m.f0, m.clearcoat);
    out_coat = vec4(m.clearcoat_roughness, 0.0, 0.0, 1.0);
#if MOTION_VECTORS
    // NDC delta / 2 = uv delta: where this surface point was, seen from where it is now.
    out_motion = vec4((v_previous_clip.xy / v_previous_clip.w - v_clip.xy / v_clip.w) * 0.5, 0.0, 1.0);
#endif
}
