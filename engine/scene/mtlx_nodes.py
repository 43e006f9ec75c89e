"""MaterialX node graphs as plain data, and a numpy evaluator of them over the UV square.

engine/scene/materialx.py builds a :class:`Node` graph from a .mtlx document or a USD-native
MaterialX network (the nodes that the standard library implements as node graphs already
expanded into the nodes they are made of), then asks this module what one surface input is:

- :func:`uniform`: whether a graph reads no texture coordinate or image, so that it is one value
  (:func:`evaluate` on a 1 x 1 grid gives it);
- :func:`direct`: whether it is one image read through its texture coordinates, with at most an
  affine map of the coordinates (``tiledimage``'s tiling and offset, a texcoord multiplied by a
  constant) and of the value (a multiply / add / subtract / divide by constants, an ``extract`` of
  one channel): such a graph is exactly a TextureRef (uv_transform, scale, bias, channel);
- :func:`evaluate`: anything else, evaluated per texel on a :class:`Grid` of UVs (the bake).

Values are float64 arrays of shape (H, W, C), or (1, 1, C) for uniform values, with C the
channel count of the MaterialX type (float 1, vector2 2, color3 / vector3 3, color4 / vector4 4).
Images are sampled bilinearly (``filtertype = closest``: nearest) with MaterialX's address modes,
V up (v = 0 is the bottom row of the file, as in MaterialX and USD). The node set evaluated is
:data:`NATIVE` (the math, compositing and texture nodes that the standard library implements in
code rather than as node graphs); any other node raises :class:`Unsupported`, which names it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: MaterialX type -> channel count of its values.
CHANNELS = {"float": 1, "integer": 1, "boolean": 1, "vector2": 2, "vector3": 3, "color3": 3,
            "vector4": 4, "color4": 4}


class Unsupported(Exception):
    """A node or value the reader cannot turn into material data; the message names the node."""


@dataclass(slots=True, eq=False)
class Node:
    """One MaterialX node: its category (``image``, ``multiply``...), the name of its node
    definition, output name -> type, and input name -> constant or :class:`Link`.

    Constants are float, int, bool, str, a tuple of floats, or a Path (a resolved filename).
    where: the node for messages (a prim path, or ``file node 'graph/name'``). colorspace: that of
    its ``file`` input (``srgb_texture``, ``lin_rec709``..., or ``""`` when unknown: "auto").
    """

    category: str
    nodedef: str
    outputs: dict[str, str]
    inputs: dict[str, Any] = field(default_factory=dict)
    where: str = ""
    colorspace: str = ""
    #: input name -> its node definition's default (what a broken input falls back to)
    defaults: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True, eq=False)
class Link:
    """Output `output` (of type `type`) of `node`."""

    node: Node
    output: str
    type: str


@dataclass(slots=True)
class Grid:
    """UV coordinates of texel centres: uv (H, W, 2), row 0 at the top (v near 1)."""

    uv: np.ndarray

    @staticmethod
    def square(height: int, width: int) -> Grid:
        """The texel centres of an image of `height` x `width` over the UV square."""
        u = (np.arange(width) + 0.5) / width
        v = 1.0 - (np.arange(height) + 0.5) / height
        uu, vv = np.meshgrid(u, v)
        return Grid(np.stack([uu, vv], axis=-1))


# -- structure ------------------------------------------------------------------------------------

_UV_NODES = ("texcoord", "geompropvalue", "image")


def uniform(value: Any) -> bool:
    """Whether `value` (a constant or a Link) is the same at every texel."""
    if not isinstance(value, Link):
        return True
    return _uniform(value.node, {})


def _uniform(node: Node, seen: dict[int, bool]) -> bool:
    if id(node) in seen:
        return seen[id(node)]
    seen[id(node)] = True  # a cycle (reported by the evaluator) does not recurse here forever
    result = node.category not in _UV_NODES and all(
        not isinstance(v, Link) or _uniform(v.node, seen) for v in node.inputs.values()
    )
    seen[id(node)] = result
    return result


def images(value: Any) -> list[Node]:
    """The image nodes `value` reads, each once, in the order met."""
    out: dict[int, Node] = {}
    stack = [value]
    seen: set[int] = set()
    while stack:
        item = stack.pop()
        if not isinstance(item, Link) or id(item.node) in seen:
            continue
        seen.add(id(item.node))
        if item.node.category == "image":
            out[id(item.node)] = item.node
        stack.extend(item.node.inputs.values())
    return list(out.values())


def uv_sets(value: Any) -> list[str]:
    """The UV sets (primvar names) the texture coordinates of `value` read: ``st`` for texcoord
    index 0 (``st1``... for the others), a vector2 geompropvalue's ``geomprop``."""
    out: list[str] = []
    stack, seen = [value], set()
    while stack:
        item = stack.pop()
        if not isinstance(item, Link) or id(item.node) in seen:
            continue
        seen.add(id(item.node))
        name = uv_set(item.node)
        if name is not None and name not in out:
            out.append(name)
        stack.extend(item.node.inputs.values())
    return out


def uv_set(node: Node) -> str | None:
    """The primvar a texcoord or vector2 geompropvalue node reads, else None."""
    if node.category == "texcoord":
        index = int(node.inputs.get("index", 0) or 0)
        return "st" if index == 0 else f"st{index}"
    if node.category == "geompropvalue" and node.outputs.get("out") == "vector2":
        return str(node.inputs.get("geomprop") or "st")
    return None


# -- direct textures ----------------------------------------------------------------------------


@dataclass(slots=True)
class Direct:
    """An image read as-is up to affine maps: value = texel[channel] * scale + bias (per channel,
    after decoding), at uv' = uv * uv_scale + uv_offset of UV set `uv_set`."""

    image: Node
    channel: str = "rgb"
    scale: np.ndarray = field(default_factory=lambda: np.ones(4))
    bias: np.ndarray = field(default_factory=lambda: np.zeros(4))
    uv_scale: tuple[float, float] = (1.0, 1.0)
    uv_offset: tuple[float, float] = (0.0, 0.0)
    uv_set: str = "st"


_AFFINE = ("multiply", "divide", "add", "subtract")
_PASS = ("dot",)


def direct(value: Any, depth: int = 0) -> Direct | None:
    """`value` as a :class:`Direct` image read, or None when it is something else."""
    if not isinstance(value, Link) or depth > 64:
        return None
    node = value.node
    if node.category in _PASS:
        return direct(node.inputs.get("in"), depth + 1)
    if node.category == "image":
        coordinates = _uv_affine(node.inputs.get("texcoord"))
        if coordinates is None:
            return None
        uv_set_name, scale, offset = coordinates
        channel = "r" if CHANNELS.get(value.type, 3) == 1 else "rgb"
        return Direct(node, channel, uv_scale=scale, uv_offset=offset, uv_set=uv_set_name)
    if node.category == "extract":
        inner = direct(node.inputs.get("in"), depth + 1)
        index = node.inputs.get("index", 0)
        if inner is None or inner.channel != "rgb" or isinstance(index, Link):
            return None
        inner.channel = "rgba"[int(index)] if 0 <= int(index) < 4 else "r"
        return inner
    if node.category in _AFFINE:
        a, b = node.inputs.get("in1"), node.inputs.get("in2")
        count = CHANNELS.get(value.type, 4)
        if isinstance(a, Link) and not isinstance(b, Link) and b is not None:
            multiplicative = node.category in ("multiply", "divide")
            inner, constant, left = direct(a, depth + 1), _vec4(b, multiplicative, count), False
        elif isinstance(b, Link) and not isinstance(a, Link) and a is not None and node.category != "divide":
            inner, constant, left = direct(b, depth + 1), _vec4(a, node.category == "multiply", count), True
        else:
            return None
        if inner is None:
            return None
        if node.category == "multiply":
            inner.scale, inner.bias = inner.scale * constant, inner.bias * constant
        elif node.category == "divide":
            if np.any(constant == 0):
                return None
            inner.scale, inner.bias = inner.scale / constant, inner.bias / constant
        elif node.category == "add":
            inner.bias = inner.bias + constant
        elif left:  # constant - image
            inner.scale, inner.bias = -inner.scale, constant - inner.bias
        else:
            inner.bias = inner.bias - constant
        return inner
    return None


def _vec4(value: Any, multiplicative: bool, count: int) -> np.ndarray:
    """A constant as 4 channels for an affine map of a value of `count` channels: a float applies
    to all of them (all four for a single channel, which may be read from any); the channels the
    value does not have (alpha of a colour3) are untouched: 1 for a scale, 0 for a bias."""
    array = np.atleast_1d(np.asarray(value, dtype=np.float64)).ravel()
    rest = 1.0 if multiplicative else 0.0
    if count == 1:
        return np.full(4, array[0])
    if array.size == 1:
        array = np.full(count, array[0])
    return np.concatenate([array[:count], np.full(4 - min(array.size, count), rest)])[:4]


def _uv_affine(value: Any, depth: int = 0) -> tuple[str, tuple[float, float], tuple[float, float]] | None:
    """(uv set, scale, offset) when `value` (an image's texcoord) is an affine map of one UV set."""
    if depth > 64:
        return None
    if value is None:
        return "st", (1.0, 1.0), (0.0, 0.0)
    if not isinstance(value, Link):
        return None  # a constant coordinate: one texel everywhere, baked
    node = value.node
    name = uv_set(node)
    if name is not None:
        return name, (1.0, 1.0), (0.0, 0.0)
    if node.category in _PASS:
        return _uv_affine(node.inputs.get("in"), depth + 1)
    if node.category not in _AFFINE:
        return None
    a, b = node.inputs.get("in1"), node.inputs.get("in2")
    if not isinstance(a, Link) or isinstance(b, Link) or b is None:
        return None
    inner = _uv_affine(a, depth + 1)
    if inner is None:
        return None
    name, (su, sv), (tu, tv) = inner
    c = np.broadcast_to(np.asarray(b, dtype=np.float64).ravel(), (2,))
    if node.category == "multiply":
        return name, (su * c[0], sv * c[1]), (tu * c[0], tv * c[1])
    if node.category == "divide":
        if np.any(c == 0):
            return None
        return name, (su / c[0], sv / c[1]), (tu / c[0], tv / c[1])
    if node.category == "add":
        return name, (su, sv), (tu + c[0], tv + c[1])
    return name, (su, sv), (tu - c[0], tv - c[1])


# -- evaluation ---------------------------------------------------------------------------------

#: (texture pixels (h, w, c) float64 decoded to linear, or None when the file failed) for an
#: image node; supplied by the caller, which decodes each file once (engine/scene/textures.py).
ImageSource = Callable[[Node], "np.ndarray | None"]


def constant(value: Any, type_name: str) -> np.ndarray:
    """A constant as a (1, 1, C) array of MaterialX type `type_name`."""
    count = CHANNELS.get(type_name, 1)
    if isinstance(value, str | Path) or value is None:
        return np.zeros((1, 1, count))
    array = np.atleast_1d(np.asarray(value, dtype=np.float64)).ravel()
    if array.size == 1 and count > 1:
        array = np.full(count, array[0])
    return array[:count].reshape(1, 1, -1)


class Evaluator:
    """Evaluates links over a grid, each node once per grid (see the module docstring)."""

    def __init__(self, grid: Grid, source: ImageSource) -> None:
        self.grid = grid
        self.source = source
        self._done: dict[tuple[int, str], np.ndarray] = {}
        self._busy: set[tuple[int, str]] = set()

    def value(self, value: Any, type_name: str) -> np.ndarray:
        """`value` (a constant or a Link) as an array of `type_name`'s channel count."""
        if not isinstance(value, Link):
            return constant(value, type_name)
        key = (id(value.node), value.output)
        if key not in self._done:
            if key in self._busy:
                raise Unsupported(f"{value.node.where}: the node graph has a cycle through this node")
            self._busy.add(key)
            try:
                self._done[key] = self._node(value.node, value.output)
            finally:
                self._busy.discard(key)
        return _channels(self._done[key], CHANNELS.get(type_name, 1))

    def input(self, node: Node, name: str, type_name: str | None = None) -> np.ndarray:
        value = node.inputs.get(name)
        if type_name is None:
            type_name = value.type if isinstance(value, Link) else _type_of(value)
        return self.value(value, type_name)

    def _node(self, node: Node, output: str) -> np.ndarray:
        operation = NATIVE.get(node.category)
        if operation is None:
            raise Unsupported(f"{node.where}: {node.category!r} nodes ({node.nodedef}) are not evaluated by Speculum")
        out_type = node.outputs.get(output) or next(iter(node.outputs.values()), "float")
        result = operation(self, node, out_type)
        return np.asarray(result, dtype=np.float64)


def _type_of(value: Any) -> str:
    if isinstance(value, tuple | list):
        return {2: "vector2", 3: "color3", 4: "color4"}.get(len(value), "float")
    return "float"


def _channels(array: np.ndarray, count: int) -> np.ndarray:
    """`array` with `count` channels: a single channel is replicated, extra ones dropped, missing
    ones zero (alpha one)."""
    have = array.shape[-1]
    if have == count:
        return array
    if have == 1:
        return np.repeat(array, count, axis=-1)
    if have > count:
        return array[..., :count]
    pad = [np.zeros_like(array[..., :1])] * (count - have)
    if count == 4:
        pad[-1] = np.ones_like(array[..., :1])
    return np.concatenate([array, *pad], axis=-1)


def _arith(function: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> Callable[..., np.ndarray]:
    def run(ev: Evaluator, node: Node, out: str) -> np.ndarray:
        return function(ev.input(node, "in1", out), ev.input(node, "in2", out))
    return run


def _unary(function: Callable[[np.ndarray], np.ndarray]) -> Callable[..., np.ndarray]:
    def run(ev: Evaluator, node: Node, out: str) -> np.ndarray:
        return function(ev.input(node, "in", out))
    return run


def _safe_divide(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b == 0, 0.0, a / np.where(b == 0, 1.0, b))


def _modulo(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # GLSL mod: a - b * floor(a / b) (MaterialX's genglsl `mx_mod`)
    return a - b * np.floor(_safe_divide(a, b))


def _mix(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    mix_type = node.inputs["mix"].type if isinstance(node.inputs.get("mix"), Link) else _type_of(node.inputs.get("mix"))
    fg, bg, amount = ev.input(node, "fg", out), ev.input(node, "bg", out), ev.input(node, "mix", mix_type)
    return bg + (fg - bg) * amount


def _clamp(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    return np.minimum(np.maximum(ev.input(node, "in", out), ev.input(node, "low")), ev.input(node, "high"))


def _image(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    count = CHANNELS.get(out, 3)
    default = ev.input(node, "default", out)
    texcoord = node.inputs.get("texcoord")
    uv = ev.grid.uv if texcoord is None else ev.value(texcoord, "vector2")
    uv = np.broadcast_to(uv, (*ev.grid.uv.shape[:2], 2))
    pixels = ev.source(node)
    if pixels is None:
        return np.broadcast_to(default, (*uv.shape[:2], count)).copy()
    pixels = _channels(pixels, count)
    nearest = node.inputs.get("filtertype") == "closest"
    return sample(pixels, uv, str(node.inputs.get("uaddressmode") or "periodic"),
                  str(node.inputs.get("vaddressmode") or "periodic"), default.reshape(-1), nearest)


def sample(pixels: np.ndarray, uv: np.ndarray, u_mode: str, v_mode: str, default: np.ndarray,
           nearest: bool = False) -> np.ndarray:
    """Bilinear (or nearest) lookup of (h, w, c) `pixels` (row 0 at the top) at (H, W, 2) `uv`,
    with MaterialX address modes (periodic, clamp, mirror, constant: `default` outside [0, 1])."""
    h, w = pixels.shape[:2]
    x = uv[..., 0] * w - 0.5
    y = (1.0 - uv[..., 1]) * h - 0.5
    if nearest:
        xi, yi = np.floor(x + 0.5).astype(np.int64), np.floor(y + 0.5).astype(np.int64)
        result = pixels[_wrap(yi, h, v_mode), _wrap(xi, w, u_mode)]
    else:
        x0, y0 = np.floor(x), np.floor(y)
        fx, fy = (x - x0)[..., None], (y - y0)[..., None]
        x0i, y0i = x0.astype(np.int64), y0.astype(np.int64)
        xa, xb = _wrap(x0i, w, u_mode), _wrap(x0i + 1, w, u_mode)
        ya, yb = _wrap(y0i, h, v_mode), _wrap(y0i + 1, h, v_mode)
        top = pixels[ya, xa] * (1 - fx) + pixels[ya, xb] * fx
        bottom = pixels[yb, xa] * (1 - fx) + pixels[yb, xb] * fx
        result = top * (1 - fy) + bottom * fy
    outside = np.zeros(uv.shape[:2], dtype=bool)
    if u_mode == "constant":
        outside |= (uv[..., 0] < 0) | (uv[..., 0] > 1)
    if v_mode == "constant":
        outside |= (uv[..., 1] < 0) | (uv[..., 1] > 1)
    if outside.any():
        result = np.where(outside[..., None], default, result)
    return result


def _wrap(index: np.ndarray, size: int, mode: str) -> np.ndarray:
    if mode == "periodic":
        return np.mod(index, size)
    if mode == "mirror":
        period = np.mod(index, 2 * size)
        return np.where(period < size, period, 2 * size - 1 - period)
    return np.clip(index, 0, size - 1)  # clamp, and constant (outside handled by the caller)


def _texcoord(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    return _channels(ev.grid.uv, CHANNELS.get(out, 2))


def _geompropvalue(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    if out == "vector2":
        return ev.grid.uv
    raise Unsupported(f"{node.where}: geompropvalue {node.inputs.get('geomprop')!r} of type {out} varies over "
                      "the mesh, not over its UVs, and cannot be baked into a texture")


def _extract(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    source = node.inputs.get("in")
    array = ev.value(source, source.type if isinstance(source, Link) else _type_of(source))
    index = int(np.asarray(ev.input(node, "index", "integer")).ravel()[0])
    return array[..., min(max(index, 0), array.shape[-1] - 1) : min(max(index, 0), array.shape[-1] - 1) + 1]


def _combine(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    parts = []
    for name in ("in1", "in2", "in3", "in4"):
        if name in node.inputs:
            value = node.inputs[name]
            parts.append(ev.value(value, value.type if isinstance(value, Link) else _type_of(value)))
    shape = np.broadcast_shapes(*(p.shape[:2] for p in parts))
    return _channels(np.concatenate([np.broadcast_to(p, (*shape, p.shape[-1])) for p in parts], axis=-1),
                     CHANNELS.get(out, 3))


def _compare(test: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> Callable[..., np.ndarray]:
    def run(ev: Evaluator, node: Node, out: str) -> np.ndarray:
        chosen = test(ev.input(node, "value1", "float"), ev.input(node, "value2", "float"))
        return np.where(chosen, ev.input(node, "in1", out), ev.input(node, "in2", out))
    return run


def _ramp(axis: int, first: str, second: str) -> Callable[..., np.ndarray]:
    def run(ev: Evaluator, node: Node, out: str) -> np.ndarray:
        t = np.clip(_coordinates(ev, node)[..., axis : axis + 1], 0.0, 1.0)
        a, b = ev.input(node, first, out), ev.input(node, second, out)
        return a + (b - a) * t
    return run


def _split(axis: int, first: str, second: str) -> Callable[..., np.ndarray]:
    def run(ev: Evaluator, node: Node, out: str) -> np.ndarray:
        t = _coordinates(ev, node)[..., axis : axis + 1]
        step = (t >= ev.input(node, "center", "float")).astype(np.float64)  # mx_aastep without its filter width
        a, b = ev.input(node, first, out), ev.input(node, second, out)
        return a + (b - a) * step
    return run


def _coordinates(ev: Evaluator, node: Node) -> np.ndarray:
    texcoord = node.inputs.get("texcoord")
    return ev.grid.uv if texcoord is None else ev.value(texcoord, "vector2")


def _remap(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    x = ev.input(node, "in", out)
    in_low, in_high = ev.input(node, "inlow"), ev.input(node, "inhigh")
    out_low, out_high = ev.input(node, "outlow"), ev.input(node, "outhigh")
    return out_low + _safe_divide(x - in_low, in_high - in_low) * (out_high - out_low)


def _smoothstep(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    x, low, high = ev.input(node, "in", out), ev.input(node, "low"), ev.input(node, "high")
    t = np.clip(_safe_divide(x - low, high - low), 0.0, 1.0)
    return np.where(x >= high, 1.0, np.where(x <= low, 0.0, t * t * (3 - 2 * t)))


def _rotate2d(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    uv, degrees = ev.input(node, "in", "vector2"), ev.input(node, "amount", "float")
    angle = np.radians(degrees[..., 0])
    c, s = np.cos(angle), np.sin(angle)
    x, y = uv[..., 0], uv[..., 1]  # as MaterialX's genglsl mx_rotate_vector2 (clockwise for amount > 0)
    return np.stack(np.broadcast_arrays(c * x + s * y, -s * x + c * y), axis=-1)


def _luminance(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    color = ev.input(node, "in", out)
    coefficients = ev.input(node, "lumacoeffs", "color3").reshape(-1)
    luma = (color[..., :3] * coefficients).sum(axis=-1, keepdims=True)
    return np.concatenate([luma, luma, luma, color[..., 3:]], axis=-1)


def _dotproduct(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    a = node.inputs.get("in1")
    kind = a.type if isinstance(a, Link) else _type_of(a)
    return (ev.input(node, "in1", kind) * ev.input(node, "in2", kind)).sum(axis=-1, keepdims=True)


def _magnitude(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    value = node.inputs.get("in")
    kind = value.type if isinstance(value, Link) else _type_of(value)
    return np.linalg.norm(ev.input(node, "in", kind), axis=-1, keepdims=True)


def _normalize(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    x = ev.input(node, "in", out)
    length = np.linalg.norm(x, axis=-1, keepdims=True)
    return _safe_divide(x, length)


def _invert(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    return ev.input(node, "amount", out) - ev.input(node, "in", out)


def _power(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return np.nan_to_num(np.power(a, b), nan=0.0, posinf=0.0, neginf=0.0)


def _constant(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    return ev.input(node, "value", out)


def _passthrough(ev: Evaluator, node: Node, out: str) -> np.ndarray:
    value = node.inputs.get("in")
    return ev.value(value, value.type if isinstance(value, Link) else out)


def _log(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.nan_to_num(np.log(x), nan=0.0, neginf=0.0)


def _sqrt(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.maximum(x, 0.0))


#: category -> evaluation: the nodes the bake evaluates (the rest of the standard library's
#: nodes are node graphs of these, expanded by engine/scene/materialx.py before evaluation).
NATIVE: dict[str, Callable[[Evaluator, Node, str], np.ndarray]] = {
    "constant": _constant,
    "dot": _passthrough,
    "convert": _passthrough,
    "image": _image,
    "texcoord": _texcoord,
    "geompropvalue": _geompropvalue,
    "add": _arith(np.add),
    "subtract": _arith(np.subtract),
    "multiply": _arith(np.multiply),
    "divide": _arith(_safe_divide),
    "modulo": _arith(_modulo),
    "power": _arith(_power),
    "min": _arith(np.minimum),
    "max": _arith(np.maximum),
    "mix": _mix,
    "clamp": _clamp,
    "absval": _unary(np.abs),
    "floor": _unary(np.floor),
    "ceil": _unary(np.ceil),
    "round": _unary(np.round),
    "sign": _unary(np.sign),
    "sin": _unary(np.sin),
    "cos": _unary(np.cos),
    "tan": _unary(np.tan),
    "sqrt": _unary(_sqrt),
    "exp": _unary(np.exp),
    "ln": _unary(_log),
    "invert": _invert,
    "normalize": _normalize,
    "magnitude": _magnitude,
    "dotproduct": _dotproduct,
    "luminance": _luminance,
    "extract": _extract,
    "combine2": _combine,
    "combine3": _combine,
    "combine4": _combine,
    "ifgreater": _compare(np.greater),
    "ifgreatereq": _compare(np.greater_equal),
    "ifequal": _compare(np.equal),
    "ramplr": _ramp(0, "valuel", "valuer"),
    "ramptb": _ramp(1, "valueb", "valuet"),
    "splitlr": _split(0, "valuel", "valuer"),
    "splittb": _split(1, "valueb", "valuet"),
    "remap": _remap,
    "smoothstep": _smoothstep,
    "rotate2d": _rotate2d,
}
