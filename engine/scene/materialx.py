"""MaterialX -> Material: USD-native MaterialX networks and .mtlx documents referenced from USD.

Two forms that tools write are read, through the ``materialx`` package (the ASWF library):

- **USD-native networks**: a UsdShade.Material whose ``outputs:mtlx:surface`` is connected to a
  Shader whose ``info:id`` names a MaterialX node definition (``ND_standard_surface_surfaceshader``,
  ``ND_open_pbr_surface_surfaceshader``, ``ND_gltf_pbr_surfaceshader``,
  ``ND_UsdPreviewSurface_surfaceshader``), with its node graph as Shader / NodeGraph prims
  (``ND_image_color3``, ``ND_texcoord_vector2``, ``ND_multiply_color3FA``...).
- **.mtlx documents referenced from USD** (``prepend references = @./X_mat.mtlx@</MaterialX/Materials>``
  under a Scope, gprims binding ``.../Materials/<surfacematerial name>``): usd-core has no MaterialX
  file format, so the reference composes nothing and the binding targets no prim.
  engine/scene/convert.py finds the reference (the asset path anchored at the layer that authored
  it), and :meth:`MaterialXReader.referenced` reads the document (``readFromXmlFile``, the standard
  libraries of the package's default search path as its data library), finds the surfacematerial
  named by the binding target's last path element and builds the Material, keyed in
  World.materials by the binding target path. Each document is read once per load.

Surfaces map onto :class:`Material` by :data:`SURFACES` (base_color x base, metalness,
specular_roughness, normal through a normalmap, emission_color x emission, opacity, coat ->
clearcoat, transmission, specular_IOR -> ior; open_pbr_surface's and gltf_pbr's equivalents,
gltf_pbr's alpha_mode MASK -> opacity_threshold = alpha_cutoff; ND_UsdPreviewSurface as
UsdPreviewSurface). Emission: open_pbr_surface's ``emission_luminance`` is in nits, the unit of
UsdLux radiance, so it is taken as is. What an input is connected to becomes:

- a constant, when the graph reads no texture coordinate or image (folded by evaluation);
- a :class:`TextureRef`, when the graph is one image read through its UVs, up to affine maps of
  the coordinates (``tiledimage`` tiling / offset -> uv_transform) and of the value (multiply /
  add / subtract / divide by constants -> scale / bias, ``extract`` -> channel; the
  standard_surface ``base`` weight is such a scale): file resolved relative to the document
  (and its ``fileprefix``), ``colorspace = srgb_texture`` -> sRGB, address modes -> wrap, the
  texcoord index / vector2 geompropvalue -> uv_set (``st``), the image's ``default`` -> fallback;
  decoded once through engine/scene/textures.py's ``Textures.get``;
- otherwise a **baked** texture: the graph evaluated on the CPU (engine/scene/mtlx_nodes.py, numpy,
  bilinear image lookups) at the texel centres of the UV square, at the resolution of its largest
  input image (256 x 256 when procedural), stored in World.textures under
  ``<material>#<input>`` (``<file>#<surfacematerial>#<input>`` for documents) as raw linear float.

Bake, not generate. The G-buffer shader takes textures and constants only, and one program
variant per texture layout; a MaterialX GLSL generator would give every graph its own shader,
owned by the renderer's engineers and compiled per material. Baking keeps materials as plain data
(STYLE.md 3), lets the loader fall back per input, and costs load time only.
Measured with ``python tools/mtlx_bake_error.py`` (512 x 512 8-bit inputs of periodic patterns of
1 to 31 cycles; this machine's CPU; error = the bake sampled bilinearly with its wrap modes against
the graph evaluated per pixel at 4x the resolution, as a generated shader would; values in [0, 1]):

===========================================  ==========  ==========  ==========
graph                                        bake (ms)   RMS error   max error
===========================================  ==========  ==========  ==========
two images mixed by a ramp, tinted             84          0.0005      0.063
image x image (different resolutions)          83          0.0018      0.021
procedural checkerboard 8 x 8 (256^2)           4          0.070       0.47
image tiled 4 x 4 (tiledimage) *               43          0.027       0.11
===========================================  ==========  ==========  ==========

Graphs of images bake to within 0.2 % RMS (the largest errors sit in the half texel along a clamped
edge); a hard procedural edge is off by up to half a step in the texels it crosses, as any texture
of it is. A bake repeats along an axis where the graph's values at u (v) = 0 and 1 agree, and is
clamped otherwise, so that a ramp's ends are not blended together. ``*``: a tiled image alone is
not baked (its tiling is a uv_transform, exact); the row shows what baking it would lose (a tile
of the image squeezed into a quarter of the texels), which is why the direct forms are recognised
first; a graph that tiles an image *and* combines it with something else is baked over one UV
square and loses that detail: the limitation of this choice. The bake is numpy float64 over every
texel, about 0.3 us per texel and node; the chess set needs none (its graphs are direct).

Problems: a node with no definition in the libraries, a node this evaluator does not know (noise,
hsv...), a geometric property other than UVs: one warning naming the file (or prim) and node, and
the surface input keeps its default. A .mtlx that does not parse or is missing, a surfacematerial
it does not hold, a surface of another kind: one warning, and the gprims fall back to their
displayColor. A missing texture: Textures' warning and checker, the image's ``default`` as the
constant. Nothing here raises into the load.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import MaterialX as mx
import numpy as np
from pxr import Sdf, UsdShade

from engine.components.render import Material, TextureData, TextureRef
from engine.scene.material import MaterialInfo, _resolve, average
from engine.scene.mtlx_nodes import (
    CHANNELS,
    Direct,
    Evaluator,
    Grid,
    Link,
    Node,
    Unsupported,
    direct,
    images,
    uniform,
    uv_sets,
)
from engine.scene.mtlx_nodes import NATIVE as NATIVE_NODES
from engine.scene.problems import Problems
from engine.scene.textures import Textures

log = logging.getLogger(__name__)

#: Side of a baked texture when the graph reads no image; the largest side a bake may have.
PROCEDURAL_SIZE = 256
MAX_BAKE_SIZE = 4096
#: Side of the grid a graph is evaluated on when only its mean is used (ior, transmission...).
MEAN_SIZE = 64


@dataclass(frozen=True, slots=True)
class Field:
    """One Material field: the surface inputs whose product it is, its Material.textures key (None:
    a constant only), and its kind (``color``, ``float``, ``normal``)."""

    name: str
    inputs: tuple[str, ...]
    texture: str | None
    kind: str = "float"


def _fields(**spec: tuple[Any, ...]) -> tuple[Field, ...]:
    kinds = {"diffuse_color": "color", "emissive_color": "color", "specular_color": "color", "normal": "normal"}
    textures = {"diffuse_color": "diffuseColor", "emissive_color": "emissiveColor", "metallic": "metallic",
                "roughness": "roughness", "occlusion": "occlusion", "opacity": "opacity", "normal": "normal",
                "specular_color": "specularColor", "clearcoat": "clearcoat",
                "clearcoat_roughness": "clearcoatRoughness"}
    return tuple(Field(name, inputs, textures.get(name), kinds.get(name, "float")) for name, inputs in spec.items())


#: Surface node category -> how its inputs make a Material.
SURFACES: dict[str, tuple[Field, ...]] = {
    "standard_surface": _fields(
        diffuse_color=("base_color", "base"), metallic=("metalness",), roughness=("specular_roughness",),
        emissive_color=("emission_color", "emission"), opacity=("opacity",), clearcoat=("coat",),
        clearcoat_roughness=("coat_roughness",), ior=("specular_IOR",), transmission=("transmission",),
        normal=("normal",),
    ),
    "open_pbr_surface": _fields(
        diffuse_color=("base_color", "base_weight"), metallic=("base_metalness",), roughness=("specular_roughness",),
        emissive_color=("emission_color", "emission_luminance"), opacity=("geometry_opacity",),
        clearcoat=("coat_weight",), clearcoat_roughness=("coat_roughness",), ior=("specular_ior",),
        transmission=("transmission_weight",), normal=("geometry_normal",),
    ),
    "gltf_pbr": _fields(
        diffuse_color=("base_color",), metallic=("metallic",), roughness=("roughness",), occlusion=("occlusion",),
        emissive_color=("emissive", "emissive_strength"), opacity=("alpha",), clearcoat=("clearcoat",),
        clearcoat_roughness=("clearcoat_roughness",), ior=("ior",), transmission=("transmission",),
        normal=("normal",),
    ),
    "UsdPreviewSurface": _fields(
        diffuse_color=("diffuseColor",), metallic=("metallic",), roughness=("roughness",), occlusion=("occlusion",),
        emissive_color=("emissiveColor",), opacity=("opacity",), opacity_threshold=("opacityThreshold",),
        specular_color=("specularColor",), clearcoat=("clearcoat",), clearcoat_roughness=("clearcoatRoughness",),
        ior=("ior",), normal=("normal",),
    ),
}
_WRAPS = {"periodic": "repeat", "clamp": "clamp", "mirror": "mirror", "constant": "black"}
_SRGB = ("srgb_texture", "srgb_displayp3")
_LINEAR = ("lin_rec709", "raw", "none", "lin_srgb")


@functools.cache
def library() -> Any:
    """The MaterialX standard libraries (node definitions and their node-graph implementations)
    from the package's default search path, loaded once per process and never modified."""
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    return lib


# -- documents ----------------------------------------------------------------------------------


class DocumentError(Exception):
    """A .mtlx file that is missing or does not parse."""


def read_document(file: Path) -> Any:
    """The MaterialX document of `file` with the standard libraries as its data library;
    DocumentError when it is missing or does not parse."""
    doc = mx.createDocument()
    try:
        mx.readFromXmlFile(doc, str(file))
    except Exception as error:  # ExceptionParseError, ExceptionFileMissing: MaterialX's own types
        raise DocumentError(" ".join(str(error).split()) or type(error).__name__) from None
    doc.setDataLibrary(library())
    return doc


def parse_problem(file: Path) -> str | None:
    """None when `file` reads as a MaterialX document, else why not (for hot reload)."""
    try:
        read_document(file)
    except DocumentError as error:
        return f"{file}: MaterialX document does not read: {error}"
    return None


@dataclass(slots=True)
class DocumentUse:
    """What a load read from one .mtlx document: material key -> surfacematerial name, and the
    prims bound into the document whose material could not be made (they use displayColor)."""

    materials: dict[str, str] = field(default_factory=dict)
    fallbacks: set[str] = field(default_factory=set)


# -- graphs: MaterialX elements and USD prims -> Node ---------------------------------------------


def _py(value: Any) -> Any:
    """A MaterialX or Gf value as float / int / bool / str / tuple of floats."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if hasattr(value, "asTuple"):
        return tuple(float(c) for c in value.asTuple())
    try:
        return tuple(float(c) for c in value)
    except TypeError:
        return value


def _defaults(nodedef: Any) -> dict[str, Any]:
    """Input name -> the node definition's default: its value, or for a texture coordinate that
    defaults to the geometry's first UV set (``defaultgeomprop="UV0"``) a texcoord node."""
    return {i.getName(): _default(i) for i in nodedef.getActiveInputs()}


def _default(definition: Any) -> Any:
    if definition.getDefaultGeomPropString() == "UV0":
        texcoord = Node("texcoord", "ND_texcoord_vector2", {"out": "vector2"}, {"index": 0}, where="UV0")
        return Link(texcoord, "out", "vector2")
    return _py(definition.getValue())


class _Scope:
    """Where a MaterialX element's connections are looked up: its parent (the document or a
    node graph) and, inside a node graph, its interface (input name -> value or Link)."""

    def __init__(self, parent: Any, interface: Callable[[str], Any] | None,
                 colorspace: Callable[[str], str] | None = None) -> None:
        self.parent = parent
        self.interface = interface
        #: interface input name -> the colour space authored on it (a filename passed in)
        self.colorspace = colorspace
        self.nodes: dict[str, Node] = {}


class Graphs:
    """Builds :class:`Node` graphs, expanding the nodes the standard library defines as node
    graphs (tiledimage, separate3, place2d, checkerboard...) into the nodes they are made of."""

    def __init__(self, problems: Problems, prim: str | None = None, time: Any = None) -> None:
        self.problems = problems
        #: the material key, for the problems' prim
        self.prim = prim
        self.time = time
        self._usd: dict[str, Node] = {}
        self._graph_scopes: dict[str, _Scope] = {}

    # -- MaterialX documents -----------------------------------------------------------------

    def surface(self, shader: Any, file: Path) -> Node:
        """The surface shader node `shader` of the document read from `file` (not expanded)."""
        nodedef = shader.getNodeDef()
        if nodedef is None:
            raise Unsupported(f"{file}: surface {shader.getName()!r} ({shader.getCategory()}) has no definition "
                              "in the MaterialX libraries")
        scope = _Scope(shader.getDocument(), None)
        return self._node(shader, nodedef, scope, file, guard=True)

    def _node(self, element: Any, nodedef: Any, scope: _Scope, file: Path, guard: bool = False) -> Node:
        name = element.getName()
        if name in scope.nodes:
            return scope.nodes[name]
        node = Node(nodedef.getNodeString(), nodedef.getName(),
                    {o.getName(): o.getType() for o in nodedef.getActiveOutputs()},
                    where=f"{file} node {element.getNamePath()!r}", defaults=_defaults(nodedef))
        scope.nodes[name] = node
        for definition in nodedef.getActiveInputs():
            input_name = definition.getName()
            authored = element.getInput(input_name)
            try:
                node.inputs[input_name] = (node.defaults[input_name] if authored is None
                                           else self._input(authored, scope, file))
                if node.inputs[input_name] is None and authored is not None and authored.getValueString():
                    raise Unsupported(f"{node.where}.{input_name} = {authored.getValueString()!r} is not a "
                                      f"{authored.getType()}")
            except Unsupported as error:
                if not guard:
                    raise
                self.problems.warn(f"{error}; {node.where}.{input_name} uses its default", self.prim,
                                   "MaterialX node")
                node.inputs[input_name] = node.defaults[input_name]
        file_input = element.getInput("file")
        if file_input is not None:
            interface = file_input.getInterfaceName()
            if interface and scope.colorspace is not None:
                node.colorspace = scope.colorspace(interface)
            else:
                node.colorspace = file_input.getActiveColorSpace() or "lin_rec709"
        return node

    def _input(self, element: Any, scope: _Scope, file: Path) -> Any:
        interface = element.getInterfaceName()
        if interface:
            if scope.interface is None:
                raise Unsupported(f"{file}: input {element.getNamePath()!r} names interface input {interface!r} "
                                  "outside a node graph")
            return scope.interface(interface)
        graph_name, node_name, output = element.getNodeGraphString(), element.getNodeName(), element.getOutputString()
        if graph_name:
            graph = element.getDocument().getNodeGraph(graph_name)
            if graph is None:
                raise Unsupported(f"{file}: input {element.getNamePath()!r} names node graph {graph_name!r}, "
                                  "which the document does not hold")
            out = graph.getOutput(output) if output else (graph.getOutputs() or [None])[0]
            if out is None:
                raise Unsupported(f"{file}: node graph {graph_name!r} has no output {output!r}")
            return self._output(out, self._graph_scope(graph, file), file)
        if node_name:
            upstream = scope.parent.getNode(node_name)
            if upstream is None:
                raise Unsupported(f"{file}: input {element.getNamePath()!r} names node {node_name!r}, "
                                  "which is not there")
            return self._link(upstream, output, scope, file)
        if element.getType() == "filename":
            text = element.getValueString()
            if not text:
                return ""
            path = Path(element.getActiveFilePrefix() + text)
            return path if path.is_absolute() else (file.parent / path).resolve()
        return _py(element.getValue())

    def _graph_scope(self, graph: Any, file: Path) -> _Scope:
        key = graph.getNamePath()
        if key not in self._graph_scopes:
            outer = _Scope(graph.getDocument(), None)

            def interface(name: str) -> Any:
                element = graph.getInput(name)
                if element is None:
                    raise Unsupported(f"{file}: node graph {graph.getName()!r} has no input {name!r}")
                return self._input(element, outer, file)

            def colorspace(name: str) -> str:
                element = graph.getInput(name)
                return (element.getActiveColorSpace() if element is not None else "") or "lin_rec709"

            self._graph_scopes[key] = _Scope(graph, interface, colorspace)
        return self._graph_scopes[key]

    def _output(self, out: Any, scope: _Scope, file: Path) -> Any:
        interface = out.getInterfaceName()
        if interface and scope.interface is not None:
            return scope.interface(interface)
        node_name = out.getNodeName()
        if not node_name:
            graph_name = out.getNodeGraphString()
            if graph_name:  # an output passing on another graph's output
                graph = out.getDocument().getNodeGraph(graph_name)
                inner = graph.getOutput(out.getOutputString()) if graph is not None else None
                if inner is not None:
                    return self._output(inner, self._graph_scope(graph, file), file)
            raise Unsupported(f"{file}: output {out.getNamePath()!r} is connected to nothing")
        upstream = scope.parent.getNode(node_name)
        if upstream is None:
            raise Unsupported(f"{file}: output {out.getNamePath()!r} names node {node_name!r}, which is not there")
        return self._link(upstream, out.getOutputString(), scope, file)

    def _link(self, element: Any, output: str, scope: _Scope, file: Path) -> Any:
        nodedef = element.getNodeDef()
        if nodedef is None:
            types = ", ".join(f"{i.getName()}: {i.getType()}" for i in element.getInputs())
            raise Unsupported(f"{file}: node {element.getNamePath()!r} ({element.getCategory()}, type "
                              f"{element.getType()}; {types or 'no inputs'}) has no definition in the MaterialX "
                              "libraries")
        outputs = {o.getName(): o.getType() for o in nodedef.getActiveOutputs()}
        output = output or next(iter(outputs), "out")
        if output not in outputs:
            raise Unsupported(f"{file}: node {element.getNamePath()!r} has no output {output!r}")
        def colorspace(name: str) -> str:
            authored = element.getInput(name)
            if authored is not None and authored.getInterfaceName() and scope.colorspace is not None:
                return scope.colorspace(authored.getInterfaceName())
            return (authored.getActiveColorSpace() if authored is not None else "") or "lin_rec709"

        expanded = self._expand(nodedef, lambda name: self._instance_input(element, nodedef, name, scope, file),
                                output, file, colorspace)
        if expanded is not _NOT_EXPANDED:
            return expanded
        return Link(self._node(element, nodedef, scope, file), output, outputs[output])

    def _instance_input(self, element: Any, nodedef: Any, name: str, scope: _Scope, file: Path) -> Any:
        authored = element.getInput(name)
        if authored is not None:
            return self._input(authored, scope, file)
        definition = nodedef.getActiveInput(name)
        return _default(definition) if definition is not None else None

    def _expand(self, nodedef: Any, interface: Callable[[str], Any], output: str, file: Path,
                colorspace: Callable[[str], str]) -> Any:
        """The inner link of `output` when `nodedef` is implemented as a node graph and not
        evaluated natively; _NOT_EXPANDED otherwise."""
        if nodedef.getNodeString() in NATIVE_NODES:
            return _NOT_EXPANDED
        implementation = nodedef.getImplementation()
        if implementation is None or not implementation.isA(mx.NodeGraph):
            return _NOT_EXPANDED
        cache: dict[str, Any] = {}

        def cached(name: str) -> Any:
            if name not in cache:
                cache[name] = interface(name)
            return cache[name]

        out = implementation.getOutput(output)
        if out is None:
            return _NOT_EXPANDED
        return self._output(out, _Scope(implementation, cached, colorspace), file)

    # -- USD-native networks ---------------------------------------------------------------

    def usd_surface(self, shader: Any) -> Node:
        """The surface node of USD Shader `shader` (info:id a MaterialX node definition)."""
        nodedef = self._usd_nodedef(shader)
        return self._usd_node(shader, nodedef, guard=True)

    def _usd_nodedef(self, shader: Any) -> Any:
        shader_id = str(shader.GetShaderId() or "")
        nodedef = library().getNodeDef(shader_id) if shader_id else None
        if nodedef is None:
            raise Unsupported(f"{shader.GetPath()}: info:id {shader_id!r} is not a node definition of the MaterialX "
                              "libraries")
        return nodedef

    def _usd_node(self, shader: Any, nodedef: Any, guard: bool = False) -> Node:
        path = str(shader.GetPath())
        if path in self._usd:
            return self._usd[path]
        node = Node(nodedef.getNodeString(), nodedef.getName(),
                    {o.getName(): o.getType() for o in nodedef.getActiveOutputs()}, where=path,
                    defaults=_defaults(nodedef))
        self._usd[path] = node
        for definition in nodedef.getActiveInputs():
            name = definition.getName()
            try:
                node.inputs[name] = self._usd_input(shader, name, node.defaults[name])
            except Unsupported as error:
                if not guard:
                    raise
                self.problems.warn(f"{error}; {path}.inputs:{name} uses its default", path, "MaterialX node")
                node.inputs[name] = node.defaults[name]
        file_input = shader.GetInput("file")
        if file_input:
            node.colorspace = str(file_input.GetAttr().GetColorSpace() or "")
        return node

    def _usd_input(self, shader: Any, name: str, default: Any) -> Any:
        usd_input = shader.GetInput(name)
        if not usd_input:
            return default
        sources = usd_input.GetValueProducingAttributes()
        if sources:
            source = sources[0]
            output, kind = UsdShade.Utils.GetBaseNameAndType(source.GetName())
            if kind == UsdShade.AttributeType.Output:
                return self._usd_link(UsdShade.Shader(source.GetPrim()), str(output))
            value = source.Get(self.time)
        else:
            attr = usd_input.GetAttr()
            value = attr.Get(self.time) if attr.HasAuthoredValue() else None
        if value is None:
            return default
        if isinstance(value, Sdf.AssetPath):
            return Path(_resolve(usd_input, value)) if value.path else ""
        return _py(value)

    def _usd_link(self, shader: Any, output: str) -> Any:
        nodedef = self._usd_nodedef(shader)
        outputs = {o.getName(): o.getType() for o in nodedef.getActiveOutputs()}
        if output not in outputs:
            output = next(iter(outputs), "out")
        defaults = _defaults(nodedef)
        def colorspace(name: str) -> str:
            usd_input = shader.GetInput(name)
            return str(usd_input.GetAttr().GetColorSpace() or "") if usd_input else ""

        expanded = self._expand(nodedef, lambda name: self._usd_input(shader, name, defaults.get(name)), output,
                                Path(str(shader.GetPath())), colorspace)
        if expanded is not _NOT_EXPANDED:
            return expanded
        return Link(self._usd_node(shader, nodedef), output, outputs[output])


_NOT_EXPANDED = object()


def usd_surface_shader(material: Any) -> Any:
    """The Shader connected to `material`'s ``outputs:mtlx:surface``, or None."""
    output = material.GetSurfaceOutput("mtlx")
    if not output:
        return None
    for source in output.GetValueProducingAttributes():
        _, kind = UsdShade.Utils.GetBaseNameAndType(source.GetName())
        if kind == UsdShade.AttributeType.Output:
            return UsdShade.Shader(source.GetPrim())
    return None


# -- surfaces -> Material -----------------------------------------------------------------------


class _SurfaceReader:
    """Turns one surface node into a MaterialInfo (see the module docstring)."""

    def __init__(self, surface: Node, key: str, bake_prefix: str, textures: Textures, problems: Problems) -> None:
        self.surface = surface
        self.key = key
        self.bake_prefix = bake_prefix
        self.textures = textures
        self.problems = problems
        self.refs: dict[str, TextureRef] = {}
        self.uv_sets: list[str] = []
        self._pixels: dict[tuple[str, bool], np.ndarray] = {}

    def read(self) -> MaterialInfo:
        fields = SURFACES[self.surface.category]
        values: dict[str, Any] = {}
        for spec in fields:
            values[spec.name] = self.field(spec)
        inputs = self.surface.inputs
        material = Material(textures=self.refs)
        for name, value in values.items():
            if value is None or name == "normal":
                continue
            if name in ("diffuse_color", "specular_color"):
                setattr(material, name, _color(value))
            elif name == "emissive_color":
                setattr(material, name, _color(value, upper=None))
            elif name == "ior":
                material.ior = max(1.0, _float(value))
            else:
                setattr(material, name, float(np.clip(_float(value), 0.0, 1.0)))
        if material.transmission > 0.0:
            # What glass lets through is tinted by its transmission colour (glTF's by the base colour).
            if self.surface.category in ("standard_surface", "open_pbr_surface"):
                tint = self.field(Field("transmission_color", ("transmission_color",), None, "color"))
                if tint is not None:
                    material.transmission_color = _color(tint)
            elif self.surface.category == "gltf_pbr":
                material.transmission_color = material.diffuse_color
        if self.surface.category == "UsdPreviewSurface" and _float(inputs.get("useSpecularWorkflow", 0)) != 1:
            material.specular_color = None
            self.refs.pop("specularColor", None)
        if self.surface.category == "gltf_pbr":
            mode = int(_float(inputs.get("alpha_mode", 0)))
            if mode == 0:  # OPAQUE: alpha is ignored
                material.opacity = 1.0
                self.refs.pop("opacity", None)
            elif mode == 1:  # MASK
                cutoff = inputs.get("alpha_cutoff", 0.5)
                material.opacity_threshold = float(np.clip(_float(cutoff if not isinstance(cutoff, Link) else 0.5),
                                                           0.0, 1.0))
        return MaterialInfo(material=material, uv_sets=self.uv_sets)

    def field(self, spec: Field) -> Any:
        """The constant of `spec` (a stand-in when textured), recording its texture in self.refs;
        None to keep Material's default (a normal)."""
        value = self._product(spec)
        try:
            if uniform(value):
                return None if spec.kind == "normal" else self._evaluate(value, spec, 1)
            if spec.kind == "normal":
                self._normal(value, spec)
                return None
            found = direct(value)
            if found is not None and spec.texture is not None:
                return self._direct(found, spec)
            if spec.texture is None:
                self.problems.once(
                    ("textured", self.surface.where, spec.name),
                    f"{self.surface.where}: {' x '.join(spec.inputs)} varies over the surface, but "
                    f"Material.{spec.name} is a constant; using its mean",
                    self.key, f"textured {spec.name}",
                )
                return self._evaluate(value, spec, MEAN_SIZE)
            return self._bake(value, spec)
        except Unsupported as error:
            self.problems.warn(f"{error}; {self.surface.where}: {' x '.join(spec.inputs)} uses its default",
                               self.key, "MaterialX node")
            self.refs.pop(spec.texture or "", None)
            return None if spec.kind == "normal" else self._product(spec, defaults=True)

    def _product(self, spec: Field, defaults: bool = False) -> Any:
        """The product of the surface inputs of `spec`: a constant, or a Link (a multiply node is
        made when more than one input is connected)."""
        source = self.surface.defaults if defaults else self.surface.inputs
        result: Any = None
        result_type = "float"
        for name in spec.inputs:
            value = source.get(name)
            if value is None:
                value = self.surface.defaults.get(name)
            kind = value.type if isinstance(value, Link) else _kind(value)
            if result is None:
                result, result_type = value, kind
                continue
            if not isinstance(result, Link) and not isinstance(value, Link):
                result = _multiply(result, value)
                result_type = result_type if CHANNELS.get(result_type, 1) >= CHANNELS.get(kind, 1) else kind
                continue
            out_type = result_type if CHANNELS.get(result_type, 1) >= CHANNELS.get(kind, 1) else kind
            node = Node("multiply", f"ND_multiply_{out_type}", {"out": out_type}, {"in1": result, "in2": value},
                        where=f"{self.surface.where} ({' x '.join(spec.inputs)})")
            result, result_type = Link(node, "out", out_type), out_type
        if defaults and isinstance(result, Link):
            return None
        return result

    # -- the three outcomes -------------------------------------------------------------------

    def _evaluate(self, value: Any, spec: Field, size: int) -> Any:
        kind = "color3" if spec.kind == "color" else "float"
        out = Evaluator(Grid.square(size, size), self._image).value(value, kind)
        mean = out.reshape(-1, out.shape[-1]).mean(axis=0)
        return tuple(float(c) for c in mean[:3]) if spec.kind == "color" else float(mean[0])

    def _direct(self, found: Direct, spec: Field) -> Any:
        ref, data = self._image_ref(found, spec)
        assert spec.texture is not None
        self.refs[spec.texture] = ref
        self._uv(found.uv_set)
        default = (0.0, 0.0, 0.0) if spec.kind == "color" else 0.0
        if data is None:  # the file failed: MaterialX's image gives its default
            return _stand_in(np.asarray(ref.fallback) * ref.scale + np.asarray(ref.bias), ref.channel, spec)
        return average(data, ref, spec.kind == "color", default)

    def _image_ref(self, found: Direct, spec: Field) -> tuple[TextureRef, TextureData | None]:
        image = found.image
        file = image.inputs.get("file")
        if not isinstance(file, Path):
            raise Unsupported(f"{image.where}: the image has no file")
        if "<UDIM>" in str(file):
            raise Unsupported(f"{image.where}: UDIM tiled textures ({file}) are not supported")
        key = self.textures.get(file, self._where(image))
        channel = found.channel
        if spec.kind == "float" and channel == "rgb":
            channel = "r"
        default = np.atleast_1d(np.asarray(image.inputs.get("default", 0.0), dtype=np.float64)).ravel()
        fallback = np.concatenate([default, np.zeros(3)])[:3] if default.size > 1 else np.full(3, default[0])
        (su, sv), (tu, tv) = found.uv_scale, found.uv_offset
        ref = TextureRef(
            texture=key,
            channel=channel,
            color_space=self._color_space(image),
            wrap_s=_WRAPS.get(str(image.inputs.get("uaddressmode") or "periodic"), "repeat"),
            wrap_t=_WRAPS.get(str(image.inputs.get("vaddressmode") or "periodic"), "repeat"),
            scale=_four(found.scale),
            bias=_four(found.bias),
            fallback=(float(fallback[0]), float(fallback[1]), float(fallback[2]),
                      float(default[3]) if default.size > 3 else 1.0),
            uv_set=found.uv_set,
            uv_transform=(su, sv, 0.0, tu, tv),
        )
        data = None if self.textures.failed(key) else self.textures.world.textures[key]
        return ref, data

    def _color_space(self, image: Node) -> str:
        space = image.colorspace
        if not space:
            return "auto"
        if space in _SRGB:
            return "sRGB"
        if space in _LINEAR or space.startswith("lin_"):
            return "raw"
        gamma = space.startswith(("g22_", "g18_"))
        self.problems.once(
            ("colorspace", space),
            f"{image.where}: colorspace {space!r} is read as {'sRGB' if gamma else 'linear'} "
            "(srgb_texture and the linear spaces are exact; this is the first such image)",
            self.key, f"colorspace {space}",
        )
        return "sRGB" if gamma else "raw"

    def _bake(self, value: Any, spec: Field, normal_scale: float | tuple[float, float] | None = None) -> Any:
        """Evaluate `value` over the UV square into a texture; the stand-in constant."""
        assert spec.texture is not None
        height, width = self._bake_size(value)
        kind = "color3" if spec.kind in ("color", "normal") else "float"
        pixels = Evaluator(Grid.square(height, width), self._image).value(value, kind)
        pixels = np.ascontiguousarray(np.broadcast_to(pixels, (height, width, pixels.shape[-1])), dtype=np.float32)
        key = f"{self.bake_prefix}#{spec.texture}"
        old = self.textures.world.textures.get(key)
        data = TextureData(pixels=pixels, srgb=False, version=(old.version + 1) if old is not None else 0)
        self.textures.world.textures[key] = data
        sets = uv_sets(value) or ["st"]
        wrap_s, wrap_t = self._wraps(value, kind, height, width)
        ref = TextureRef(texture=key, channel="rgb" if pixels.shape[-1] >= 3 else "r", color_space="raw",
                         wrap_s=wrap_s, wrap_t=wrap_t, uv_set=sets[0])
        if normal_scale is not None:
            sx, sy = normal_scale if isinstance(normal_scale, tuple) else (normal_scale, normal_scale)
            ref.scale, ref.bias = (2.0 * sx, 2.0 * sy, 2.0, 1.0), (-sx, -sy, -1.0, 0.0)
        self.refs[spec.texture] = ref
        for name in sets:
            self._uv(name)
        mean = pixels.reshape(-1, pixels.shape[-1]).mean(axis=0)
        return tuple(float(c) for c in mean[:3]) if spec.kind == "color" else float(mean[0])

    def _wraps(self, value: Any, kind: str, height: int, width: int) -> tuple[str, str]:
        """(wrap_s, wrap_t) of a bake: ``repeat`` along an axis where the graph is periodic over the
        UV square (its values at u = 0 and u = 1 agree to 1/1000), else ``clamp``, so that the
        bilinear lookup does not blend one edge of a ramp into the other."""
        u = (np.arange(width) + 0.5) / width
        v = (np.arange(height) + 0.5) / height
        rows = np.stack([np.stack([np.zeros_like(v), v], -1), np.stack([np.ones_like(v), v], -1)])
        columns = np.stack([np.stack([u, np.zeros_like(u)], -1), np.stack([u, np.ones_like(u)], -1)])
        out = []
        for grid in (rows, columns):
            edges = Evaluator(Grid(grid), self._image).value(value, kind)
            edges = np.broadcast_to(edges, (*grid.shape[:2], edges.shape[-1]))
            out.append("repeat" if np.allclose(edges[0], edges[1], atol=1e-3) else "clamp")
        return out[0], out[1]

    def _bake_size(self, value: Any) -> tuple[int, int]:
        sizes = []
        for image in images(value):
            pixels = self._image(image)
            if pixels is not None:
                sizes.append(pixels.shape[:2])
        if not sizes:
            return PROCEDURAL_SIZE, PROCEDURAL_SIZE
        height, width = max(sizes, key=lambda s: s[0] * s[1])
        return min(int(height), MAX_BAKE_SIZE), min(int(width), MAX_BAKE_SIZE)

    def _normal(self, value: Any, spec: Field) -> None:
        """A normal input: a tangent-space normal map, read directly or baked."""
        node = value.node
        while node.category == "dot" and isinstance(node.inputs.get("in"), Link):
            value = node.inputs["in"]
            node = value.node
        if self.surface.category == "UsdPreviewSurface":  # its normal is the tangent-space vector itself
            found = direct(value)
            if found is not None:
                self._direct(found, spec)
            else:
                self._bake(value, spec)
            return
        if node.category != "normalmap":
            self.problems.warn(
                f"{self.surface.where}: {spec.inputs[0]} is connected to {node.where} ({node.category}), not "
                "through a normalmap; the surface's own normal is used", self.key, "MaterialX normal")
            return
        inner, scale = node.inputs.get("in"), node.inputs.get("scale", 1.0)
        if isinstance(scale, Link):
            if not uniform(scale):
                raise Unsupported(f"{node.where}: a normalmap scale that varies over the surface")
            scale = Evaluator(Grid.square(1, 1), self._image).value(scale, "vector2").reshape(-1)
        s = np.broadcast_to(np.asarray(scale, dtype=np.float64).ravel(), (2,))
        sx, sy = float(s[0]), float(s[1])
        found = direct(inner)
        if found is None:
            self._bake(inner, spec, normal_scale=(sx, sy))
            return
        self._direct(found, spec)
        ref = self.refs["normal"]
        a, b = np.asarray(ref.scale), np.asarray(ref.bias)
        factor = np.array([2 * sx, 2 * sy, 2.0, 1.0])
        offset = np.array([-sx, -sy, -1.0, 0.0])
        ref.scale, ref.bias = _four(a * factor), _four(b * factor + offset)
        ref.color_space = "raw" if ref.color_space == "auto" else ref.color_space

    # -- images -------------------------------------------------------------------------------

    def _image(self, node: Node) -> np.ndarray | None:
        """Pixels of an image node for the evaluator: (h, w, c) float64, linear (sRGB decoded
        where its colour space says so; "auto": 8-bit sRGB files read as a colour), or None when
        its file is missing or unreadable."""
        file = node.inputs.get("file")
        if not isinstance(file, Path):
            return None
        key = self.textures.get(file, self._where(node))
        if self.textures.failed(key):
            return None
        data = self.textures.world.textures[key]
        space = self._color_space(node)
        color = next(iter(node.outputs.values()), "color3") in ("color3", "color4")
        srgb = space == "sRGB" or (space == "auto" and color and data.srgb and data.pixels.dtype == np.uint8)
        cached = self._pixels.get((key, srgb))
        if cached is None:
            pixels = data.pixels.astype(np.float64)
            if data.pixels.dtype == np.uint8:
                pixels /= 255.0
            if srgb:
                rgb = pixels[..., :3]
                pixels[..., :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
            cached = self._pixels[(key, srgb)] = pixels
        return cached

    def _where(self, image: Node) -> str:
        """Where an image's file is named, for Textures' messages (whose prim is the text before
        the first dot): the material key, the node and the document; or the prim's input."""
        document, separator, node = image.where.partition(" node ")
        if separator:
            return f"{self.key}.{node.strip(chr(39))}.file in {document}"
        return f"{image.where}.inputs:file"

    def _uv(self, name: str) -> None:
        if name not in self.uv_sets:
            self.uv_sets.append(name)


def _kind(value: Any) -> str:
    if isinstance(value, tuple | list):
        return {2: "vector2", 3: "color3", 4: "color4"}.get(len(value), "float")
    return "float"


def _multiply(a: Any, b: Any) -> Any:
    product = np.asarray(a, dtype=np.float64) * np.asarray(b, dtype=np.float64)
    return float(product) if product.ndim == 0 else tuple(float(c) for c in product)


def _float(value: Any) -> float:
    array = np.atleast_1d(np.asarray(value, dtype=np.float64)).ravel()
    return float(array.mean()) if array.size else 0.0


def _color(value: Any, upper: float | None = 1.0) -> tuple[float, float, float]:
    array = np.atleast_1d(np.asarray(value, dtype=np.float64)).ravel()
    rgb = np.full(3, array[0]) if array.size == 1 else array[:3]
    rgb = np.maximum(rgb, 0.0) if upper is None else np.clip(rgb, 0.0, upper)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))


def _four(values: Any) -> tuple[float, float, float, float]:
    a = np.asarray(values, dtype=np.float64).ravel()
    return (float(a[0]), float(a[1]), float(a[2]), float(a[3]))


def _stand_in(value: np.ndarray, channel: str, spec: Field) -> Any:
    if spec.kind == "color":
        return (float(value[0]), float(value[1]), float(value[2]))
    return float(value["rgba".index(channel)] if channel in ("r", "g", "b", "a") else value[0])


# -- the reader a load uses ---------------------------------------------------------------------


class MaterialXReader:
    """Reads MaterialX materials for one load (or one reload): documents once per file, the
    material of each (document, surfacematerial) once, copied under every key that binds it."""

    def __init__(self, textures: Textures, problems: Problems, time: Any = None) -> None:
        self.textures = textures
        self.problems = problems
        self.time = time
        #: .mtlx file -> what was read from it (for hot reload to watch and re-read)
        self.uses: dict[Path, DocumentUse] = {}
        self._documents: dict[Path, Any] = {}
        self._materials: dict[tuple[Path, str], MaterialInfo | None] = {}

    # -- USD-native ---------------------------------------------------------------------------

    def usd(self, material: Any, shader: Any) -> MaterialInfo | None:
        """The Material of UsdShade.Material `material` whose mtlx surface is `shader`, or None
        (warned) when its surface cannot be read."""
        key = str(material.GetPath())
        graphs = Graphs(self.problems, key, self.time)
        try:
            surface = graphs.usd_surface(shader)
        except Unsupported as error:
            self.problems.warn(f"{key}: {error}; its gprims use their displayColor", key, "MaterialX material")
            return None
        return self._surface(surface, key, key, f"{shader.GetPath()}")

    # -- documents ----------------------------------------------------------------------------

    def referenced(self, key: str, file: Path, name: str, prim: str) -> MaterialInfo | None:
        """The Material of surfacematerial `name` in .mtlx `file`, for binding target `key`
        (bound by gprim `prim`), or None (warned once per document) when it cannot be read."""
        use = self.uses.setdefault(file, DocumentUse())
        cached = (file, name)
        if cached not in self._materials:
            self._materials[cached] = self._read_referenced(key, file, name)
        info = self._materials[cached]
        if info is None:
            use.fallbacks.add(prim)
            return None
        use.materials[key] = name
        material = replace(info.material, textures={k: replace(v) for k, v in info.material.textures.items()})
        return MaterialInfo(material=material, uv_sets=list(info.uv_sets))

    def document(self, file: Path, key: str) -> Any:
        """The document of `file`, read once; None (warned once) when it does not read."""
        if file not in self._documents:
            try:
                self._documents[file] = read_document(file)
            except DocumentError as error:
                self._documents[file] = None
                missing = not file.is_file()
                self.problems.warn(
                    f"{key}: MaterialX document {file} {'is missing' if missing else f'does not read: {error}'}; "
                    "the gprims bound into it use their displayColor", key, "MaterialX document")
        return self._documents[file]

    def _read_referenced(self, key: str, file: Path, name: str) -> MaterialInfo | None:
        doc = self.document(file, key)
        if doc is None:
            return None
        material = doc.getNode(name)
        if material is None or material.getCategory() != "surfacematerial":
            found = ", ".join(m.getName() for m in doc.getMaterialNodes()) or "none"
            self.problems.warn(f"{key}: {file} holds no surfacematerial {name!r} (it has: {found}); the gprims bound "
                               "to it use their displayColor", key, "MaterialX material")
            return None
        shader_input = material.getInput("surfaceshader")
        shader = shader_input.getConnectedNode() if shader_input is not None else None
        if shader is None:
            self.problems.warn(f"{key}: {file} surfacematerial {name!r} has no surfaceshader; the gprims bound to "
                               "it use their displayColor", key, "MaterialX material")
            return None
        graphs = Graphs(self.problems, key)
        try:
            surface = graphs.surface(shader, file)
        except (Unsupported, mx.Exception) as error:  # mx.Exception: the library's own (a cycle...)
            self.problems.warn(f"{key}: {error}; the gprims bound to it use their displayColor", key,
                               "MaterialX material")
            return None
        return self._surface(surface, key, f"{file}#{name}", f"{file} surface {shader.getName()!r}")

    # -- shared ---------------------------------------------------------------------------------

    def _surface(self, surface: Node, key: str, bake_prefix: str, where: str) -> MaterialInfo | None:
        if surface.category not in SURFACES:
            self.problems.warn(
                f"{key}: {where} is a {surface.category} ({surface.nodedef}); Speculum reads "
                f"{', '.join(SURFACES)} surfaces; its gprims use their displayColor", key,
                f"MaterialX {surface.category}")
            return None
        return _SurfaceReader(surface, key, bake_prefix, self.textures, self.problems).read()


def referenced_document(stage: Any, target: Any) -> tuple[Path, str, str] | None:
    """(the .mtlx file, the surfacematerial name, the path of the referencing prim) when binding
    target `target` lies under a prim that references a .mtlx document, else None.

    The file is the reference's asset path anchored at the layer that authored it; the name is the
    target's path below the referencing prim, last element. Of several .mtlx references on one
    prim, the first whose document holds that name (else the first)."""
    for ancestor in target.GetPrefixes()[::-1]:
        prim = stage.GetPrimAtPath(ancestor)
        if not prim or ancestor == target:
            continue
        files = []
        for spec in prim.GetPrimStack():
            for ref in spec.referenceList.GetAddedOrExplicitItems():
                asset = str(ref.assetPath)
                if asset.lower().endswith(".mtlx"):
                    files.append(Path(spec.layer.ComputeAbsolutePath(asset)))
        if not files:
            continue
        name = target.name
        files = list(dict.fromkeys(files))
        if len(files) == 1:
            return files[0], name, str(ancestor)
        for file in files:
            holder = _names(file)
            if holder is not None and name in holder:
                return file, name, str(ancestor)
        return files[0], name, str(ancestor)
    return None


def _names(file: Path) -> set[str] | None:
    """The surfacematerial names of `file` (a quick read, for choosing among references)."""
    try:
        doc = mx.createDocument()
        mx.readFromXmlFile(doc, str(file))
    except Exception:
        return None
    return {m.getName() for m in doc.getMaterialNodes()}
