#version 430 core
// Shadow pass, fragment stage: nothing to write but depth; a cut-out material (ALPHA_TEST, the
// UsdPreviewSurface opacityThreshold) discards where its opacity is under the threshold, as the
// G-buffer does (gbuffer/maps.glsl; the MAP_* defines of engine/render/gbuffer.py).

#if ALPHA_TEST
#include "gbuffer/maps.glsl"

in vec2 v_uv;
uniform float u_opacity;
uniform float u_opacity_threshold;
#endif

void main() {
#if ALPHA_TEST
    float opacity = u_opacity;
#if MAP_OPACITY_PRESENT
    opacity = map_scalar(MAP_OPACITY, u_map_opacity, v_uv, MAP_OPACITY_CHANNEL, MAP_OPACITY_WRAP_S, MAP_OPACITY_WRAP_T);
#endif
    if (opacity < u_opacity_threshold) {
        discard;
    }
#endif
}
