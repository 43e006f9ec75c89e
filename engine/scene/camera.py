"""UsdGeom.Camera -> Camera, and the default camera that frames a scene without one.

Camera fields from USD (UsdGeomCamera; lengths converted to metres with the stage's metersPerUnit):

- vertical_fov = 2 atan(verticalAperture / (2 focalLength)), aspect = horizontalAperture /
  verticalAperture (focal length and apertures share one unit, so only their ratios matter);
- near, far = clippingRange; focus_distance = focusDistance; f_stop = fStop;
- exposure, exposure_iso, exposure_time, exposure_f_stop, exposure_responsivity = ``exposure``,
  ``exposure:iso``, ``exposure:time``, ``exposure:fStop``, ``exposure:responsivity`` (USD 24.08+;
  the Camera defaults where this USD has no such attribute).

Orthographic projection is not supported yet: drawn in perspective, with one warning.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pxr import UsdGeom

from engine.components.render import Camera
from engine.scene.problems import Problems
from engine.scene.xform import matrix_to_quat

#: Direction from the scene's centre toward the default camera: in front (+Z), a little above.
DEFAULT_VIEW = (0.0, 0.35, 1.0)


def read_camera(prim: Any, time: Any, meters_per_unit: float, problems: Problems) -> Camera:
    """The Camera of UsdGeom.Camera `prim` at `time`."""
    usd = UsdGeom.Camera(prim)
    path = str(prim.GetPath())
    projection = usd.GetProjectionAttr().Get(time)
    if projection != UsdGeom.Tokens.perspective:
        problems.warn(
            f"{path}.projection = {projection!r} is not supported yet; drawing it in perspective",
            path,
            f"{projection} camera",
        )
    focal = float(usd.GetFocalLengthAttr().Get(time))
    h_aperture = float(usd.GetHorizontalApertureAttr().Get(time))
    v_aperture = float(usd.GetVerticalApertureAttr().Get(time))
    result = Camera()
    if focal > 0.0 and v_aperture > 0.0 and h_aperture > 0.0:
        result.vertical_fov = 2.0 * math.atan(v_aperture / (2.0 * focal))
        result.aspect = h_aperture / v_aperture
    else:
        problems.warn(
            f"{path}: focalLength = {focal:g}, horizontalAperture = {h_aperture:g}, "
            f"verticalAperture = {v_aperture:g} must all be positive; using the default field of view",
            path,
        )
    near, far = (float(c) * meters_per_unit for c in usd.GetClippingRangeAttr().Get(time))
    if 0.0 < near < far:
        result.near, result.far = near, far
    else:
        problems.warn(
            f"{path}.clippingRange = ({near:g}, {far:g}) m needs 0 < near < far; "
            f"using ({result.near:g}, {result.far:g})",
            path,
        )
    result.f_stop = max(0.0, _float(prim, "fStop", time, result.f_stop))
    result.focus_distance = max(0.0, _float(prim, "focusDistance", time, 0.0) * meters_per_unit)
    result.exposure = _float(prim, "exposure", time, result.exposure)
    result.exposure_iso = _float(prim, "exposure:iso", time, result.exposure_iso)
    result.exposure_time = _float(prim, "exposure:time", time, result.exposure_time)
    result.exposure_f_stop = _float(prim, "exposure:fStop", time, result.exposure_f_stop)
    result.exposure_responsivity = _float(prim, "exposure:responsivity", time, result.exposure_responsivity)
    return result


def _float(prim: Any, name: str, time: Any, default: float) -> float:
    attr = prim.GetAttribute(name)
    value = attr.Get(time) if attr else None
    return default if value is None else float(value)


def framing_camera(lower: np.ndarray, upper: np.ndarray) -> tuple[Camera, tuple[float, float, float], Any]:
    """(Camera, position, rotation quaternion (w, x, y, z)) of a camera that sees the whole box
    [lower, upper] (world space, metres): looking at its centre from :data:`DEFAULT_VIEW`, at the
    distance where the box's bounding sphere fits the default vertical field of view."""
    camera = Camera()
    center = (lower + upper) / 2.0
    radius = max(float(np.linalg.norm(upper - lower)) / 2.0, 1e-3)
    distance = radius / math.sin(camera.vertical_fov / 2.0)
    view = np.asarray(DEFAULT_VIEW) / np.linalg.norm(DEFAULT_VIEW)
    eye = center + view * distance
    camera.near = max((distance - radius) * 0.5, radius * 1e-3)
    camera.far = distance + 2.0 * radius
    z = view  # cameras look down their local -Z
    x = np.cross((0.0, 1.0, 0.0), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rotation = matrix_to_quat(np.stack([x, y, z], axis=1))
    return camera, (float(eye[0]), float(eye[1]), float(eye[2])), rotation
