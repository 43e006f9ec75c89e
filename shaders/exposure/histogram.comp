#version 430 core
// Luminance histogram of the lit HDR frame (compute), the first step of the automatic exposure
// (engine/render/exposure.py). Each work group of HISTOGRAM_BINS invocations (16 x 16 pixels)
// counts its pixels in shared memory with atomics, then adds its non-empty bins to the global
// histogram (the layout of Bevy's auto_exposure.wgsl and of Unreal's histogram pass).
//
// A pixel's bin is its exposure value at ISO 100, EV100 = log2(L * S / K) with S = 100 and the
// reflected-light meter constant K = 12.5 (Lagarde & de Rousiers 2014, "Moving Frostbite to PBR",
// section 5.1: the EV100 a camera meter would pick to expose luminance L as middle grey), over
// [u_min_ev, u_max_ev] in HISTOGRAM_BINS bins; darker pixels go to the first bin, brighter to the
// last. Pixels of no light (L = 0, or not finite) are not counted: a black background does not
// brighten the frame.
//
// Defines: HISTOGRAM_BINS (must be 256, the work group's size).

layout(local_size_x = 16, local_size_y = 16) in;

uniform sampler2D u_hdr;        // linear RGB radiance, nearest texel
uniform float u_min_ev;         // EV100 of the first bin's lower edge
uniform float u_bins_per_ev;    // HISTOGRAM_BINS / (max_ev - min_ev)

layout(std430, binding = 0) buffer Histogram {
    uint bins[HISTOGRAM_BINS];
};

shared uint local_bins[HISTOGRAM_BINS];

// Rec. 709 / sRGB primaries' luminance weights (ITU-R BT.709-6, item 3.2).
const vec3 LUMA = vec3(0.2126, 0.7152, 0.0722);
// log2(S / K) = log2(100 / 12.5) = 3: EV100 = log2(L) + 3.
const float LOG2_S_OVER_K = 3.0;

void main() {
    uint index = gl_LocalInvocationIndex;
    local_bins[index] = 0u;
    barrier();
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = textureSize(u_hdr, 0);
    if (pixel.x < size.x && pixel.y < size.y) {
        float luminance = dot(texelFetch(u_hdr, pixel, 0).rgb, LUMA);
        if (luminance > 0.0) {  // false for NaN too
            float ev = log2(min(luminance, 65504.0)) + LOG2_S_OVER_K;
            int bin = clamp(int(floor((ev - u_min_ev) * u_bins_per_ev)), 0, HISTOGRAM_BINS - 1);
            atomicAdd(local_bins[bin], 1u);
        }
    }
    barrier();
    uint count = local_bins[index];
    if (count != 0u) {
        atomicAdd(bins[index], count);
    }
}
