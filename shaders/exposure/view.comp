#version 430 core
// The ``histogram`` debug view (compute): this frame's luminance histogram drawn over the lit
// frame, in a panel along the bottom, as the tone mapping will show it (each colour is divided by
// the exposure so that it comes out at the same brightness whatever the frame's exposure).
//
// The bars span [min_ev, max_ev] left to right (EV100, shaders/exposure/histogram.comp), heights
// log(1 + count) relative to the largest bin's; the metered part (between the low and high percentiles) is white,
// the rest grey. Vertical lines: the target EV100 (orange) and the EV100 the frame is exposed
// for (green); ticks every 2 EV (every 10 EV longer).
//
// Defines: HISTOGRAM_BINS.

layout(local_size_x = LOCAL_SIZE, local_size_y = LOCAL_SIZE) in;

layout(rgba16f, binding = 0) uniform image2D u_hdr;
uniform float u_min_ev;
uniform float u_max_ev;
uniform ivec4 u_panel;  // x, y (bottom-left, GL rows), width, height in pixels

layout(std430, binding = 0) readonly buffer ExposureState {
    float scale;
    float ev100;
    float target;
    float metered;
    float peak;
    float lo;
    float hi;
    float pad;
    uint counts[HISTOGRAM_BINS];
};

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 local = pixel - u_panel.xy;
    if (any(lessThan(local, ivec2(0))) || any(greaterThanEqual(local, u_panel.zw))) {
        return;
    }
    float inv = 1.0 / max(scale, 1e-30);
    float u = (float(local.x) + 0.5) / float(u_panel.z);
    float v = (float(local.y) + 0.5) / float(u_panel.w);
    float bin = u * float(HISTOGRAM_BINS);
    int i = clamp(int(bin), 0, HISTOGRAM_BINS - 1);
    // Bar heights on a log scale (one bin often holds a large flat surface), relative to the largest.
    float height = peak > 0.0 ? log(1.0 + float(counts[i])) / log(1.0 + peak) : 0.0;
    float ev = mix(u_min_ev, u_max_ev, u);
    float px_ev = (u_max_ev - u_min_ev) / float(u_panel.z);  // EV per pixel
    // Background: the frame darkened to a quarter, so the bars stand out.
    vec3 display = imageLoad(u_hdr, pixel).rgb * 0.25 * scale;
    if (v <= height) {
        bool metered_bin = bin >= lo && bin < hi;
        display = metered_bin ? vec3(0.9) : vec3(0.25);
    }
    if (abs(ev - 10.0 * round(ev / 10.0)) < 0.5 * px_ev && v < 0.12) {
        display = vec3(0.6);
    } else if (abs(ev - 2.0 * round(ev / 2.0)) < 0.5 * px_ev && v < 0.05) {
        display = vec3(0.6);
    }
    if (abs(ev - target) < px_ev) {
        display = vec3(1.0, 0.35, 0.0);
    }
    if (abs(ev - ev100) < px_ev) {
        display = vec3(0.0, 1.0, 0.2);
    }
    // The tone curve maps about 0.8 to white; divide by the exposure it will apply.
    imageStore(u_hdr, pixel, vec4(display * inv, 1.0));
}
