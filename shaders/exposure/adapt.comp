#version 430 core
// Automatic exposure, second step (compute, one work group): the histogram -> this frame's target
// EV100 -> the adapted exposure, written to the exposure state that post/tonemap.comp reads
// (shaders/exposure/exposure.glsl has the layout). Clears the histogram for the next frame.
//
// Metering (Unreal's and Bevy's histogram method): the darkest u_low_percent of the counted pixels
// and the brightest (1 - u_high_percent) are left out; the target is the mean EV100 of the rest,
// clamped to [u_min_ev, u_max_ev]. No counted pixel: the target is the current exposure (0 EV on
// a first frame), clamped.
//
// Adaptation (Bevy 0.14's auto_exposure.wgsl): toward a brighter target at u_speed_up EV/s, a
// darker one at u_speed_down, slowing down exponentially within u_transition EV of it; it never
// moves more than speed * dt in a frame nor past the target. u_reset (a first frame, a camera
// cut): the target at once. u_adapt 0 (the camera's or manual exposure, written by the CPU):
// only the metering is written, for the histogram view.
//
// Defines: HISTOGRAM_BINS (the work group's size).

layout(local_size_x = HISTOGRAM_BINS) in;

uniform float u_min_ev;
uniform float u_max_ev;
uniform float u_low_percent;
uniform float u_high_percent;
uniform float u_speed_up;       // EV/s
uniform float u_speed_down;     // EV/s
uniform float u_transition;     // EV
uniform float u_dt;             // s
uniform float u_compensation;   // EV (Tonemap.exposure)
uniform int u_reset;
uniform int u_adapt;

layout(std430, binding = 0) buffer Histogram {
    uint bins[HISTOGRAM_BINS];
};

layout(std430, binding = 1) buffer ExposureState {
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

shared uint shared_bins[HISTOGRAM_BINS];

void main() {
    uint index = gl_LocalInvocationIndex;
    uint count = bins[index];
    shared_bins[index] = count;
    counts[index] = count;
    bins[index] = 0u;
    barrier();
    if (index != 0u) {
        return;
    }
    float total = 0.0;
    float largest = 0.0;
    for (int i = 0; i < HISTOGRAM_BINS; ++i) {
        float c = float(shared_bins[i]);
        total += c;
        largest = max(largest, c);
    }
    float low = total * u_low_percent;
    float high = total * u_high_percent;
    float bin_ev = (u_max_ev - u_min_ev) / float(HISTOGRAM_BINS);
    float below = 0.0;  // pixels in the bins before i
    float sum = 0.0;
    float weight = 0.0;
    float first = 0.0;
    float last = 0.0;
    for (int i = 0; i < HISTOGRAM_BINS; ++i) {
        float c = float(shared_bins[i]);
        // The part of this bin's pixels between the low and high ranks.
        float inside = clamp(below + c, low, high) - clamp(below, low, high);
        if (inside > 0.0) {
            if (weight == 0.0) {
                first = float(i);
            }
            last = float(i + 1);
        }
        sum += inside * (u_min_ev + (float(i) + 0.5) * bin_ev);
        weight += inside;
        below += c;
    }
    float current = ev100;
    bool reset = u_reset != 0 || isnan(current) || isinf(current);
    float mean = weight > 0.0 ? sum / weight : (reset ? 0.0 : current);
    float goal = clamp(mean, u_min_ev, u_max_ev);
    metered = mean;
    target = goal;
    peak = largest;
    lo = first;
    hi = last;
    if (u_adapt == 0) {
        return;
    }
    if (reset) {
        current = goal;
    } else {
        float delta = goal - current;
        float step = (delta > 0.0 ? u_speed_up : u_speed_down) * max(u_dt, 0.0);
        // Exponential within the transition distance, linear beyond, never past the target.
        float eased = u_transition > 0.0 ? abs(delta) * step / u_transition : abs(delta);
        current += sign(delta) * min(min(step, eased), abs(delta));
    }
    ev100 = current;
    scale = exp2(u_compensation - current);
}
