#version 430 core
// G-buffer debug views (compute): one G-buffer value per pixel into the lit HDR target, shown as
// stored (engine/render/gbuffer.py, GBufferPass.show). Sky pixels hold the G-buffer's clear values
// (0), except the depth view, which shows the cleared depth 1, and the motion view, the camera's motion.
//
// Defines: LOCAL_SIZE, VIEW (one of the VIEW_* below, from GBufferPass.views)

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_albedo_roughness;   // RT0
uniform sampler2D u_normal_metallic;    // RT1
uniform sampler2D u_emissive;           // RT2: emissive rgb, material occlusion
uniform sampler2D u_specular;           // RT3: dielectric f0 rgb, clearcoat weight
uniform sampler2D u_coat;               // RT4: clearcoat roughness
uniform sampler2D u_motion;             // RT5: uv motion to the previous frame
uniform vec2 u_motion_scale;            // uv -> the view's units: size / the pixels at which it saturates
uniform sampler2D u_depth;              // depth buffer, 0..1, 1 = nothing drawn
layout(rgba16f, binding = 0) writeonly uniform image2D u_hdr;

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_hdr);
    if (pixel.x >= size.x || pixel.y >= size.y) {
        return;
    }
    float depth = texelFetch(u_depth, pixel, 0).r;
    bool sky = depth >= 1.0;
#if VIEW == VIEW_ALBEDO
    vec3 color = texelFetch(u_albedo_roughness, pixel, 0).rgb;
#elif VIEW == VIEW_NORMAL
    vec3 color = sky ? vec3(0.0) : texelFetch(u_normal_metallic, pixel, 0).xyz * 0.5 + 0.5;
#elif VIEW == VIEW_ROUGHNESS
    vec3 color = vec3(texelFetch(u_albedo_roughness, pixel, 0).a);
#elif VIEW == VIEW_METALLIC
    vec3 color = vec3(texelFetch(u_normal_metallic, pixel, 0).a);
#elif VIEW == VIEW_DEPTH
    vec3 color = vec3(depth);
#elif VIEW == VIEW_OCCLUSION
    vec3 color = sky ? vec3(0.0) : vec3(texelFetch(u_emissive, pixel, 0).a);
#elif VIEW == VIEW_F0
    vec3 color = texelFetch(u_specular, pixel, 0).rgb;
#elif VIEW == VIEW_CLEARCOAT
    vec3 color = vec3(texelFetch(u_specular, pixel, 0).a, texelFetch(u_coat, pixel, 0).r, 0.0);
#elif VIEW == VIEW_MOTION
    vec2 motion = clamp(texelFetch(u_motion, pixel, 0).rg * u_motion_scale, -1.0, 1.0);
    vec3 color = vec3(0.5 + 0.5 * motion, 0.5);
#else
#error "unknown VIEW"
#endif
    imageStore(u_hdr, pixel, vec4(color, 1.0));
}
