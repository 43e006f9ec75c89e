#version 430 core
// Sky pass, vertex stage: one triangle covering the screen, on the far plane (window depth 1), so
// that the depth test against the G-buffer's depth keeps exactly the pixels where nothing was drawn.

out vec2 v_ndc;

void main() {
    // Vertices (-1, -1), (3, -1), (-1, 3): a triangle whose inside covers NDC [-1, 1]^2.
    vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    v_ndc = p;
    gl_Position = vec4(p, 1.0, 1.0);
}
