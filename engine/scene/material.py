"""UsdShade -> Material: a material's UsdPreviewSurface, its UsdUVTexture reads, and displayColor.

:func:`read_material` follows the UsdPreviewSurface specification (openusd.org, "UsdPreviewSurface
Specification", version 2.5):

- ``diffuseColor``, ``emissiveColor``, ``metallic``, ``roughness``, ``occlusion``, ``opacity``,
  ``normal``, ``clearcoat``, ``clearcoatRoughness`` and (with ``useSpecularWorkflow = 1``, which
  makes ``Material.specular_color``) ``specularColor`` are read as constants or, when connected
  (directly, through NodeGraphs or through the
  material's interface inputs: USD's ``GetValueProducingAttributes``), from a ``UsdUVTexture``. A
  texture becomes a :class:`TextureRef` in ``Material.textures``: file (decoded once into
  World.textures, engine/scene/textures.py), the output it is read through (``rgb``, ``r``...),
  ``wrapS``/``wrapT`` (``useMetadata``, the default, reads as ``repeat``: what exporters mean by
  leaving it unauthored), ``scale``, ``bias``,
  ``sourceColorSpace``, ``fallback``, the UV set (the ``varname`` of the UsdPrimvarReader_float2
  feeding ``inputs:st``, through an optional ``UsdTransform2d``, whose scale, rotation and
  translation become ``uv_transform``).
- For a textured input the Material's constant holds a stand-in value: the texture's average
  (with its channel, colour space, scale and bias applied), or the reader's ``fallback`` when the
  file is missing or unreadable (the spec's meaning of fallback), so that consumers that do not
  sample textures still see the right overall colour.
- ``ior`` and ``opacityThreshold`` are constants (a texture on them gives its mean, with one
  warning). ``ior`` is at least 1; the [0, 1] inputs are clamped.
- ``auto`` colour space reads 8-bit sRGB-tagged files as sRGB for colour inputs (diffuseColor,
  emissiveColor, specularColor) and as raw values for the others (TextureRef's convention).
- A material whose surface is not a UsdPreviewSurface is read by engine/scene/materialx.py (a
  ``outputs:mtlx:surface`` network) or engine/scene/mdl.py (OmniPBR / OmniGlass) when it is one of
  those (engine/scene/convert.py chooses); otherwise it is not read: the caller falls back to the
  gprim's displayColor, with one warning naming the material.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, UsdGeom, UsdShade

from engine import values
from engine.components.render import Material, TextureData, TextureRef
from engine.scene.problems import Problems
from engine.scene.textures import Textures, needs_square_grid

#: UsdPreviewSurface inputs read -> the spec's default (they match Material's defaults).
DEFAULTS: dict[str, Any] = {
    "diffuseColor": (0.18, 0.18, 0.18),
    "emissiveColor": (0.0, 0.0, 0.0),
    "metallic": 0.0,
    "roughness": 0.5,
    "occlusion": 1.0,
    "opacity": 1.0,
    "normal": (0.0, 0.0, 1.0),
    "specularColor": (0.0, 0.0, 0.0),
    "clearcoat": 0.0,
    "clearcoatRoughness": 0.01,
    "ior": 1.5,
    "opacityThreshold": 0.0,
}
COLOR_INPUTS = ("diffuseColor", "emissiveColor", "specularColor")
#: Inputs read as constants only: a texture on them stands in as its mean (Material has no slot).
CONSTANT_INPUTS = ("ior", "opacityThreshold")
_CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}
_WRAPS = ("black", "clamp", "repeat", "mirror")
#: UsdUVTexture.inputs:sourceColorSpace values (engine/render/gbuffer.py COLOR_SPACES).
_COLOR_SPACES = ("auto", "raw", "sRGB")
_READER_IDS = ("UsdPrimvarReader_float2", "UsdPrimvarReader_float3", "UsdPrimvarReader_float")


@dataclass(slots=True)
class MaterialInfo:
    """What :func:`read_material` made: the Material and the UV sets (primvar names) it reads;
    color_primvar, opacity_primvar: the primvars a UsdPrimvarReader feeds diffuseColor and opacity
    from (the mesh reads them into MeshData.colors; Material.vertex_color is then set)."""

    material: Material
    uv_sets: list[str] = field(default_factory=list)
    color_primvar: str | None = None
    opacity_primvar: str | None = None


def bound_material(prim: Any) -> Any:
    """The UsdShade.Material bound to `prim` (or inherited from an ancestor) for preview
    rendering (the ``preview`` purpose, which falls back to all-purpose bindings), or None."""
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(UsdShade.Tokens.preview)
    return material if material else None


def bound_materials(prims: list[Any]) -> list[Any]:
    """bound_material of each of `prims`, computed in one UsdShade call
    (MaterialBindingAPI.ComputeBoundMaterials), which shares its binding and collection caches
    between them: several times quicker than one call per prim on a large stage."""
    if not prims:
        return []
    materials, _ = UsdShade.MaterialBindingAPI.ComputeBoundMaterials(prims, UsdShade.Tokens.preview)
    return [material if material else None for material in materials]


def read_material(material: Any, time: Any, textures: Textures, problems: Problems) -> MaterialInfo | None:
    """The Material of UsdShade.Material `material` at Usd.TimeCode `time`, or None when it has no
    UsdPreviewSurface (warned here, once per material; the caller uses displayColor)."""
    path = str(material.GetPath())
    shader, _, _ = material.ComputeSurfaceSource(UsdShade.Tokens.universalRenderContext)
    if not shader or shader.GetShaderId() != "UsdPreviewSurface":
        contexts = sorted(str(o.GetBaseName()) for o in material.GetSurfaceOutputs())
        if "mtlx:surface" in contexts or any(c.startswith("mtlx") for c in contexts):
            what, feature = "only a MaterialX surface (outputs:mtlx:surface)", "MaterialX material"
        elif shader:
            what, feature = f"surface shader {shader.GetPath()} of type {shader.GetShaderId()!r}", "non-preview shader"
        else:
            found = ", ".join(f"outputs:{c}" for c in contexts) or "no surface output"
            what, feature = f"no UsdPreviewSurface connected ({found})", "material without surface"
        problems.warn(
            f"{path}: material has {what}, which is not supported; its gprims use their displayColor", path, feature
        )
        return None

    reader = _Reader(path, shader, time, textures, problems)
    inputs = {name: reader.value(name, default) for name, default in DEFAULTS.items()}
    # Unsupported features: one warning per feature and scene, naming the first material.
    if reader.primvar_inputs:
        problems.once(
            ("primvar reader",),
            f"{path}: {', '.join(f'inputs:{n}' for n in reader.primvar_inputs)} of {shader.GetPath()} read a "
            "primvar through a UsdPrimvarReader, which only diffuseColor and opacity can (as vertex colours); "
            "using the input's constant (this is the first such material)",
            path,
            "primvar reader on a surface input",
        )
    for name in CONSTANT_INPUTS:
        if reader.textures.pop(name, None) is not None:
            problems.once(
                ("textured input", name),
                f"{shader.GetPath()}.inputs:{name} reads a texture; it is a constant here, the texture's mean "
                "(this is the first such material)",
                path,
                f"textured {name}",
            )
    specular = int(reader.value("useSpecularWorkflow", 0)) == 1
    if not specular:
        reader.textures.pop("specularColor", None)  # only read in the specular workflow
    opacity = float(inputs["opacity"])
    return MaterialInfo(
        material=Material(
            diffuse_color=_color(inputs["diffuseColor"]),
            metallic=float(np.clip(float(inputs["metallic"]), 0.0, 1.0)),
            roughness=float(np.clip(float(inputs["roughness"]), 0.0, 1.0)),
            emissive_color=_color(inputs["emissiveColor"], upper=None),
            occlusion=float(np.clip(float(inputs["occlusion"]), 0.0, 1.0)),
            opacity=float(np.clip(opacity, 0.0, 1.0)),
            opacity_threshold=float(np.clip(float(inputs["opacityThreshold"]), 0.0, 1.0)),
            specular_color=_color(inputs["specularColor"]) if specular else None,
            clearcoat=float(np.clip(float(inputs["clearcoat"]), 0.0, 1.0)),
            clearcoat_roughness=float(np.clip(float(inputs["clearcoatRoughness"]), 0.0, 1.0)),
            ior=_ior(float(inputs["ior"])),
            vertex_color=bool(reader.vertex_primvars),
            textures=reader.textures,
        ),
        uv_sets=list(dict.fromkeys(ref.uv_set for ref in reader.textures.values())),
        color_primvar=reader.vertex_primvars.get("diffuseColor"),
        opacity_primvar=reader.vertex_primvars.get("opacity"),
    )


def varies(primvar: Any, time: Any, width: int) -> bool:
    """Whether `primvar` is authored with values that differ over the surface (not constant)."""
    if not primvar or not primvar.HasAuthoredValue() or primvar.GetInterpolation() == UsdGeom.Tokens.constant:
        return False
    values = primvar.ComputeFlattened(time)
    if values is None or len(values) < 2:
        return False
    try:
        array = np.asarray(values, dtype=np.float64).reshape(-1, width)
    except (TypeError, ValueError):
        return False
    return not np.allclose(array, array[0])


def display_color_material(prim: Any, time: Any, problems: Problems) -> tuple[str, Material] | None:
    """(key, Material) from the gprim's ``primvars:displayColor`` and ``displayOpacity``, or None
    when neither is authored.

    The key is the attribute's path (``/World/Ball.primvars:displayColor``). A displayColor or
    displayOpacity that varies over the surface makes a white ``vertex_color`` material: the mesh
    reads them per vertex (engine/scene/mesh.py, MeshData.colors); a constant one is the colour.
    """
    gprim = UsdGeom.Gprim(prim)
    primvar, opacity_primvar = gprim.GetDisplayColorPrimvar(), gprim.GetDisplayOpacityPrimvar()
    has_color = bool(primvar) and primvar.HasAuthoredValue()
    has_opacity = bool(opacity_primvar) and opacity_primvar.HasAuthoredValue()
    if not has_color and not has_opacity:
        return None
    key = str((primvar if has_color else opacity_primvar).GetAttr().GetPath())
    if varies(primvar, time, 3) or varies(opacity_primvar, time, 1):
        if prim.IsA(UsdGeom.Mesh):
            return key, Material(diffuse_color=(1.0, 1.0, 1.0), vertex_color=True)
        problems.once(
            ("displayColor varies", str(prim.GetTypeName())),
            f"{prim.GetPath()}: its displayColor or displayOpacity varies over the surface, which only a Mesh "
            f"draws; this {prim.GetTypeName()} uses their mean (this is the first such gprim)",
            str(prim.GetPath()),
            f"varying displayColor on {prim.GetTypeName()}",
        )
        color = _mean(primvar, time, 3, (0.18, 0.18, 0.18)) if has_color else (0.18, 0.18, 0.18)
        opacity = _mean(opacity_primvar, time, 1, (1.0,))[0] if has_opacity else 1.0
        return key, Material(diffuse_color=_color(color), opacity=float(np.clip(opacity, 0.0, 1.0)))
    color = _first(primvar, time, 3, (0.18, 0.18, 0.18)) if has_color else (0.18, 0.18, 0.18)
    opacity = _first(opacity_primvar, time, 1, (1.0,))[0] if has_opacity else 1.0
    return key, Material(diffuse_color=_color(color), opacity=float(np.clip(opacity, 0.0, 1.0)))


def _mean(primvar: Any, time: Any, width: int, default: tuple[float, ...]) -> tuple[float, ...]:
    """The mean value of `primvar` (width numbers), or `default` when none reads."""
    try:
        array = np.asarray(primvar.ComputeFlattened(time), dtype=np.float64).reshape(-1, width)
    except (TypeError, ValueError):
        return default
    finite = array[np.isfinite(array).all(axis=1)]
    return tuple(float(v) for v in finite.mean(axis=0)) if len(finite) else default


def _first(primvar: Any, time: Any, width: int, default: tuple[float, ...]) -> tuple[float, ...]:
    """The first value of `primvar` (width numbers), or `default` when it has none that reads."""
    values = primvar.ComputeFlattened(time)
    try:
        array = np.asarray(values, dtype=np.float64).reshape(-1, width)
    except (TypeError, ValueError):
        return default
    if not len(array) or not np.isfinite(array[0]).all():
        return default
    return tuple(float(v) for v in array[0])


class _Reader:
    """Reads the inputs of one UsdPreviewSurface, collecting its textures."""

    def __init__(self, material_path: str, shader: Any, time: Any, textures: Textures, problems: Problems) -> None:
        self.material_path = material_path
        self.shader = shader
        self.time = time
        self.texture_files = textures
        self.problems = problems
        self.textures: dict[str, TextureRef] = {}
        self.primvar_inputs: list[str] = []
        #: input name -> the primvar a UsdPrimvarReader feeds it from (diffuseColor, opacity).
        self.vertex_primvars: dict[str, str] = {}

    def value(self, name: str, default: Any) -> Any:
        """The constant of input `name` (a stand-in when textured; see the module docstring), of
        the kind of `default` (a number, or three): anything else is `default`, warned."""
        raw = self._value(name, default)
        found = _numbers(raw, len(default) if isinstance(default, tuple) else 1)
        if found is None:
            where = f"{self.shader.GetPath()}.inputs:{name}"
            self.problems.warn(
                f"{where} = {_shown(raw)}: expected {_kind(default)}; using {_shown(default)}", self.material_path
            )
            return default
        if isinstance(default, tuple):
            return tuple(found)
        return type(default)(found[0]) if not isinstance(default, int) or float(found[0]).is_integer() else default

    def _value(self, name: str, default: Any) -> Any:
        shader_input = self.shader.GetInput(name)
        if not shader_input:
            return default
        own = shader_input.GetAttr().Get(self.time) if shader_input.GetAttr().HasAuthoredValue() else None
        sources = shader_input.GetValueProducingAttributes()
        if not sources:
            return default if own is None else own
        source = sources[0]
        output, kind = UsdShade.Utils.GetBaseNameAndType(source.GetName())
        if kind != UsdShade.AttributeType.Output:
            value = source.Get(self.time)  # a constant, perhaps through the material's interface
            return default if value is None else value
        node = UsdShade.Shader(source.GetPrim())
        node_id = node.GetShaderId()
        fallback = _input(node, "fallback", self.time)
        if node_id == "UsdUVTexture":
            stand_in = self.texture(name, node, str(output), default)
            if stand_in is not None:
                return stand_in
        elif node_id in _READER_IDS:
            varname = _input(node, "varname", self.time)
            wanted = {"diffuseColor": "UsdPrimvarReader_float3", "opacity": "UsdPrimvarReader_float"}.get(name)
            if wanted is not None and node_id == wanted and isinstance(varname, str) and varname:
                # Per-vertex values: the mesh carries them (MeshData.colors), the constant is 1.
                self.vertex_primvars[name] = varname
                return (1.0, 1.0, 1.0) if name == "diffuseColor" else 1.0
            self.primvar_inputs.append(name)
        else:
            self.problems.once(
                ("shader node", str(node_id)),
                f"{self.shader.GetPath()}.inputs:{name} is connected to {node.GetPath()} of type {node_id!r}, "
                "which is not supported; using the input's constant (this is the first such input)",
                self.material_path,
                f"shader node {node_id}",
            )
        if fallback is not None:
            return _channel(fallback, str(output), default)
        return default if own is None else own

    def texture(self, name: str, node: Any, output: str, default: Any) -> Any:
        """Record the TextureRef of input `name` read from UsdUVTexture `node`; the stand-in
        constant, or None to use the reader's fallback (no file, or the file failed)."""
        where = f"{node.GetPath()}.inputs:file"
        asset = _input(node, "file", self.time)
        if not isinstance(asset, Sdf.AssetPath) or not asset.path:
            self.problems.warn(
                f"{where}: UsdUVTexture has no file; {self.shader.GetPath()}.inputs:{name} uses its constant",
                str(node.GetPath()),
            )
            return None
        file_input = node.GetInput("file")
        udim = UsdShade.UdimUtils.IsUdimIdentifier(asset.path)
        key = "" if udim else self.texture_files.get(_resolve(file_input, asset), where)
        ref = TextureRef(
            texture=key,
            channel=output if output in ("rgb", "r", "g", "b", "a") else "rgb",
            color_space=self._choice(node, "sourceColorSpace", "auto", _COLOR_SPACES),
            wrap_s=self._wrap(node, "wrapS"),
            wrap_t=self._wrap(node, "wrapT"),
            scale=self._float4(node, "scale", (1.0, 1.0, 1.0, 1.0)),
            bias=self._float4(node, "bias", (0.0, 0.0, 0.0, 0.0)),
            fallback=self._float4(node, "fallback", (0.0, 0.0, 0.0, 1.0)),
        )
        self._coordinates(node, ref)
        if udim:
            key = ref.texture = self._udim(ref, name, file_input, asset, where)
        self.textures[name] = ref
        if self.texture_files.failed(key):
            return None
        return average(self.texture_files.world.textures[key], ref, name in COLOR_INPUTS, default)

    def _udim(self, ref: TextureRef, name: str, file_input: Any, asset: Any, where: str) -> str:
        """The atlas key of UDIM set `asset` (engine/scene/textures.py), its tiles resolved through Ar;
        `ref`'s uv transform gets the atlas lookup, and a ``repeat`` or ``mirror`` wrap becomes
        ``clamp`` (beyond the tiles there is nothing to repeat; bilinear filtering at the atlas's edge
        would blend in the opposite side). Missing tiles read the reader's fallback."""
        pattern, tiles = _resolve_udim(file_input, asset)
        color_input = name in COLOR_INPUTS
        square = needs_square_grid(ref.uv_transform[2])
        key, grid = self.texture_files.udim(
            pattern, tiles, where, lambda srgb: _file_value(ref, color_input, srgb), square
        )
        if grid is not None:
            ref.uv_transform = grid.uv_transform(ref.uv_transform)
            ref.wrap_s, ref.wrap_t = ("clamp" if w in ("repeat", "mirror") else w for w in (ref.wrap_s, ref.wrap_t))
        return key

    def _wrap(self, node: Any, name: str) -> str:
        value = self._choice(node, name, "useMetadata", ("useMetadata", *_WRAPS))
        return "repeat" if value == "useMetadata" else value

    def _choice(self, node: Any, name: str, default: str, choices: tuple[str, ...]) -> str:
        """Input `name` of `node`, one of `choices`, else `default` (warned)."""
        value = _input(node, name, self.time)
        if value is None or value == "":
            return default
        if not isinstance(value, str) or value not in choices:
            self.problems.warn(
                f"{node.GetPath()}.inputs:{name} = {_shown(value)} is not one of {', '.join(choices)}; "
                f"using {default}",
                str(node.GetPath()),
            )
            return default
        return value

    def _float4(
        self, node: Any, name: str, default: tuple[float, float, float, float]
    ) -> tuple[float, float, float, float]:
        """Input `name` of `node` as four finite numbers (fewer authored: the rest of `default`)."""
        value = _input(node, name, self.time)
        if value is None:
            return default
        count = len(value) if hasattr(value, "__len__") and not isinstance(value, str) else 1
        found = _numbers(value, count) if 1 <= count <= 4 else None
        if found is None:
            self.problems.warn(
                f"{node.GetPath()}.inputs:{name} = {_shown(value)}: expected up to 4 finite numbers; "
                f"using {_shown(default)}",
                str(node.GetPath()),
            )
            return default
        a, b, c, d = (found + list(default[len(found) :]))[:4]
        return (a, b, c, d)

    def _number(self, node: Any, name: str, default: float, length: int = 1) -> list[float]:
        """Input `name` of `node` as `length` finite numbers, else `default` repeated (warned)."""
        value = _input(node, name, self.time)
        if value is None:
            return [default] * length
        found = _numbers(value, length)
        if found is None:
            self.problems.warn(
                f"{node.GetPath()}.inputs:{name} = {_shown(value)}: expected {length} finite number(s); "
                f"using {default:g}",
                str(node.GetPath()),
            )
            return [default] * length
        return found

    def _coordinates(self, node: Any, ref: TextureRef) -> None:
        """Fill ref.uv_set and ref.uv_transform from what feeds the texture's ``inputs:st``."""
        source = _connected_node(node, "st")
        if source is not None and source.GetShaderId() == "UsdTransform2d":
            su, sv = self._number(source, "scale", 1.0, 2)
            tu, tv = self._number(source, "translation", 0.0, 2)
            ref.uv_transform = (su, sv, self._number(source, "rotation", 0.0)[0], tu, tv)
            source = _connected_node(source, "in")
        if source is not None and source.GetShaderId() in _READER_IDS:
            varname = _input(source, "varname", self.time)
            if varname:
                ref.uv_set = str(varname)
                return
        self.problems.once(
            ("st", str(node.GetPath())),
            f"{node.GetPath()}.inputs:st is not fed by a UsdPrimvarReader_float2 naming a primvar; "
            "reading the mesh's primvars:st",
            str(node.GetPath()),
        )


def average(texture: TextureData, ref: TextureRef, color_input: bool, default: Any) -> Any:
    """The mean value input `ref` reads from `texture` (channel, colour space, scale and bias
    applied): a float for single-channel outputs, an RGB triple for ``rgb``. Sampled on a grid of
    at most about 64 x 64 texels."""
    pixels = texture.pixels
    step = max(1, max(pixels.shape[0], pixels.shape[1]) // 64)
    sample = pixels[::step, ::step].reshape(-1, pixels.shape[2]).astype(np.float64)
    if pixels.dtype == np.uint8:
        sample /= 255.0
    if ref.color_space == "sRGB" or (ref.color_space == "auto" and texture.srgb and color_input):
        rgb = sample[:, :3]
        sample[:, :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)  # IEC 61966-2-1
    channels = sample.shape[1]
    if channels < 3:  # grey (+ alpha): replicated into r, g, b as image readers do
        grey = sample[:, :1]
        alpha = sample[:, 1:2] if channels == 2 else np.ones_like(grey)
        sample = np.concatenate([grey, grey, grey, alpha], axis=1)
    elif channels == 3:
        sample = np.concatenate([sample, np.ones_like(sample[:, :1])], axis=1)
    mean = sample.mean(axis=0) * np.asarray(ref.scale) + np.asarray(ref.bias)
    if ref.channel == "rgb":
        return (float(mean[0]), float(mean[1]), float(mean[2])) if isinstance(default, tuple) else float(mean[0])
    value = float(mean[_CHANNELS[ref.channel]])
    return (value, value, value) if isinstance(default, tuple) else value


def _input(node: Any, name: str, time: Any) -> Any:
    """The value of `node`'s input `name`, following connections to interface inputs; None if none."""
    shader_input = node.GetInput(name)
    if not shader_input:
        return None
    sources = shader_input.GetValueProducingAttributes()
    if sources:
        _, kind = UsdShade.Utils.GetBaseNameAndType(sources[0].GetName())
        if kind != UsdShade.AttributeType.Output:
            return sources[0].Get(time)
        return None
    attr = shader_input.GetAttr()
    return attr.Get(time) if attr.HasAuthoredValue() else None


def _connected_node(node: Any, name: str) -> Any:
    """The shader whose output feeds `node`'s input `name`, or None."""
    shader_input = node.GetInput(name)
    if not shader_input:
        return None
    for source in shader_input.GetValueProducingAttributes():
        _, kind = UsdShade.Utils.GetBaseNameAndType(source.GetName())
        if kind == UsdShade.AttributeType.Output:
            return UsdShade.Shader(source.GetPrim())
    return None


def _resolve(file_input: Any, asset: Any) -> str:
    """Resolved path of a texture asset (a file, ``/a/b.usdz[tex.png]`` inside a package, what a
    resolver names): USD's resolved path, else the authored path anchored at the layer that authored
    it (so a missing file is reported where it was expected)."""
    if asset.resolvedPath:
        return str(asset.resolvedPath)
    layer = _authoring_layer(file_input)
    if layer is not None:
        return str(layer.ComputeAbsolutePath(asset.path))
    return str(Path(asset.path).absolute())


def _resolve_udim(file_input: Any, asset: Any) -> tuple[str, list[tuple[str, int]]]:
    """(resolved pattern, [(resolved path, tile number)] of the tiles found) of UDIM asset `asset`
    (``tex.<UDIM>.png``), each tile anchored at the authoring layer and resolved through Ar by
    UsdShade.UdimUtils (tiles 1001 to 1100). The pattern is the first tile's resolved path with
    ``<UDIM>`` put back, else the anchored path: the atlas's key."""
    layer = _authoring_layer(file_input)
    if layer is None:
        return str(Path(asset.path).absolute()), []
    tiles = [(str(path), int(number)) for path, number in UsdShade.UdimUtils.ResolveUdimTilePaths(asset.path, layer)]
    pattern = UsdShade.UdimUtils.ResolveUdimPath(asset.path, layer) or layer.ComputeAbsolutePath(asset.path)
    return str(pattern), tiles


def _authoring_layer(file_input: Any) -> Any:
    """The strongest layer authoring the value of shader input `file_input` (through connections to
    interface inputs), or None."""
    attrs = file_input.GetValueProducingAttributes() or [file_input.GetAttr()]
    for spec in attrs[0].GetPropertyStack():
        return spec.layer
    return None


def _file_value(ref: TextureRef, color_input: bool, srgb_file: bool) -> tuple[float, float, float, float]:
    """The texel, in the file's encoding, that `ref` reads as its fallback: (fallback - bias) /
    scale (0 where the scale is), sRGB-encoded (IEC 61966-2-1) where the input decodes the file as
    sRGB (:func:`average`'s rule)."""
    raw = [(f - b) / s if s else 0.0 for f, b, s in zip(ref.fallback, ref.bias, ref.scale, strict=True)]
    if ref.color_space == "sRGB" or (ref.color_space == "auto" and srgb_file and color_input):
        rgb = (max(0.0, c) for c in raw[:3])
        raw[:3] = [12.92 * v if v <= 0.0031308 else 1.055 * v ** (1 / 2.4) - 0.055 for v in rgb]
    return (raw[0], raw[1], raw[2], raw[3])


def _numbers(value: Any, length: int) -> list[float] | None:
    """`value` as `length` finite numbers (one number for length 1), or None."""
    if length == 1 and values.is_number(value):
        items = [value]
    else:
        try:
            items = list(value)
        except TypeError:
            return None
    if len(items) != length or not all(values.is_number(c) for c in items):
        return None
    floats = [float(c) for c in items]
    return floats if all(math.isfinite(c) for c in floats) else None


def _kind(default: Any) -> str:
    return f"{len(default)} finite numbers" if isinstance(default, tuple) else "a finite number"


def _shown(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.7g}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _channel(value: Any, output: str, default: Any) -> Any:
    """The part of a reader's fallback `value` that its output `output` (rgb, r, ...) yields."""
    if isinstance(value, int | float):
        return value
    components = [float(c) for c in value]
    if isinstance(default, tuple):
        return tuple((components + [components[-1]] * 3)[:3])
    index = _CHANNELS.get(output, 0)
    return components[index] if index < len(components) else components[0]


def _ior(value: float) -> float:
    """An index of refraction: at least 1 (below is not a physical dielectric; UsdPreviewSurface's
    ``ior`` range is [1, inf)), non-finite values are rejected before."""
    return max(1.0, value)


def _color(value: Any, upper: float | None = 1.0) -> tuple[float, float, float]:
    """Linear RGB triple from a Gf vector or a sequence, clamped to [0, upper]."""
    r, g, b = (max(0.0, float(c)) for c in value)
    if upper is not None:
        r, g, b = min(r, upper), min(g, upper), min(b, upper)
    return (r, g, b)
