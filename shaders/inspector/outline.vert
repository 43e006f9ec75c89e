#version 430 core
// Inspector, outline: one triangle covering the screen.

void main() {
    // Vertices (-1, -1), (3, -1), (-1, 3): a triangle whose inside covers NDC [-1, 1]^2.
    vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    gl_Position = vec4(p, 0.0, 1.0);
}
