"""UsdLux -> light components: DistantLight -> DirectionalLight, DomeLight -> Environment.

- DistantLight: ``color`` (times the blackbody tint when ``enableColorTemperature``),
  ``intensity * 2^exposure`` as the illuminance, ``angle`` (degrees).
- DomeLight and DomeLight_1: an :class:`Environment` with ``intensity * 2^exposure``, ``color``, and
  the lat-long image of ``inputs:texture:file`` decoded into World.textures (HDR files as float32;
  an 8-bit image is converted to linear float32 too, keyed ``<file>#linear`` when the file is also
  read as an 8-bit material texture). The image's orientation is OpenEXR's lat-long convention
  that UsdLux specifies: the top row is the pole along the entity's +Y, longitude 0 (the image's
  centre column) looks along +Z, longitude +pi/2 along +X. DomeLight's pole is its +Y; DomeLight_1's
  ``poleAxis`` (``scene``: the stage's up axis, ``Y``, ``Z``) may put it on +Z, in which case
  :func:`dome_pole_rotation` gives the rotation the loader adds to the entity so that its +Y is the pole.
  ``texture:format`` other than ``latlong`` / ``automatic`` is not supported (one warning; the
  dome's colour is used untextured). The image is any asset USD's resolver opens (a file, an entry
  of a .usdz package: engine/scene/textures.py).
- Several DomeLights: one environment is drawn (:class:`DomeChoice`), the first visible one in
  composition (namespace traversal) order that decodes (its texture loads, or it has none); the
  others make no Environment (skipped as UNUSED_DOME, which ``speculum check`` lists) and one
  warning names them. The ones tried before it that failed are reported as their textures are.
- SphereLight, RectLight, DiskLight, CylinderLight: a :class:`LocalLight` (its docstring gives
  the frames and units): ``color`` (and colour temperature), ``intensity * 2^exposure``,
  ``normalize``, the sizes, ``treatAsPoint`` / ``treatAsLine``, UsdLux's ``diffuse`` and
  ``specular`` multipliers, and with ShapingAPI the cone (angle, softness), focus, focus tint and an
  IES profile (``shaping:ies:file``, read by :func:`read_ies`; ``ies:normalize`` scales it to keep
  the light's power). A RectLight's ``texture:file`` tints it by its mean colour (one warning: the
  texture is not drawn across the rectangle). ``engine:light:shadows`` (bool) and
  ``engine:light:range`` (metres) are the engine's own controls.
- Every other light type (PortalLight, mesh and geometry lights...): one warning per type, no
  component.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdLux

from engine.components.render import DirectionalLight, Environment, LocalLight, TextureData
from engine.scene import read
from engine.scene.problems import Problems
from engine.scene.textures import Textures

#: Largest light exposure accepted, stops: 2^64 times any intensity is beyond half floats already.
MAX_EXPOSURE = 64.0
#: Colour temperatures accepted, kelvin (UsdLux.BlackbodyTemperatureAsRgb clamps to 1000-10000 K).
TEMPERATURE_RANGE = (1.0, 1e6)


def _color(light: Any, time: Any, problems: Problems) -> tuple[float, float, float]:
    """``color`` (finite, each >= 0) times the blackbody tint when ``enableColorTemperature``."""
    color = read.vector(light.GetColorAttr(), time, problems, read.fallback(light.GetColorAttr(), (1, 1, 1)), ge=0)
    if read.flag(light.GetEnableColorTemperatureAttr(), time, problems, False):
        attr = light.GetColorTemperatureAttr()
        low, high = TEMPERATURE_RANGE
        kelvin = read.number(attr, time, problems, read.fallback(attr, 6500.0), ge=low, le=high)
        tint = UsdLux.BlackbodyTemperatureAsRgb(kelvin)  # a finite value only: NaN crashes it
        color = tuple(c * float(k) for c, k in zip(color, tint, strict=True))
    return (color[0], color[1], color[2])


def _intensity(light: Any, time: Any, problems: Problems) -> float:
    """``intensity * 2^exposure``: intensity finite and >= 0, exposure within MAX_EXPOSURE stops."""
    intensity_attr, exposure_attr = light.GetIntensityAttr(), light.GetExposureAttr()
    intensity = read.number(intensity_attr, time, problems, read.fallback(intensity_attr, 1.0), ge=0)
    exposure = read.number(exposure_attr, time, problems, 0.0, ge=-MAX_EXPOSURE, le=MAX_EXPOSURE)
    return intensity * 2.0**exposure


def distant_light(prim: Any, time: Any, problems: Problems) -> DirectionalLight:
    """The DirectionalLight of UsdLux.DistantLight `prim`."""
    light = UsdLux.DistantLight(prim)
    if not light.GetIntensityAttr().HasAuthoredValue():
        path = str(prim.GetPath())
        problems.warn(
            f"{path}.inputs:intensity is not authored; using UsdLux's fallback "
            f"{read.fallback(light.GetIntensityAttr(), 50000.0):g} (sunlight in lux), far brighter than the "
            "engine's default scale of about 3: the automatic exposure (tonemap.exposure_mode=auto, the "
            "default) exposes for it; with a camera or manual exposure, author an intensity or expose for it "
            "(e.g. --set tonemap.exposure_mode=manual --set tonemap.ev100=15)",
            path,
        )
    angle = read.number(light.GetAngleAttr(), time, problems, read.fallback(light.GetAngleAttr(), 0.53), ge=0, le=180)
    return DirectionalLight(color=_color(light, time, problems), illuminance=_intensity(light, time, problems),
                            angle=angle)


def is_dome(prim: Any) -> bool:
    return bool(prim.IsA(UsdLux.DomeLight) or prim.IsA(UsdLux.DomeLight_1))


def dome_light(prim: Any, time: Any, textures: Textures, problems: Problems) -> Environment:
    """The Environment of a DomeLight / DomeLight_1 `prim` (see the module docstring)."""
    light = UsdLux.DomeLight(prim) if prim.IsA(UsdLux.DomeLight) else UsdLux.DomeLight_1(prim)
    path = str(prim.GetPath())
    environment = Environment(color=_color(light, time, problems), intensity=_intensity(light, time, problems))
    attr = light.GetTextureFileAttr()
    asset = read.get(attr, time, problems) if attr.HasAuthoredValue() else None
    if not isinstance(asset, Sdf.AssetPath) or not asset.path:
        if asset is not None and asset is not read.MISSING:
            problems.warn(f"{path}.inputs:texture:file = {asset!r}: expected an asset path; the dome is untextured",
                          path)
        return environment
    texture_format = read.token(light.GetTextureFormatAttr(), time, problems, "automatic")
    if texture_format not in ("latlong", "automatic"):
        problems.warn(
            f"{path}.inputs:texture:format = {texture_format!r}: only latlong images are supported; "
            "the dome is drawn untextured in its colour",
            path,
            f"DomeLight texture:format {texture_format}",
        )
        return environment
    if asset.resolvedPath:  # a file, or ``/a/b.usdz[sky.exr]`` inside a package: read through Ar
        file = str(asset.resolvedPath)
    else:
        stack = attr.GetPropertyStack(time)
        file = str(stack[0].layer.ComputeAbsolutePath(asset.path)) if stack else str(Path(asset.path).absolute())
    key = textures.get(file, f"{path}.inputs:texture:file")
    environment.texture = _linear(textures, key)
    return environment


#: Why a DomeLight made no Environment when another one is the environment (Problems.skip).
UNUSED_DOME = "DomeLight not used: another one is the environment"


class DomeChoice:
    """Which DomeLight of `stage` is the environment (see the module docstring); decided the first
    time a dome is converted, from all the stage's domes, so that a load and a reload that converts
    only some prims agree."""

    def __init__(self, stage: Any, time: Any, textures: Textures, problems: Problems) -> None:
        self.stage = stage
        self.time = time
        self.textures = textures
        self.problems = problems
        #: Prim path of the dome that is the environment, once decided.
        self.chosen: str | None = None
        #: Prim paths of the domes that are not, in composition order.
        self.unused: list[str] = []
        self._made: dict[str, Environment] = {}
        self._decided = False

    def environment(self, prim: Any) -> Environment | None:
        """The Environment of visible dome `prim`, or None (recorded as skipped) when another dome
        is the environment."""
        path = str(prim.GetPath())
        if not self._decided:
            self._decide(prim)
        if path != self.chosen:
            self.problems.skip(path, UNUSED_DOME)
            return None
        made = self._made.get(path)
        return made if made is not None else dome_light(prim, self.time, self.textures, self.problems)

    def _decide(self, met: Any) -> None:
        self._decided = True
        domes = visible_domes(self.stage, self.time)
        if all(d.GetPath() != met.GetPath() for d in domes):  # the walk reached one the scan did not
            domes = sorted([*domes, met], key=_namespace_order)
        failed: list[str] = []
        for dome in domes:
            path = str(dome.GetPath())
            environment = dome_light(dome, self.time, self.textures, self.problems)
            self._made[path] = environment
            if _decodes(dome, environment, self.textures, self.time):
                self.chosen = path
                break
            failed.append(path)
        if self.chosen is None:
            self.chosen = str(domes[0].GetPath())
            why = "the first in composition order (none of them decodes)"
        elif failed:
            why = f"the first in composition order that decodes ({', '.join(failed)} did not)"
        else:
            why = "the first in composition order"
        self.unused = [str(d.GetPath()) for d in domes if str(d.GetPath()) != self.chosen]
        if self.unused:
            self.problems.warn(
                f"{self.chosen}: the stage has {len(domes)} DomeLights and one environment is drawn: this one, "
                f"{why}; not used: {', '.join(self.unused)}",
                self.chosen,
                "several DomeLights",
            )


def visible_domes(stage: Any, time: Any) -> list[Any]:
    """The DomeLight / DomeLight_1 prims of `stage` the loader converts (active, defined, not
    abstract, instance proxies included; visible, purpose neither guide nor proxy), in composition
    (namespace traversal) order."""
    lights = UsdLux.LightListAPI(stage.GetPseudoRoot()).ComputeLightList(UsdLux.LightListAPI.ComputeModeIgnoreCache)
    domes = []
    for path in lights:
        prim = stage.GetPrimAtPath(path)
        if not prim or not is_dome(prim):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible or imageable.ComputePurpose() in (
            UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy
        ):
            continue
        domes.append(prim)
    return sorted(domes, key=_namespace_order)


_ALL_CHILDREN = Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)


def _namespace_order(prim: Any) -> tuple[int, ...]:
    """Where `prim` comes in a depth-first walk of its stage: its index among its parent's children
    (composed order, instance proxies included), for each ancestor from the root."""
    indices: list[int] = []
    while not prim.IsPseudoRoot():
        parent = prim.GetParent()
        names = list(parent.GetFilteredChildrenNames(_ALL_CHILDREN))
        indices.append(names.index(prim.GetName()) if prim.GetName() in names else len(names))
        prim = parent
    return tuple(reversed(indices))


def _decodes(prim: Any, environment: Environment, textures: Textures, time: Any) -> bool:
    """Whether dome `prim`'s Environment is what it authored: untextured because it names no
    texture, or with its texture decoded (not a checker for a missing or unreadable file, nor
    untextured for an unsupported format)."""
    if environment.texture is not None:
        return not textures.failed(environment.texture)
    light = UsdLux.DomeLight(prim) if prim.IsA(UsdLux.DomeLight) else UsdLux.DomeLight_1(prim)
    attr = light.GetTextureFileAttr()
    asset = read.get(attr, time, Problems()) if attr.HasAuthoredValue() else None  # read (and warned) before
    return not (isinstance(asset, Sdf.AssetPath) and asset.path)


def _linear(textures: Textures, key: str) -> str:
    """Key of a float32 linear copy of texture `key` (the key itself when it is float already)."""
    data = textures.world.textures[key]
    if data.pixels.dtype == np.float32 or textures.failed(key):
        return key
    pixels = data.pixels.astype(np.float32) / 255.0
    if data.srgb:
        rgb = pixels[..., :3]
        pixels[..., :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)  # IEC 61966-2-1
    linear_key = f"{key}#linear"
    textures.world.textures[linear_key] = TextureData(pixels=pixels, srgb=False)
    return linear_key


def dome_pole_rotation(prim: Any, up_axis: str, time: Any) -> np.ndarray | None:
    """(4, 4) rotation to append to a DomeLight_1's local matrix when its pole is +Z (poleAxis Z,
    or scene on a Z-up stage), so that the entity's +Y is the pole; None when no turn is needed.
    Turning +90 degrees about X takes +Y to +Z."""
    if not prim.IsA(UsdLux.DomeLight_1):
        return None
    pole = str(read.get(UsdLux.DomeLight_1(prim).GetPoleAxisAttr(), time, Problems()))
    if pole == "Z" or (pole == "scene" and up_axis == "Z"):
        turn = np.eye(4)
        turn[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
        return turn
    return None


#: UsdLux type name -> LocalLight.shape.
LOCAL_TYPES = {"SphereLight": "sphere", "RectLight": "rect", "DiskLight": "disk", "CylinderLight": "cylinder"}
#: Samples of an IES profile, evenly spaced from 0 (the light's -Z) to 180 degrees.
IES_SAMPLES = 32
#: Largest light size accepted, in the prim's units (beyond, it is no longer a local light).
MAX_SIZE = 1e6


def is_local(prim: Any) -> bool:
    return str(prim.GetTypeName()) in LOCAL_TYPES


def local_light(prim: Any, time: Any, textures: Textures, problems: Problems) -> LocalLight:
    """The LocalLight of a SphereLight, RectLight, DiskLight or CylinderLight `prim`."""
    shape = LOCAL_TYPES[str(prim.GetTypeName())]
    api = UsdLux.LightAPI(prim)
    path = str(prim.GetPath())

    def size(name: str, default: float) -> float:
        attr = prim.GetAttribute(name)
        return read.number(attr, time, problems, read.fallback(attr, default), ge=0, le=MAX_SIZE)

    light = LocalLight(shape=shape, color=_color(api, time, problems), intensity=_intensity(api, time, problems))
    light.normalize = read.flag(api.GetNormalizeAttr(), time, problems, False)
    light.diffuse = read.number(api.GetDiffuseAttr(), time, problems, 1.0, ge=0, le=1e6)
    light.specular = read.number(api.GetSpecularAttr(), time, problems, 1.0, ge=0, le=1e6)
    if shape in ("sphere", "disk", "cylinder"):
        light.radius = size("inputs:radius", 0.5)
    if shape == "rect":
        light.width, light.height = size("inputs:width", 1.0), size("inputs:height", 1.0)
        light.color = _rect_texture(prim, time, textures, problems, light.color)
    if shape == "cylinder":
        light.length = size("inputs:length", 1.0)
    if shape in ("sphere", "cylinder"):
        name = "treatAsPoint" if shape == "sphere" else "treatAsLine"
        light.point = read.flag(prim.GetAttribute(name), time, problems, False)
    if prim.HasAPI(UsdLux.ShapingAPI):
        shaping = UsdLux.ShapingAPI(prim)
        light.shaping = True
        light.cone_angle = read.number(shaping.GetShapingConeAngleAttr(), time, problems, 90.0, ge=0, le=180)
        light.cone_softness = read.number(shaping.GetShapingConeSoftnessAttr(), time, problems, 0.0, ge=0, le=1e3)
        light.focus = read.number(shaping.GetShapingFocusAttr(), time, problems, 0.0, ge=-1e3, le=1e3)
        light.focus_tint = _tuple3(read.vector(shaping.GetShapingFocusTintAttr(), time, problems, (0, 0, 0), ge=0))
        light.ies = _ies(shaping, time, problems, path)
    light.shadows = _engine_flag(prim, "shadows", time, problems)
    light.range = _engine_range(prim, time, problems)
    return light


def _tuple3(values: tuple[float, ...]) -> tuple[float, float, float]:
    return (values[0], values[1], values[2])


def _engine_flag(prim: Any, name: str, time: Any, problems: Problems) -> bool | None:
    for prefix in ("engine:light:", "userProperties:engine:light:"):
        attr = prim.GetAttribute(prefix + name)
        if attr and attr.HasAuthoredValue():
            value = read.get(attr, time, problems)
            if isinstance(value, bool):
                return value
            read.flag(attr, time, problems, False)  # the warning
            return None
    return None


def _engine_range(prim: Any, time: Any, problems: Problems) -> float | None:
    for prefix in ("engine:light:", "userProperties:engine:light:"):
        attr = prim.GetAttribute(prefix + "range")
        if attr and attr.HasAuthoredValue():
            value = read.number(attr, time, problems, -1.0, gt=0, le=1e7)
            return value if value > 0 else None
    return None


def _rect_texture(prim: Any, time: Any, textures: Textures, problems: Problems,
                  color: tuple[float, float, float]) -> tuple[float, float, float]:
    """`color` times the mean linear colour of a RectLight's ``inputs:texture:file``, if any."""
    attr = prim.GetAttribute("inputs:texture:file")
    asset = read.get(attr, time, problems) if attr and attr.HasAuthoredValue() else None
    if not isinstance(asset, Sdf.AssetPath) or not asset.path:
        return color
    path = str(prim.GetPath())
    file = Path(asset.resolvedPath) if asset.resolvedPath else Path(asset.path).absolute()
    key = _linear(textures, textures.get(file, f"{path}.inputs:texture:file"))
    if textures.failed(key.split("#")[0]):
        return color
    pixels = np.asarray(textures.world.textures[key].pixels, dtype=np.float64)
    mean = pixels.reshape(-1, pixels.shape[-1]).mean(axis=0)
    rgb = mean[:3] if mean.size >= 3 else np.repeat(mean[:1], 3)
    problems.once(("rect texture",), f"{path}.inputs:texture:file: a RectLight's texture tints it by its mean "
                  "colour; it is not drawn across the rectangle (this is the first such light)", path,
                  "RectLight texture")
    return (color[0] * float(rgb[0]), color[1] * float(rgb[1]), color[2] * float(rgb[2]))


def _ies(shaping: Any, time: Any, problems: Problems, path: str) -> tuple[float, ...] | None:
    attr = shaping.GetShapingIesFileAttr()
    asset = read.get(attr, time, problems) if attr.HasAuthoredValue() else None
    if not isinstance(asset, Sdf.AssetPath) or not asset.path:
        return None
    file = Path(asset.resolvedPath) if asset.resolvedPath else Path(asset.path).absolute()
    normalize = read.flag(shaping.GetShapingIesNormalizeAttr(), time, problems, False)
    scale = read.number(shaping.GetShapingIesAngleScaleAttr(), time, problems, 0.0, ge=-1.0, le=1e3)
    try:
        return read_ies(file, normalize, scale)
    except (OSError, ValueError) as error:
        problems.warn(f"{path}.inputs:shaping:ies:file: cannot read IES profile {file} ({error}); the light "
                      "is drawn without it", path)
        return None


def read_ies(path: Path, normalize: bool = False, angle_scale: float = 0.0) -> tuple[float, ...]:
    """The profile of an IES LM-63 photometry file: IES_SAMPLES values of relative luminous
    intensity at angles 0..180 degrees off the light's -Z (the file's vertical angles, 0 = nadir),
    averaged over the horizontal angles (a profile symmetric about the axis), the largest 1 -- or,
    with `normalize`, scaled so that its mean over the sphere is 1 (the light keeps its power).
    `angle_scale` (UsdLux ``ies:angleScale``) stretches the angles by ``1 + angle_scale``."""
    text = path.read_text(encoding="latin-1")
    lines = text.splitlines()
    tilt = next((i for i, line in enumerate(lines) if line.strip().upper().startswith("TILT")), None)
    if tilt is None:
        raise ValueError("no TILT line: not an IES LM-63 file")
    if lines[tilt].split("=", 1)[-1].strip().upper() != "NONE":
        raise ValueError("TILT other than NONE is not supported")
    numbers = [float(v) for v in " ".join(lines[tilt + 1 :]).replace(",", " ").split()]
    if len(numbers) < 13:
        raise ValueError("truncated header")
    v_count, h_count = int(numbers[3]), int(numbers[4])
    start = 13
    if v_count < 2 or h_count < 1 or len(numbers) < start + v_count + h_count + v_count * h_count:
        raise ValueError(f"{v_count} vertical and {h_count} horizontal angles do not match the values given")
    vertical = np.asarray(numbers[start : start + v_count])
    values = np.asarray(numbers[start + v_count + h_count : start + v_count + h_count + v_count * h_count])
    candela = values.reshape(h_count, v_count).mean(axis=0)
    if not (np.all(np.isfinite(candela)) and np.all(np.isfinite(vertical)) and np.all(np.diff(vertical) > 0)):
        raise ValueError("the angles must increase and the values be finite")
    angles = np.linspace(0.0, 180.0, IES_SAMPLES) / (1.0 + angle_scale) if angle_scale > -1.0 else np.zeros(IES_SAMPLES)
    profile = np.interp(angles, vertical, np.maximum(candela, 0.0), left=float(candela[0]), right=0.0)
    if normalize:  # the mean over the sphere of the profile as the shader interpolates it
        fine = np.linspace(0.0, 180.0, 64 * IES_SAMPLES + 1)
        theta = np.radians(fine)
        values = np.interp(fine, np.linspace(0.0, 180.0, IES_SAMPLES), profile)
        mean = float(np.trapezoid(values * np.sin(theta), theta) / 2.0)
        if mean <= 0.0:
            raise ValueError("the profile emits nothing")
        profile = profile / mean
    else:
        peak = float(profile.max())
        if peak <= 0.0:
            raise ValueError("the profile emits nothing")
        profile = profile / peak
    return tuple(float(v) for v in profile)


def other_light(prim: Any, problems: Problems) -> None:
    """One warning per light type the engine does not support."""
    type_name = str(prim.GetTypeName()) or "LightAPI"
    problems.once(
        ("light", type_name),
        f"{prim.GetPath()}: {type_name} lights are not supported yet; no light made for them (this is the first one)",
        str(prim.GetPath()),
        type_name,
    )
