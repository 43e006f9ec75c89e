"""Per-camera effect settings: a pass runs for a camera when its settings component is on it.

Each class here is the one place that declares a pass's parameters (STYLE.md 6): the pass module
in engine/render/ reads it and turns its constants into GLSL #defines. Field comments give unit,
default and valid range; `speculum render --set NAME.FIELD=VALUE` sets them by the names in
:data:`EFFECTS`. A camera loaded from USD gets :func:`default_effects`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


@dataclass(slots=True)
class Lighting:
    """The deferred lighting pass (GGX direct light + ambient until image-based light lands).

    ``view`` and ``max_directional_lights`` are compile-time: they reach lighting.comp as #defines
    (a change recompiles the shader once). ``ambient`` and ``ambient_color`` are per-frame uniforms,
    so scripts may animate them without recompiling.
    """

    ambient: float = 0.25
    """Radiance of the uniform ambient sky, linear, relative to white. Default 0.25, range [0, 100]."""
    ambient_color: tuple[float, float, float] = (0.6, 0.7, 0.9)
    """Linear RGB tint of the ambient sky, each in [0, 1]. Default pale blue."""
    view: str = "lit"
    """Debug view: lit, albedo, normal, roughness, metallic, depth. Default lit. The debug views show
    the G-buffer values as stored (normal as n * 0.5 + 0.5, depth as the raw 0..1 depth-buffer value)
    and skip exposure, the tone curve and the sRGB encoding."""
    max_directional_lights: int = 4
    """How many DirectionalLights are shaded (the brightest first are kept), count. Default 4,
    range [1, 64]."""


@dataclass(slots=True)
class Tonemap:
    """Exposure, filmic curve and sRGB encoding of the lit HDR frame into the 8-bit output."""

    exposure: float = 0.0
    """Exposure compensation in stops (EV): the HDR frame is scaled by 2^exposure before the curve.
    Default 0, range [-16, 16]."""
    curve: str = "aces"
    """Tone curve applied after exposure, before the sRGB encoding: ``aces`` (Narkowicz's fit of the
    ACES filmic curve) or ``linear`` (clamp to [0, 1]). Default aces."""


#: settings name (as used by --set and by USD's ``engine:<name>:<field>``) -> settings class
EFFECTS: dict[str, type] = {"lighting": Lighting, "tonemap": Tonemap}


def default_effects() -> list[Any]:
    """The settings components every camera gets unless the scene says otherwise."""
    return [cls() for cls in EFFECTS.values()]


def setting_names() -> list[str]:
    """Every `name.field` that --set accepts, sorted."""
    return sorted(f"{name}.{f.name}" for name, cls in EFFECTS.items() for f in dataclasses.fields(cls))
