"""Omniverse MDL -> Material: OmniPBR and OmniGlass shaders, by their parameters (the MDL is not compiled).

A Shader with ``info:implementationSource = "sourceAsset"``, ``info:mdl:sourceAsset = @OmniPBR.mdl@``
(or OmniGlass.mdl; ``info:mdl:sourceAsset:subIdentifier`` OmniPBR / OmniGlass), connected to the
material's ``outputs:mdl:surface`` (or its universal ``outputs:surface``), is read by its inputs as
Omniverse documents them (docs.omniverse.nvidia.com, "OmniPBR" and "OmniGlass"), their defaults
where unauthored:

- OmniPBR: ``diffuse_color_constant`` or ``diffuse_texture``, then ``(c + albedo_add) *
  albedo_brightness * diffuse_tint`` (a TextureRef's scale and bias); ``reflection_roughness_constant``
  / ``reflectionroughness_texture`` and ``metallic_constant`` / ``metallic_texture``, each texture
  weighted by its ``*_texture_influence`` (0 by default: the constant; in between: scale and bias);
  ``enable_ORM_texture`` + ``ORM_texture`` (occlusion r, roughness g, metallic b) or ``ao_texture``;
  ``enable_emission``: ``emissive_color`` or ``emissive_color_texture`` times ``emissive_intensity``
  (nits, taken as UsdLux radiance); ``enable_opacity``: ``opacity_constant``, with
  ``enable_opacity_texture`` the ``opacity_texture`` (``opacity_mode`` mono_alpha reads alpha, the
  others red), ``opacity_threshold``; ``normalmap_texture`` scaled by ``bump_factor`` (and
  ``flip_tangent_u/v``); ``specular_level`` (0.5: f0 = 0.04) -> ior.
- OmniGlass: transmission 1, ``glass_color`` / ``glass_color_texture`` as the colour,
  ``glass_ior``, ``frosting_roughness`` (``roughness_texture`` by ``roughness_texture_influence``),
  ``normal_map_texture`` by ``normal_map_strength``, ``enable_opacity`` + ``cutout_opacity`` /
  ``cutout_opacity_texture``.
- Both: ``texture_scale``, ``texture_rotate`` (degrees), ``texture_translate`` -> uv_transform
  (MDL's rotation_translation_scale: scale, rotate, translate, as UsdTransform2d), ``uv_space_index``
  -> uv_set (``st``, ``st1``...). A texture's colour space is its ``colorSpace`` metadata
  (sRGB / raw / auto). Textures are decoded once through engine/scene/textures.py.

Other MDL materials (OmniSurface, custom .mdl), ``project_uvw`` and the detail / mask textures are
not read: one warning each (the material falls back to displayColor for the former).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, UsdShade

from engine.components.render import Material, TextureRef
from engine.scene.material import MaterialInfo, _input, _resolve, average
from engine.scene.problems import Problems
from engine.scene.textures import Textures

#: MDL materials read (the sub-identifier, or the source asset's stem).
SUPPORTED = ("OmniPBR", "OmniGlass")
_COLOR_SPACES = {"srgb": "sRGB", "raw": "raw", "auto": "auto", "": "auto"}


def mdl_surface_shader(material: Any) -> Any:
    """The MDL sourceAsset Shader of `material`'s ``outputs:mdl:surface`` (else its universal
    surface), or None."""
    for context in ("mdl", ""):
        output = material.GetSurfaceOutput(context) if context else material.GetSurfaceOutput()
        if not output:
            continue
        for source in output.GetValueProducingAttributes():
            _, kind = UsdShade.Utils.GetBaseNameAndType(source.GetName())
            if kind != UsdShade.AttributeType.Output:
                continue
            shader = UsdShade.Shader(source.GetPrim())
            if shader.GetImplementationSource() == UsdShade.Tokens.sourceAsset and shader.GetSourceAsset("mdl"):
                return shader
    return None


def mdl_name(shader: Any) -> str:
    """The MDL material a shader names: its sub-identifier, else its source asset's file stem."""
    sub = str(shader.GetSourceAssetSubIdentifier("mdl") or "")
    if sub:
        return sub
    asset = shader.GetSourceAsset("mdl")
    return Path(str(asset.path if asset else "")).stem


def read_mdl(material: Any, shader: Any, time: Any, textures: Textures, problems: Problems) -> MaterialInfo | None:
    """The Material of an OmniPBR / OmniGlass shader, or None (warned) for other MDL materials."""
    key = str(material.GetPath())
    name = mdl_name(shader)
    kind = next((s for s in SUPPORTED if name == s or name.startswith(s + "_")), None)
    if kind is None:
        asset = shader.GetSourceAsset("mdl")
        problems.warn(
            f"{key}: {shader.GetPath()} is the MDL material {name!r} (@{asset.path if asset else ''}@); Speculum reads "
            f"{' and '.join(SUPPORTED)} by their parameters; its gprims use their displayColor", key, f"MDL {name}")
        return None
    reader = _Reader(key, shader, time, textures, problems)
    made = reader.glass() if kind == "OmniGlass" else reader.pbr()
    return MaterialInfo(material=made, uv_sets=[reader.uv_set] if made.textures else [])


class _Reader:
    def __init__(self, key: str, shader: Any, time: Any, textures: Textures, problems: Problems) -> None:
        self.key = key
        self.shader = shader
        self.time = time
        self.textures = textures
        self.problems = problems
        self.refs: dict[str, TextureRef] = {}
        index = int(self.number("uv_space_index", 0))
        self.uv_set = "st" if index == 0 else f"st{index}"
        scale = self.vector("texture_scale", (1.0, 1.0))
        translate = self.vector("texture_translate", (0.0, 0.0))
        self.uv_transform = (scale[0], scale[1], self.number("texture_rotate", 0.0), translate[0], translate[1])
        if self.flag("project_uvw"):
            self._once("project_uvw", "project_uvw = true (projected coordinates) is not supported; the mesh's UVs "
                       "are used")

    # -- OmniPBR --------------------------------------------------------------------------------

    def pbr(self) -> Material:
        m = Material()
        tint = np.asarray(self.vector("diffuse_tint", (1.0, 1.0, 1.0)))
        brightness = self.number("albedo_brightness", 1.0)
        add = self.number("albedo_add", 0.0)
        if self.number("albedo_desaturation", 0.0) != 0.0:
            self._once("albedo_desaturation", "albedo_desaturation is not applied")
        scale, bias = brightness * tint, add * brightness * tint
        base = np.asarray(self.vector("diffuse_color_constant", (0.2, 0.2, 0.2)))
        ref = self.texture("diffuse_texture", "diffuseColor", "rgb", scale=(*scale, 1.0), bias=(*bias, 0.0))
        m.diffuse_color = _color(self.stand_in(ref, True, base * scale + bias))
        orm = self.flag("enable_ORM_texture") and self.asset("ORM_texture") is not None
        roughness_texture = "ORM_texture" if orm else "reflectionroughness_texture"
        metallic_texture = "ORM_texture" if orm else "metallic_texture"
        m.roughness = self.weighted("roughness", roughness_texture, "g" if orm else "r",
                                    self.number("reflection_roughness_constant", 0.5),
                                    self.number("reflection_roughness_texture_influence", 0.0))
        m.metallic = self.weighted("metallic", metallic_texture, "b" if orm else "r",
                                   self.number("metallic_constant", 0.0),
                                   self.number("metallic_texture_influence", 0.0))
        occlusion = self.texture("ORM_texture" if orm else "ao_texture", "occlusion", "r")
        m.occlusion = _unit(self.stand_in(occlusion, False, 1.0))
        if self.flag("enable_emission"):
            intensity = self.number("emissive_intensity", 40.0)
            color = np.asarray(self.vector("emissive_color", (1.0, 0.1, 0.1)))
            ref = self.texture("emissive_color_texture", "emissiveColor", "rgb", scale=(intensity,) * 3 + (1.0,))
            m.emissive_color = _color(self.stand_in(ref, True, color * intensity), upper=None)
            if self.asset("emissive_mask_texture") is not None:
                self._once("emissive_mask_texture", "emissive_mask_texture is not applied")
        if self.flag("enable_opacity"):
            constant = self.number("opacity_constant", 1.0)
            m.opacity = _unit(constant)
            if self.flag("enable_opacity_texture"):
                mode = _input(self.shader, "opacity_mode", self.time)  # MDL tex::mono_mode: mono_alpha = 0
                channel = "a" if mode == 0 or str(mode) in ("mono_alpha", "0") else "r"
                ref = self.texture("opacity_texture", "opacity", channel, scale=(constant,) * 4)
                m.opacity = _unit(self.stand_in(ref, False, constant))
            m.opacity_threshold = _unit(self.number("opacity_threshold", 0.0))
        self.normal("normalmap_texture", self.number("bump_factor", 1.0))
        level = float(np.clip(self.number("specular_level", 0.5), 0.0, 1.0))
        f0 = math.sqrt(min(0.08 * level, 0.999))  # OmniPBR: f0 = 0.08 * specular_level (0.5: 0.04)
        m.ior = max(1.0, (1 + f0) / (1 - f0))
        m.textures = self.refs
        return m

    # -- OmniGlass ------------------------------------------------------------------------------

    def glass(self) -> Material:
        m = Material(metallic=0.0, transmission=1.0)
        color = np.asarray(self.vector("glass_color", (1.0, 1.0, 1.0)))
        ref = self.texture("glass_color_texture", "diffuseColor", "rgb")
        m.diffuse_color = _color(self.stand_in(ref, True, color))
        m.transmission_color = m.diffuse_color
        m.ior = max(1.0, self.number("glass_ior", 1.491))
        m.roughness = self.weighted("roughness", "roughness_texture", "r", self.number("frosting_roughness", 0.0),
                                    self.number("roughness_texture_influence", 1.0))
        self.normal("normal_map_texture", self.number("normal_map_strength", 1.0))
        if self.flag("enable_opacity"):
            constant = self.number("cutout_opacity", 1.0)
            ref = self.texture("cutout_opacity_texture", "opacity", "r", scale=(constant,) * 4)
            m.opacity = _unit(self.stand_in(ref, False, constant))
        m.textures = self.refs
        return m

    # -- inputs ---------------------------------------------------------------------------------

    def number(self, name: str, default: float) -> float:
        value = _input(self.shader, name, self.time)
        try:
            number = float(value) if value is not None else default
        except (TypeError, ValueError):
            number = math.nan
        if not math.isfinite(number):
            self.problems.warn(f"{self.shader.GetPath()}.inputs:{name} = {value!r}: expected a finite number; "
                               f"using {default:g}", self.key)
            return default
        return number

    def flag(self, name: str) -> bool:
        return bool(_input(self.shader, name, self.time) or False)

    def vector(self, name: str, default: tuple[float, ...]) -> tuple[float, ...]:
        value = _input(self.shader, name, self.time)
        if value is None:
            return default
        try:
            found = tuple(float(c) for c in value)
        except TypeError:
            found = (float(value),) * len(default) if isinstance(value, int | float) else ()
        if len(found) != len(default) or not all(math.isfinite(c) for c in found):
            self.problems.warn(f"{self.shader.GetPath()}.inputs:{name} = {value!r}: expected {len(default)} finite "
                               f"numbers; using {default}", self.key)
            return default
        return found

    def asset(self, name: str) -> str | None:
        value = _input(self.shader, name, self.time)
        if not isinstance(value, Sdf.AssetPath) or not value.path:
            return None
        return _resolve(self.shader.GetInput(name), value)

    def texture(self, name: str, slot: str, channel: str, scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0),
                bias: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)) -> TextureRef | None:
        """Record the texture of input `name` (if authored) as Material.textures[`slot`]."""
        file = self.asset(name)
        if file is None:
            return None
        shader_input = self.shader.GetInput(name)
        space = str(shader_input.GetAttr().GetColorSpace() or "") if shader_input else ""
        key = self.textures.get(file, f"{self.shader.GetPath()}.inputs:{name}")
        ref = TextureRef(texture=key, channel=channel, color_space=_COLOR_SPACES.get(space.lower(), "auto"),
                         scale=_four(scale), bias=_four(bias), uv_set=self.uv_set, uv_transform=self.uv_transform)
        self.refs[slot] = ref
        return ref

    def weighted(self, slot: str, name: str, channel: str, constant: float, influence: float) -> float:
        """A constant that a texture replaces by `influence`: value = lerp(constant, texel, influence)."""
        influence = float(np.clip(influence, 0.0, 1.0))
        if influence == 0.0 or self.asset(name) is None:
            return _unit(constant)
        rest = (1.0 - influence) * constant
        ref = self.texture(name, slot, channel, scale=(influence,) * 4, bias=(rest,) * 4)
        return _unit(self.stand_in(ref, False, constant))

    def normal(self, name: str, strength: float) -> None:
        sx = sy = strength
        if self.flag("flip_tangent_u"):
            sx = -sx
        if self.flag("flip_tangent_v"):
            sy = -sy
        ref = self.texture(name, "normal", "rgb", scale=(2 * sx, 2 * sy, 2.0, 1.0), bias=(-sx, -sy, -1.0, 0.0))
        if ref is not None and ref.color_space == "auto":
            ref.color_space = "raw"

    def stand_in(self, ref: TextureRef | None, color: bool, constant: Any) -> Any:
        """The constant of a textured input: the texture's mean (scale and bias applied)."""
        if ref is None or self.textures.failed(ref.texture):
            return constant
        default = (0.0, 0.0, 0.0) if color else 0.0
        return average(self.textures.world.textures[ref.texture], ref, color, default)

    def _once(self, topic: str, text: str) -> None:
        self.problems.once(("mdl", topic), f"{self.shader.GetPath()}.inputs:{topic}: {text} (this is the first such "
                           "material)", self.key, f"MDL {topic}")


def _unit(value: Any) -> float:
    return float(np.clip(float(value), 0.0, 1.0))


def _color(value: Any, upper: float | None = 1.0) -> tuple[float, float, float]:
    rgb = np.maximum(np.asarray(value, dtype=np.float64).ravel()[:3], 0.0)
    if upper is not None:
        rgb = np.minimum(rgb, upper)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))


def _four(values: tuple[float, ...]) -> tuple[float, float, float, float]:
    a = [float(c) for c in values] + [1.0] * 4
    return (a[0], a[1], a[2], a[3])
