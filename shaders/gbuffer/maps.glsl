// Reading a UsdPreviewSurface input from its UsdUVTexture (engine/components/render.py TextureRef).
//
// Which inputs have a texture, and each texture's channel and wrap modes, are compile-time
// (engine/render/gbuffer.py: one program variant per material layout, as Filament's material
// variants): a branch on a uniform costs llvmpipe the whole pass's time twice over. Per slot:
//   MAP_<INPUT>_PRESENT    1 when the input reads a texture
//   MAP_<INPUT>_CHANNEL    CHANNEL_* (rgb, r, g, b, a)
//   MAP_<INPUT>_WRAP_S/T   WRAP_* (repeat, mirror, clamp, black)
// and per draw (uniform arrays indexed by the MAP_* slot numbers):
//   u_map_scale, u_map_bias: value = texel * scale + bias (UsdUVTexture inputs:scale / inputs:bias)
//   u_map_uv_s, u_map_uv_t: rows of the 2x3 UsdTransform2d matrix applied to the mesh's uv
// Samplers are bound to texture unit MAP_* with a sampler object doing REPEAT (repeat, mirror) or
// CLAMP_TO_EDGE (clamp, black) per axis; mirror and black are finished here.

uniform vec4 u_map_scale[MAPS];
uniform vec4 u_map_bias[MAPS];
uniform vec3 u_map_uv_s[MAPS];
uniform vec3 u_map_uv_t[MAPS];

layout(binding = MAP_DIFFUSECOLOR) uniform sampler2D u_map_diffusecolor;
layout(binding = MAP_METALLIC) uniform sampler2D u_map_metallic;
layout(binding = MAP_ROUGHNESS) uniform sampler2D u_map_roughness;
layout(binding = MAP_NORMAL) uniform sampler2D u_map_normal;
layout(binding = MAP_OCCLUSION) uniform sampler2D u_map_occlusion;
layout(binding = MAP_EMISSIVECOLOR) uniform sampler2D u_map_emissivecolor;
layout(binding = MAP_OPACITY) uniform sampler2D u_map_opacity;
layout(binding = MAP_SPECULARCOLOR) uniform sampler2D u_map_specularcolor;
layout(binding = MAP_CLEARCOAT) uniform sampler2D u_map_clearcoat;
layout(binding = MAP_CLEARCOATROUGHNESS) uniform sampler2D u_map_clearcoatroughness;

// The texture coordinate of `slot`: its UsdTransform2d applied to the mesh's uv.
vec2 map_uv(int slot, vec2 uv) {
    vec3 h = vec3(uv, 1.0);
    return vec2(dot(u_map_uv_s[slot], h), dot(u_map_uv_t[slot], h));
}

// GL_MIRRORED_REPEAT done by hand: 0..1 forward, 1..2 backward, and so on.
float mirror_coordinate(float x) {
    return 1.0 - abs(mod(x, 2.0) - 1.0);
}

// The texel of `slot` at mesh uv `uv`, scaled and biased. With mirroring, the gradients are those
// of the unwrapped coordinate, so mip selection does not jump where the coordinate folds back.
vec4 map_value(int slot, sampler2D map, vec2 uv, int wrap_s, int wrap_t) {
    vec2 st = map_uv(slot, uv);
    vec4 texel;
    if (wrap_s == WRAP_MIRROR || wrap_t == WRAP_MIRROR) {
        vec2 coord = vec2(wrap_s == WRAP_MIRROR ? mirror_coordinate(st.x) : st.x,
                          wrap_t == WRAP_MIRROR ? mirror_coordinate(st.y) : st.y);
        texel = textureGrad(map, coord, dFdx(st), dFdy(st));
    } else {
        texel = texture(map, st);
    }
    if ((wrap_s == WRAP_BLACK && (st.x < 0.0 || st.x > 1.0)) || (wrap_t == WRAP_BLACK && (st.y < 0.0 || st.y > 1.0))) {
        texel = vec4(0.0);
    }
    return texel * u_map_scale[slot] + u_map_bias[slot];
}

float map_channel(vec4 v, int channel) {
    if (channel == CHANNEL_G) return v.g;
    if (channel == CHANNEL_B) return v.b;
    if (channel == CHANNEL_A) return v.a;
    return v.r;   // CHANNEL_R, and CHANNEL_RGB read by a scalar input
}

// A colour input (diffuseColor, emissiveColor, normal): rgb, or one channel as grey.
vec3 map_rgb(int slot, sampler2D map, vec2 uv, int channel, int wrap_s, int wrap_t) {
    vec4 v = map_value(slot, map, uv, wrap_s, wrap_t);
    return channel == CHANNEL_RGB ? v.rgb : vec3(map_channel(v, channel));
}

// A scalar input (metallic, roughness, occlusion).
float map_scalar(int slot, sampler2D map, vec2 uv, int channel, int wrap_s, int wrap_t) {
    return map_channel(map_value(slot, map, uv, wrap_s, wrap_t), channel);
}

