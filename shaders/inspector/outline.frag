#version 430 core
// Inspector, outline of the selection, blended over the tone-mapped frame: the pixels outside the
// selection mask within OUTLINE_WIDTH pixels of it (a square neighbourhood: a dilation of the mask
// minus the mask, the usual edge of an editor's selection outline), and a faint tint inside.

#ifndef OUTLINE_WIDTH
#define OUTLINE_WIDTH 2
#endif

uniform sampler2D u_mask;  // R8, 1 inside the selected entity's silhouette; same size as the frame
uniform vec4 u_color;      // sRGB-encoded colour and opacity of the outline
uniform float u_fill;      // opacity of the tint inside the silhouette

out vec4 out_color;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 size = textureSize(u_mask, 0);
    float inside = texelFetch(u_mask, p, 0).r;
    float near = 0.0;
    for (int dy = -OUTLINE_WIDTH; dy <= OUTLINE_WIDTH; ++dy) {
        for (int dx = -OUTLINE_WIDTH; dx <= OUTLINE_WIDTH; ++dx) {
            ivec2 q = clamp(p + ivec2(dx, dy), ivec2(0), size - 1);
            near = max(near, texelFetch(u_mask, q, 0).r);
        }
    }
    if (inside > 0.5) {
        out_color = vec4(u_color.rgb, u_fill);
    } else if (near > 0.5) {
        out_color = u_color;
    } else {
        discard;
    }
}
