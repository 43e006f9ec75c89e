// Camera helpers: going back from a depth-buffer sample to the point it saw.

// World-space position of the surface at texture coordinate `uv` (0..1, origin at the bottom left,
// as GL textures) whose depth-buffer value is `depth` (0..1, the default glDepthRange), given the
// inverse of projection * view (given the inverse projection alone: the view-space position).
// NDC z is depth * 2 - 1 (OpenGL's [-1, 1] clip convention).
vec3 world_position_from_depth(vec2 uv, float depth, mat4 inverse_view_projection) {
    vec4 ndc = vec4(uv * 2.0 - 1.0, depth * 2.0 - 1.0, 1.0);
    vec4 world = inverse_view_projection * ndc;
    return world.xyz / world.w;
}

// Texture coordinate of the centre of pixel `pixel` in an image of `size` pixels.
vec2 pixel_center_uv(ivec2 pixel, ivec2 size) {
    return (vec2(pixel) + 0.5) / vec2(size);
}
