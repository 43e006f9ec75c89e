"""UsdGeom.Camera -> Camera, and the default camera that frames a scene without one.

Camera fields from USD (UsdGeomCamera; lengths converted to metres with the stage's metersPerUnit):

- vertical_fov = 2 atan(verticalAperture / (2 focalLength)), aspect = horizontalAperture /
  verticalAperture (focal length and apertures share one unit, so only their ratios matter);
- near, far = clippingRange; focus_distance = focusDistance; f_stop = fStop;
- exposure, exposure_iso, exposure_time, exposure_f_stop, exposure_responsivity = ``exposure``,
  ``exposure:iso``, ``exposure:time``, ``exposure:fStop``, ``exposure:responsivity`` (USD 24.08+;
  the Camera defaults where this USD has no such attribute); exposure_authored = any of them is
  authored, and then the camera's Tonemap is in ``exposure_mode = "camera"`` unless the prim says
  otherwise (:func:`honour_camera_exposure`; other cameras are exposed automatically).

Orthographic projection is not supported yet: drawn in perspective, with one warning.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

import numpy as np
from pxr import UsdGeom

from engine.components.effects import Tonemap
from engine.components.render import Camera
from engine.scene import read
from engine.scene.problems import Problems
from engine.scene.xform import matrix_to_quat

#: Direction from the scene's centre toward the default camera: in front (+Z), a little above.
DEFAULT_VIEW = (0.0, 0.35, 1.0)


def read_camera(prim: Any, time: Any, meters_per_unit: float, problems: Problems) -> Camera:
    """The Camera of UsdGeom.Camera `prim` at `time`."""
    usd = UsdGeom.Camera(prim)
    path = str(prim.GetPath())
    projection = read.token(usd.GetProjectionAttr(), time, problems, "perspective")
    if projection != UsdGeom.Tokens.perspective:
        problems.warn(
            f"{path}.projection = {projection!r} is not supported yet; drawing it in perspective",
            path,
            f"{projection} camera",
        )
    focal = read.number(usd.GetFocalLengthAttr(), time, problems, 50.0)
    h_aperture = read.number(usd.GetHorizontalApertureAttr(), time, problems, 20.955)
    v_aperture = read.number(usd.GetVerticalApertureAttr(), time, problems, 15.2908)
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
    near, far = (c * meters_per_unit for c in read.vector(usd.GetClippingRangeAttr(), time, problems, (1.0, 1e6)))
    if 0.0 < near < far < math.inf:
        result.near, result.far = near, far
    else:
        problems.warn(
            f"{path}.clippingRange = ({near:g}, {far:g}) m needs 0 < near < far; "
            f"using ({result.near:g}, {result.far:g})",
            path,
        )
    result.f_stop = read.number(prim.GetAttribute("fStop"), time, problems, result.f_stop, ge=0)
    result.focus_distance = read.number(prim.GetAttribute("focusDistance"), time, problems, 0.0, ge=0) * meters_per_unit
    # Exposure (UsdGeomCamera: EV of compensation, ISO, seconds, f-number, responsivity): the
    # ranges keep the linear scale finite and not negative, as the tonemap pass multiplies by it.
    def exposure(name: str, default: float, ge: float | None = None, gt: float | None = None,
                 le: float | None = None) -> float:
        return read.number(prim.GetAttribute(name), time, problems, default, ge=ge, gt=gt, le=le)

    result.exposure = exposure("exposure", result.exposure, ge=-64.0, le=64.0)
    result.exposure_iso = exposure("exposure:iso", result.exposure_iso, ge=0.0, le=1e7)
    result.exposure_time = exposure("exposure:time", result.exposure_time, ge=0.0, le=1e6)
    result.exposure_f_stop = exposure("exposure:fStop", result.exposure_f_stop, gt=0.0, le=1e4)
    result.exposure_responsivity = exposure("exposure:responsivity", result.exposure_responsivity, ge=0.0, le=1e7)
    result.exposure_authored = any(prim.GetAttribute(name).HasAuthoredValue() for name in EXPOSURE_ATTRIBUTES)
    return result


#: UsdGeomCamera's exposure attributes: a camera that authors any of them is exposed by them.
EXPOSURE_ATTRIBUTES = ("exposure", "exposure:iso", "exposure:time", "exposure:fStop", "exposure:responsivity")
#: The ``engine:`` name (after the prefix) that picks the exposure mode on a camera prim.
EXPOSURE_MODE = "tonemap:exposure_mode"


def honour_camera_exposure(camera: Camera, settings: list[Any], authored: Collection[str]) -> None:
    """Expose a camera that authors USD exposure attributes by them: its Tonemap in `settings` gets
    ``exposure_mode = "camera"``, unless the prim authors ``engine:tonemap:exposure_mode`` (its
    ``engine:`` names after the prefix are `authored`). Every other camera keeps the default,
    ``auto``, so that a scene whose lights are in physical units (a 50,000 lux sun) is exposed for."""
    if not camera.exposure_authored or EXPOSURE_MODE in authored:
        return
    for component in settings:
        if isinstance(component, Tonemap):
            component.exposure_mode = "camera"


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
