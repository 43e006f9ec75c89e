"""UsdShade -> Material: the constants of a material's UsdPreviewSurface, and displayColor.

Only constant values are read for now. An input connected to a texture (UsdUVTexture) or a
primvar reader takes that reader's authored ``inputs:fallback`` (the channel its output names),
else the value authored on the surface input itself, else UsdPreviewSurface's default; one warning
per material says which inputs wait for texture support. The texture files found are reported to
the caller, so that hot reload can watch them already.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, UsdGeom, UsdShade

from engine.components.render import Material

Warn = Callable[[str], None]

#: UsdPreviewSurface inputs read, with the spec's defaults (they match Material's defaults).
_DEFAULTS: dict[str, Any] = {
    "diffuseColor": (0.18, 0.18, 0.18),
    "metallic": 0.0,
    "roughness": 0.5,
    "emissiveColor": (0.0, 0.0, 0.0),
}
_CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}


def bound_material(prim: Any) -> Any:
    """The UsdShade.Material bound to `prim` (or inherited from an ancestor) for preview
    rendering (the ``preview`` purpose, which falls back to all-purpose bindings), or None."""
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(UsdShade.Tokens.preview)
    return material if material else None


def read_material(material: Any, time: Any, warn: Warn, assets: list[Path]) -> Material:
    """Material of UsdShade.Material `material` at Usd.TimeCode `time`.

    Texture file paths met on the way are appended (resolved, absolute) to `assets`.
    """
    path = str(material.GetPath())
    shader, _, _ = material.ComputeSurfaceSource(UsdShade.Tokens.universalRenderContext)
    if not shader:
        contexts = sorted(str(o.GetBaseName()) for o in material.GetSurfaceOutputs())
        warn(
            f"{path}: material has no universal outputs:surface connected to a shader "
            f"(outputs found: {', '.join(contexts) or 'none'}); using the default material values"
        )
        return Material()
    shader_id = shader.GetShaderId()
    if shader_id != "UsdPreviewSurface":
        warn(
            f"{path}: surface shader {shader.GetPath()} is {shader_id!r}, not UsdPreviewSurface; "
            "using the default material values"
        )
        return Material()

    textured: list[str] = []
    values = {name: _input_value(shader, name, default, time, textured, assets) for name, default in _DEFAULTS.items()}
    if textured:
        warn(
            f"{path}: {', '.join(f'inputs:{n}' for n in textured)} of {shader.GetPath()} come from "
            "textures or primvar readers, which arrive in a later issue; using constant fallbacks"
        )
    use_specular = _input_value(shader, "useSpecularWorkflow", 0, time, [], assets)
    if int(use_specular) == 1:
        warn(
            f"{path}: {shader.GetPath()}.inputs:useSpecularWorkflow = 1 is not supported; "
            "reading it as the metallic workflow"
        )
    opacity = _input_value(shader, "opacity", 1.0, time, [], assets)
    if float(opacity) < 1.0:
        warn(
            f"{path}: {shader.GetPath()}.inputs:opacity = {float(opacity):g}: "
            "transparency is not supported yet; drawn opaque"
        )

    return Material(
        diffuse_color=_color(values["diffuseColor"]),
        metallic=float(np.clip(float(values["metallic"]), 0.0, 1.0)),
        roughness=float(np.clip(float(values["roughness"]), 0.0, 1.0)),
        emissive_color=_color(values["emissiveColor"], upper=None),
    )


def display_color_material(prim: Any, time: Any, warn: Warn) -> tuple[str, Material] | None:
    """(key, Material) from the gprim's ``primvars:displayColor``, or None when unauthored.

    The key is the attribute's path (``/World/Ball.primvars:displayColor``). A displayColor that
    varies over the surface is not supported yet: its mean is used, with a warning.
    """
    primvar = UsdGeom.Gprim(prim).GetDisplayColorPrimvar()
    if not primvar or not primvar.HasAuthoredValue():
        return None
    values = primvar.ComputeFlattened(time)
    if values is None or not len(values):
        return None
    colors = np.asarray(values, dtype=np.float64).reshape(-1, 3)
    interpolation = primvar.GetInterpolation()
    if interpolation != UsdGeom.Tokens.constant and len(colors) > 1:
        warn(
            f"{prim.GetPath()}: primvars:displayColor has {interpolation!r} interpolation; per-vertex "
            "colours are not supported yet, using their mean"
        )
        color = colors.mean(axis=0)
    else:
        color = colors[0]
    return str(primvar.GetAttr().GetPath()), Material(diffuse_color=_color(color))


def _input_value(shader: Any, name: str, default: Any, time: Any, textured: list[str], assets: list[Path]) -> Any:
    """The constant value of `shader`'s input `name` (see the module docstring)."""
    shader_input = shader.GetInput(name)
    if not shader_input:
        return default
    own = shader_input.GetAttr().Get(time) if shader_input.GetAttr().HasAuthoredValue() else None
    sources = shader_input.GetValueProducingAttributes()
    if not sources:
        return default if own is None else own
    source = sources[0]
    base_name, kind = UsdShade.Utils.GetBaseNameAndType(source.GetName())
    if kind != UsdShade.AttributeType.Output:
        value = source.Get(time)  # a constant, perhaps through a material's interface input
        return default if value is None else value
    # Connected to another node's output: a texture, a primvar reader, ...
    textured.append(name)
    reader = UsdShade.Shader(source.GetPrim())
    if reader.GetShaderId() == "UsdUVTexture":
        file_input = reader.GetInput("file")
        asset = file_input.Get(time) if file_input else None
        if isinstance(asset, Sdf.AssetPath) and asset.resolvedPath:
            assets.append(Path(asset.resolvedPath))
    fallback_input = reader.GetInput("fallback")
    if fallback_input and fallback_input.GetAttr().HasAuthoredValue():
        fallback = fallback_input.Get(time)
        return _channel(fallback, str(base_name), default)
    return default if own is None else own


def _channel(value: Any, output: str, default: Any) -> Any:
    """The part of a reader's fallback `value` that its output `output` (rgb, r, ...) yields."""
    if isinstance(value, int | float):
        return value
    components = [float(c) for c in value]
    if isinstance(default, tuple):
        return tuple((components + [components[-1]] * 3)[:3])
    index = _CHANNELS.get(output, 0)
    return components[index] if index < len(components) else components[0]


def _color(value: Any, upper: float | None = 1.0) -> tuple[float, float, float]:
    """Linear RGB triple from a Gf vector or a sequence, clamped to [0, upper]."""
    r, g, b = (max(0.0, float(c)) for c in value)
    if upper is not None:
        r, g, b = min(r, upper), min(g, upper), min(b, upper)
    return (r, g, b)
