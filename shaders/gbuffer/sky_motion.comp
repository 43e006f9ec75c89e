#version 430 core
// The camera's motion on the pixels the G-buffer drew nothing on (compute; engine/render/gbuffer.py,
// after the draws, on frames with a previous frame). The sky is infinitely far: a direction moves
// on screen with the camera's rotation only, so the direction a pixel sees is projected by the
// previous view-projection as a direction (w = 0), which drops the camera's translation.
//
// Defines: LOCAL_SIZE  work-group edge in pixels

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

uniform sampler2D u_depth;                    // depth buffer, 0..1, 1 = nothing drawn
layout(rg16f, binding = 0) uniform image2D u_motion;

uniform mat4 u_inverse_view_projection;       // this frame's clip -> world (unjittered)
uniform mat4 u_previous_view_projection;      // the previous frame's world -> clip (unjittered)
uniform vec3 u_camera_position;               // world, metres
uniform vec2 u_jitter;                        // where this frame sampled the pixel, NDC units from its centre

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(u_motion);
    if (pixel.x >= size.x || pixel.y >= size.y || texelFetch(u_depth, pixel, 0).r < 1.0) {
        return;
    }
    vec2 ndc = (vec2(pixel) + 0.5) / vec2(size) * 2.0 - 1.0 + u_jitter;
    vec4 far_point = u_inverse_view_projection * vec4(ndc, 1.0, 1.0);
    vec3 direction = far_point.xyz / far_point.w - u_camera_position;
    vec4 previous = u_previous_view_projection * vec4(direction, 0.0);
    vec2 motion = previous.w > 0.0 ? (previous.xy / previous.w - ndc) * 0.5 : vec2(0.0);
    imageStore(u_motion, pixel, vec4(motion, 0.0, 0.0));
}
