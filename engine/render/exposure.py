"""Exposure pass (compute): the exposure the frame is displayed with, kept on the GPU.

Publishes, in the tone mapping's exposure slot (``tonemap.EXPOSURE``), a storage buffer whose first
float is the linear factor that the tone mapping (engine/render/tonemap.py) and the bloom's first
downsample (engine/render/bloom.py) read: no readback, so no stall. What it holds depends on ``Tonemap.exposure_mode``:

* ``auto`` (the default for a camera that authors no USD exposure, engine/scene/camera.py): two
  compute shaders in shaders/exposure/. ``histogram.comp`` counts the lit HDR frame's pixels by
  their EV100, ``log2(L * 100 / 12.5)`` (Lagarde & de Rousiers 2014, section 5.1: the exposure value
  a reflected-light meter of calibration K = 12.5 picks for luminance L), in
  :data:`HISTOGRAM_BINS` bins over [``AutoExposure.min_ev``, ``max_ev``], with shared-memory atomics.
  ``adapt.comp`` (one work group) leaves out the darkest ``low_percent`` and the brightest
  ``1 - high_percent`` of the pixels, takes the mean EV100 of the rest as the target (clamped to
  [min_ev, max_ev]) and moves the exposure toward it at ``speed_up`` / ``speed_down`` EV per second
  of ``FrameData.dt`` (exponentially within ``transition`` EV of it; Bevy's adaptation). The first
  frame and every cut (``FrameData.cut``, or no previous frame: ``not FrameData.history``, the test
  TAA drops its history on -- a camera cut or teleport, another camera, a resize) take the target
  at once. A sequence render (``speculum render --time START:END``) cuts every frame, so each frame
  is metered alone: no eye adaptation across the shot, but a frame's exposure is the same whichever
  process renders it, and alone (docs/pipeline.md). The factor is ``2^(Tonemap.exposure -
  EV100)``: the same calibration as ``exposure_mode = "manual"`` with ``ev100`` = the metered
  value, so that the mean of the metered part lands at 1/8 before the curve (ACES maps it to about
  0.45 in sRGB);
* ``camera`` and ``manual``: the factor of tonemap.exposure_scale, written by the CPU (four floats,
  only when it changes).

Raw debug views are shown without exposure: the pass does nothing for them. It owns the
``histogram`` view (shaders/exposure/view.comp, drawn after the other passes by the views pass):
the histogram over the lit frame, the metered part white, the target EV100 orange, the exposure the
frame has green; in the camera and manual modes the histogram is metered for the view only.
:meth:`ExposurePass.read_state` reads the state back (tests, tools).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import moderngl
import numpy as np

from engine.components.effects import AutoExposure, Tonemap
from engine.render import lighting
from engine.render.frame import FrameData
from engine.render.passes import Pass, RenderContext, View
from engine.render.tonemap import EXPOSURE, exposure_scale
from engine.render.uniforms import set_uniform

#: Bins of the luminance histogram: the histogram shader's work group has one invocation per bin.
HISTOGRAM_BINS = 256
#: Floats before the histogram in the state buffer (scale, ev100, target, metered, peak, lo, hi, pad).
STATE_FLOATS = 8
HISTOGRAM_SHADER = "exposure/histogram.comp"
ADAPT_SHADER = "exposure/adapt.comp"
VIEW_SHADER = "exposure/view.comp"
#: Work-group edge of histogram.comp (16 x 16 = HISTOGRAM_BINS invocations).
GROUP = 16


@dataclass(frozen=True, slots=True)
class ExposureState:
    """The exposure state read back from the GPU (:meth:`ExposurePass.read_state`).

    scale: linear factor on radiance before the tone curve (compensation included). ev100: the
    exposure value the frame is exposed for. target: this frame's metered EV100, clamped to
    [min_ev, max_ev] (auto mode, or the histogram view). metered: before the clamp. histogram:
    (HISTOGRAM_BINS,) pixel counts over [min_ev, max_ev].
    """

    scale: float
    ev100: float
    target: float
    metered: float
    histogram: np.ndarray


class ExposurePass(Pass):
    """Meters the lit frame and keeps the exposure on the GPU (see the module docstring)."""

    name = "exposure"
    settings = AutoExposure
    reads = (lighting.HDR,)
    writes = (EXPOSURE,)
    views = (
        View("histogram", sky=True, history=True,
             doc="the luminance histogram over the lit frame (EV100), with the target (orange) and "
                 "current (green) exposure"),
    )

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        self._histogram: moderngl.Buffer | None = None
        self._state: moderngl.Buffer | None = None
        #: What the CPU last wrote into the state (camera and manual modes), to write only changes.
        self._written: tuple[float, float] | None = None
        self._fresh = True

    def _buffers(self) -> tuple[moderngl.Buffer, moderngl.Buffer]:
        if self._histogram is None or self._state is None:
            self._histogram = self.ctx.buffer(reserve=HISTOGRAM_BINS * 4)
            self._histogram.clear()
            self._state = self.ctx.buffer(reserve=(STATE_FLOATS + HISTOGRAM_BINS) * 4)
            self._state.clear()
            self._state.write(struct.pack("2f", 1.0, 0.0))
            self._written = None
            self._fresh = True
        return self._histogram, self._state

    def run(self, frame: FrameData) -> None:
        view = self.gpu.view
        if view.raw:
            return
        tonemap = frame.get(Tonemap)
        assert tonemap is not None
        settings: AutoExposure = self.settings_of(frame)
        histogram, state = self._buffers()
        auto = tonemap.exposure_mode == "auto"
        if not auto:
            scale = exposure_scale(tonemap, frame.camera)
            ev100 = float(tonemap.exposure) - math.log2(scale) if scale > 0.0 else math.inf
            if self._written != (scale, ev100):
                state.write(struct.pack("2f", scale, ev100))
                self._written = (scale, ev100)
        if auto or view.name == "histogram":
            self._meter(frame, settings, tonemap, histogram, state, adapt=auto)
            self._written = None
        self.publish(EXPOSURE, state)

    def _meter(
        self,
        frame: FrameData,
        settings: AutoExposure,
        tonemap: Tonemap,
        histogram: moderngl.Buffer,
        state: moderngl.Buffer,
        adapt: bool,
    ) -> None:
        width, height = self.targets.size
        span = float(settings.max_ev) - float(settings.min_ev)
        shader = self.shaders.compute(HISTOGRAM_SHADER, {"HISTOGRAM_BINS": HISTOGRAM_BINS})
        self.targets[lighting.HDR].use(0)
        set_uniform(shader, "u_hdr", 0)
        set_uniform(shader, "u_min_ev", float(settings.min_ev))
        set_uniform(shader, "u_bins_per_ev", HISTOGRAM_BINS / span)
        histogram.bind_to_storage_buffer(0)
        shader.run(math.ceil(width / GROUP), math.ceil(height / GROUP), 1)
        self.ctx.memory_barrier()
        reset = self._fresh or not frame.history  # a cut: what TAA drops its history on
        adapt_shader = self.shaders.compute(ADAPT_SHADER, {"HISTOGRAM_BINS": HISTOGRAM_BINS})
        uniforms = {
            "u_min_ev": float(settings.min_ev),
            "u_max_ev": float(settings.max_ev),
            "u_low_percent": float(settings.low_percent),
            "u_high_percent": float(settings.high_percent),
            "u_speed_up": float(settings.speed_up),
            "u_speed_down": float(settings.speed_down),
            "u_transition": float(settings.transition),
            "u_dt": float(frame.dt),
            "u_compensation": float(tonemap.exposure),
            "u_reset": int(reset),
            "u_adapt": int(adapt),
        }
        for name, value in uniforms.items():
            set_uniform(adapt_shader, name, value)
        histogram.bind_to_storage_buffer(0)
        state.bind_to_storage_buffer(1)
        adapt_shader.run(1, 1, 1)
        self.ctx.memory_barrier()
        if adapt:
            self._fresh = False

    def show(self, frame: FrameData, view: str, out: moderngl.Texture) -> None:
        if view != "histogram" or self._state is None:
            return
        settings: AutoExposure = self.settings_of(frame)
        width, height = out.size
        panel_h = max(8, height // 4)
        panel = (width // 32, height // 32, width - 2 * (width // 32), panel_h)
        self._state.bind_to_storage_buffer(0)
        self.gpu.dispatch(
            self.shaders.compute(VIEW_SHADER, {"HISTOGRAM_BINS": HISTOGRAM_BINS}), out.size,
            images=[(out, True, True, 0)],
            uniforms={"u_min_ev": float(settings.min_ev), "u_max_ev": float(settings.max_ev), "u_panel": panel},
        )

    def read_state(self) -> ExposureState:
        """The exposure state on the GPU (waits for it: for tests and tools, not for frames)."""
        _histogram, state = self._buffers()
        data = state.read()
        floats = np.frombuffer(data, dtype=np.float32, count=STATE_FLOATS)
        counts = np.frombuffer(data, dtype=np.uint32, offset=STATE_FLOATS * 4, count=HISTOGRAM_BINS)
        return ExposureState(float(floats[0]), float(floats[1]), float(floats[2]), float(floats[3]), counts.copy())

    def release(self) -> None:
        for buffer in (self._histogram, self._state):
            if buffer is not None:
                buffer.release()
        self._histogram = self._state = None
