// The exposure the frame is displayed with, kept on the GPU by engine/render/exposure.py (the
// exposure pass): the readers (post/tonemap.comp, the bloom's first downsample) include this and
// read EXPOSURE, the linear factor on radiance before the tone curve (compensation included).
//
// Defines: EXPOSURE_BUFFER 1 when the exposure pass published its buffer this frame (bound at
// EXPOSURE_BINDING), else 0: the factor is the uniform u_exposure (engine/render/tonemap.py's
// exposure_scale).
//
// Layout (std430), engine/render/exposure.py's STATE_FLOATS and read_state() follow it:
//   scale   linear factor, 2^(compensation - ev100)
//   ev100   the exposure value the frame is exposed for (auto: adapted over frames)
//   target  auto: this frame's metered EV100, clamped to [min_ev, max_ev]
//   metered the metered EV100 before the clamp (the mean of the histogram's central part)
//   peak    largest bin of this frame's histogram (the debug view scales its bars by it)
//   lo, hi  the histogram bins where the metered part starts and ends (fractional)
//   counts  this frame's histogram (HISTOGRAM_BINS bins over [min_ev, max_ev])

#ifndef EXPOSURE_BINDING
#define EXPOSURE_BINDING 0
#endif

#if EXPOSURE_BUFFER
layout(std430, binding = EXPOSURE_BINDING) readonly buffer ExposureState {
    float exposure_scale;
};
#define EXPOSURE exposure_scale
#else
uniform float u_exposure;  // linear factor on radiance (engine/render/tonemap.py)
#define EXPOSURE u_exposure
#endif
