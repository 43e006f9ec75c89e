"""Texture assets -> TextureData, decoded once per asset with OpenImageIO and shared through World.textures.

A texture is keyed by its resolved path (``str``, Sdf.AssetPath.resolvedPath: an absolute file path,
``/a/model.usdz[textures/color.png]`` for a file inside a package, or whatever a resolver names);
every material input and dome light that names the asset shares the one decoded image. A regular
file on disk is decoded where it is; any other asset is read through USD's resolver
(``Ar.GetResolver().OpenAsset``) in chunks into a private temporary file of the same extension and
decoded from there with the same code (OpenImageIO's in-memory IOProxy is not reachable from its
Python binding, and a second decoder would read 16-bit, EXR and HDR files differently), after which
the file is removed. An asset of more than :data:`MAX_ASSET_BYTES` is an error.

Pixels keep the file's layout: (H, W, C) with C in 1..4 (extra channels dropped), row 0 at the
top; uint8 for 8-bit files, float32 for everything else (16-bit integers are scaled to [0, 1], half
and float files kept as values).

A file that is missing or cannot be decoded gets a checker instead (:func:`checker`: magenta and
black, impossible to mistake for a material), under the same key, so the scene still shows where
the texture should be, and a later reload of the real file replaces it. A missing file (or an asset
the resolver cannot open: a package without that entry) is one warning; an unreadable one (corrupt,
truncated, unknown format) one error; each once per file. So is a path that is not a regular file
(a named pipe would block the read forever).

Budget: an image whose edge exceeds :data:`MAX_EDGE` (a few hundred bytes of PNG can declare
16k x 16k pixels: 1 GB decoded) is read a band of rows at a time and box-filtered down by the
smallest integer factor that fits, so the memory held stays that of the result (a warning says so);
a mip-mapped file uses its first level that fits instead. Float images have non-finite texels set to
0 and are clamped to the half-float range they are uploaded in (a warning counts them).

UDIM tile sets (``tex.<UDIM>.png``; tile 1001 + u + 10 v covers uv [u, u + 1] x [v, v + 1]):
:meth:`Textures.udim` decodes the tiles found (each resolved through Ar as above) into one atlas
keyed by the set's resolved pattern (``/a/tex.<UDIM>.png``): a grid of the used u and v range, the
lowest (u, v) at the bottom left, every tile resized to one common size (the largest found) so that
the whole atlas stays within :data:`MAX_EDGE` a side, and the tiles that are missing or unreadable
filled with the reader's fallback. :class:`UdimGrid` turns a UsdTransform2d into the atlas's
(uv - (u0, v0)) / (columns, rows) lookup, so a renderer samples it like any other texture. Tiles
of different formats are converted to the widest (float when any tile is; the most channels); the
atlas is sRGB when its first tile is.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio
from pxr import Ar, Tf

from engine.components.render import TextureData
from engine.scene.layers import file_kind
from engine.scene.problems import Problems
from engine.scene.usd_log import stderr_text
from engine.world import World

#: Side of the checker texture in pixels, and of one square.
CHECKER_SIZE = 64
CHECKER_SQUARE = 8
#: Longest edge of a decoded texture, pixels (the GL limit is 16384 on llvmpipe and most GPUs;
#: 8192^2 RGBA float is 1 GiB already).
MAX_EDGE = 8192
#: Largest value a float texel keeps: the largest half float (textures are uploaded as RGBA16F).
HALF_MAX = 65504.0
#: Largest asset read through the resolver rather than from a file on disk, bytes (1 GiB: an
#: uncompressed 8192^2 RGBA float image, the most MAX_EDGE keeps).
MAX_ASSET_BYTES = 1 << 30
#: Bytes copied from an asset to its temporary file at a time.
CHUNK_BYTES = 16 << 20
#: The UDIM tiles looked for: UsdShade.UdimUtils searches 1001 to 1100 (u and v in 0..9).
UDIM_TILES = (1001, 1100)


class TextureError(Exception):
    """A texture file that exists but cannot be decoded."""


def checker(size: int = CHECKER_SIZE, square: int = CHECKER_SQUARE) -> TextureData:
    """(size, size, 4) uint8 sRGB magenta/black checker with opaque alpha: the missing-texture image."""
    yy, xx = np.mgrid[0:size, 0:size]
    on = ((yy // square + xx // square) % 2 == 0)[..., None]
    magenta = np.array([255, 0, 255, 255], dtype=np.uint8)
    black = np.array([0, 0, 0, 255], dtype=np.uint8)
    return TextureData(pixels=np.where(on, magenta, black).astype(np.uint8), srgb=True)


@dataclass(slots=True)
class Decoded:
    """A decoded image, and what was done to it to fit: the factor it was shrunk by (1: none),
    the file's own size, and how many float texels were not finite."""

    data: TextureData
    shrink: int = 1
    size: tuple[int, int] = (0, 0)
    non_finite: int = 0
    #: The longest edge it had to fit, pixels.
    max_edge: int = MAX_EDGE

    def notes(self, file: Path | str) -> list[str]:
        """What was done to the image of `file` to fit, for warnings."""
        out = []
        if self.shrink > 1:
            height, width = self.data.pixels.shape[:2]
            out.append(f"texture {file} is {self.size[0]} x {self.size[1]} pixels, more than {self.max_edge} a "
                       f"side; using it shrunk {self.shrink} times, {width} x {height}")
        if self.non_finite:
            out.append(f"texture {file} has {self.non_finite} texel values that are NaN or infinite; "
                       "they are read as 0")
        return out


def decode(path: Path) -> TextureData:
    """The image of file `path` as :func:`load` reads it; TextureError when it cannot be read."""
    return load(path).data


def load(path: Path, max_edge: int = MAX_EDGE) -> Decoded:
    """The first subimage of image file `path`, its top mip level or the first that fits
    `max_edge`, else box-filtered down to fit; TextureError when it cannot be read.

    libpng and friends print their complaints to stderr themselves; those lines are held back (and
    end up in the error message) so that a bad file is one clear line, not several.
    """
    array: Any = None
    spec: Any = None
    with stderr_text() as printed:
        image = oiio.ImageInput.open(str(path))
        if image is None:
            reason, array, spec = oiio.geterror() or "OpenImageIO cannot open it", None, None
        else:
            try:
                spec, array, shrink = _read(image, max_edge)
                reason = image.geterror()
            finally:
                image.close()
    if image is None or array is None or reason:
        detail = " ".join(f"{reason} {printed[0]}".split()) or "unknown reason"
        raise TextureError(detail)
    assert spec is not None
    eight_bit = array.dtype == np.uint8
    color_space = spec.get_string_attribute("oiio:ColorSpace", "").lower()
    srgb = "srgb" in color_space or (eight_bit and "lin" not in color_space)
    non_finite = 0
    if not eight_bit:
        bad = ~np.isfinite(array)
        non_finite = int(bad.sum())
        if non_finite:
            array[bad] = 0.0
        np.clip(array, -HALF_MAX, HALF_MAX, out=array)
    data = TextureData(pixels=np.ascontiguousarray(array), srgb=srgb)
    return Decoded(data, shrink, (int(spec.width), int(spec.height)), non_finite, max_edge)


def open_asset(resolved: str) -> Any:
    """The ArAsset of resolved path `resolved` (``/a/b.usdz[tex.png]``, a file, a resolver's URI),
    or None when the resolver cannot open it (missing, or an entry a package does not hold)."""
    try:
        return Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    except Tf.ErrorException:
        return None


def load_asset(asset: Any, name: str, max_edge: int = MAX_EDGE) -> Decoded:
    """:func:`load` of ArAsset `asset` (resolved path `name`): its bytes copied, CHUNK_BYTES at a
    time, into a temporary file with `name`'s extension (OpenImageIO picks its reader by it), which
    is removed afterwards. TextureError when it is larger than MAX_ASSET_BYTES, cannot be read, or
    does not decode; messages name `name`, never the temporary file."""
    size = int(asset.GetSize())
    if size > MAX_ASSET_BYTES:
        raise TextureError(
            f"it is {size:,} bytes, more than the {MAX_ASSET_BYTES:,} bytes read from a package or resolver"
        )
    inner = name.rsplit("[", 1)[-1].rstrip("]")  # a package's entry: its own name
    suffix = os.path.splitext(inner)[1][:16]
    handle, temporary = tempfile.mkstemp(prefix="speculum-texture-", suffix=suffix)
    try:
        with os.fdopen(handle, "wb") as out:
            for offset in range(0, size, CHUNK_BYTES):
                chunk = asset.Read(min(CHUNK_BYTES, size - offset), offset)
                if chunk is None or len(chunk) != min(CHUNK_BYTES, size - offset):
                    raise TextureError(f"the resolver gave {offset + len(chunk or b'')} of its {size} bytes")
                out.write(chunk)
        try:
            return load(Path(temporary), max_edge)
        except TextureError as error:
            raise TextureError(str(error).replace(temporary, name)) from None
    finally:
        os.unlink(temporary)


@dataclass(slots=True)
class UdimGrid:
    """Where a UDIM set's tiles lie in its atlas: tile (u0, v0) at the bottom left, `columns` x
    `rows` tiles (see the module docstring)."""

    u0: int
    v0: int
    columns: int
    rows: int

    def uv_transform(
        self, transform: tuple[float, float, float, float, float]
    ) -> tuple[float, float, float, float, float]:
        """The UsdTransform2d `transform` (scale u, scale v, rotation degrees, translate u, v; uv' =
        R S uv + t) followed by the atlas lookup (uv' - (u0, v0)) / (columns, rows), as one such
        transform. Exact when the grid is square or the rotation a multiple of 90 degrees (the
        per-axis division then commutes with the rotation, swapping axes for odd quarter turns);
        :meth:`Textures.udim` makes the grid square for any other rotation."""
        su, sv, degrees, tu, tv = transform
        quarter = degrees / 90.0
        odd_quarter = math.isclose(quarter, round(quarter), abs_tol=1e-9) and round(quarter) % 2 == 1
        du, dv = (self.rows, self.columns) if odd_quarter else (self.columns, self.rows)
        return (su / du, sv / dv, degrees, (tu - self.u0) / self.columns, (tv - self.v0) / self.rows)


def needs_square_grid(degrees: float) -> bool:
    """Whether a UsdTransform2d rotation of `degrees` needs a square UDIM grid (UdimGrid.uv_transform)."""
    quarter = degrees / 90.0
    return not math.isclose(quarter, round(quarter), abs_tol=1e-9)


def _read(image: Any, max_edge: int) -> tuple[Any, np.ndarray | None, int]:
    """(spec of the top level, (H, W, C) pixels, shrink factor) of an open ImageInput."""
    top = image.spec()
    if top.depth > 1 or top.deep:
        raise TextureError(f"a {'deep' if top.deep else 'volume'} image is not a texture")
    if top.width < 1 or top.height < 1 or top.nchannels < 1:
        raise TextureError(f"it declares {top.width} x {top.height} pixels of {top.nchannels} channels")
    eight_bit = top.format == oiio.TypeDesc("uint8")
    fmt, dtype = (oiio.UINT8, np.uint8) if eight_bit else (oiio.FLOAT, np.float32)
    channels = min(int(top.nchannels), 4)
    level, spec = 0, top
    while max(spec.width, spec.height) > max_edge and image.seek_subimage(0, level + 1):
        level, spec = level + 1, image.spec()
    if max(spec.width, spec.height) <= max_edge:
        pixels = image.read_image(0, level, 0, channels, fmt)
        return top, _hwc(pixels, dtype), 1
    # Too large and no level that fits: box-filter a band of `factor` rows at a time.
    image.seek_subimage(0, 0)
    factor = -(-max(spec.width, spec.height) // max_edge)
    width, height = spec.width // factor, spec.height // factor
    if width < 1 or height < 1:
        raise TextureError(f"it is {spec.width} x {spec.height} pixels, too thin to shrink to {max_edge}")
    out = np.empty((height, width, channels), dtype=dtype)
    rows = max(1, (32 << 20) // (spec.width * channels * 4 * factor))  # output rows per band: ~32 MB read
    for first in range(0, height, rows):
        last = min(height, first + rows)
        band = image.read_scanlines(0, 0, first * factor, last * factor, 0, 0, channels, oiio.FLOAT)
        if band is None:
            return top, None, factor
        block = _hwc(band, np.float32)[:, : width * factor]
        mean = block.reshape(last - first, factor, width, factor, channels).mean(axis=(1, 3))
        out[first:last] = np.clip(np.rint(mean * 255.0), 0, 255) if eight_bit else mean
    return top, out, factor


def _hwc(pixels: Any, dtype: type) -> np.ndarray:
    array: np.ndarray = np.asarray(pixels, dtype=dtype)
    return array[..., None] if array.ndim == 2 else array


class Textures:
    """Decodes texture assets into ``world.textures`` on first use; see the module docstring."""

    def __init__(self, world: World, problems: Problems) -> None:
        self.world = world
        self.problems = problems
        #: Every texture asset named by the scene (found or not; each tile of a UDIM set), for hot
        #: reload to watch.
        self.files: list[Path] = []
        self._met: list[str] = []
        self._failed: set[str] = set()
        self._grids: dict[str, UdimGrid | None] = {}

    def get(self, file: Path | str, where: str) -> str:
        """The key of `file` (a resolved path) in world.textures, decoding it (or a checker) the
        first time.

        `where`: the prim path and attribute that names the file, for the messages.
        """
        key = str(file)
        if key in self.world.textures:
            return key
        self._meet(key)
        prim = where.split(".", 1)[0]
        decoded = self._decode(key, where, prim)
        if decoded is None:
            self._failed.add(key)
            self.world.textures[key] = checker()
            return key
        self.world.textures[key] = decoded.data
        for message in decoded.notes(key):
            self.problems.warn(f"{where}: {message}", prim)
        return key

    def udim(
        self,
        pattern: str,
        tiles: list[tuple[str, int]],
        where: str,
        fill: Callable[[bool], tuple[float, float, float, float]],
        square: bool = False,
    ) -> tuple[str, UdimGrid | None]:
        """(key in world.textures, grid) of the atlas of UDIM set `pattern` (its resolved path with
        ``<UDIM>``), decoding its `tiles` ((resolved path, tile number) of those found) the first
        time; grid None when no tile decoded (the key then holds a checker, warned once).

        `fill`: the texel, 4 values in the file's encoding ([0, 1] for 8-bit), of the tiles that are
        missing, given whether the atlas is sRGB. `square`: make the grid square (a rotation that is
        not a quarter turn: :meth:`UdimGrid.uv_transform`); a square grid of a set whose tiles do not
        span one is keyed ``<pattern>#square``.
        """
        tiles = [(file, number) for file, number in tiles if UDIM_TILES[0] <= number <= UDIM_TILES[1]]
        numbers = [number - UDIM_TILES[0] for _, number in tiles]
        grid: UdimGrid | None = None
        key = pattern
        if numbers:
            us, vs = [n % 10 for n in numbers], [n // 10 for n in numbers]
            grid = UdimGrid(min(us), min(vs), max(us) - min(us) + 1, max(vs) - min(vs) + 1)
            if square and grid.columns != grid.rows:
                grid.columns = grid.rows = max(grid.columns, grid.rows)
                key = f"{pattern}#square"
        if key in self.world.textures:
            return key, self._grids.get(key)
        prim = where.split(".", 1)[0]
        if grid is None:
            self._meet(pattern)
            self._failed.add(pattern)
            self.problems.warn(
                f"{where}: no tile of UDIM texture {pattern} found (tiles {UDIM_TILES[0]} to {UDIM_TILES[1]} "
                "looked for); drawing a checker instead",
                prim,
            )
            self.world.textures[key] = checker()
            self._grids[key] = None
            return key, None
        edge = MAX_EDGE // max(grid.columns, grid.rows)
        decoded: list[tuple[int, TextureData]] = []
        for file, number in tiles:
            self._meet(file)
            tile = self._decode(file, where, prim, edge)
            if tile is None:
                self._failed.add(file)
                continue
            for message in tile.notes(file):
                self.problems.warn(f"{where}: {message} (UDIM tile of a {grid.columns} x {grid.rows} atlas of at "
                                   f"most {MAX_EDGE} a side)", prim)
            decoded.append((number - UDIM_TILES[0], tile.data))
        if not decoded:  # every tile was reported on its own
            self._failed.add(key)
            self.world.textures[key] = checker()
            self._grids[key] = None
            return key, None
        atlas = _atlas(grid, decoded, fill)
        sizes = {tile.pixels.shape[:2] for _, tile in decoded}
        if len(sizes) > 1:
            height, width = atlas.pixels.shape[0] // grid.rows, atlas.pixels.shape[1] // grid.columns
            self.problems.warn(f"{where}: the tiles of UDIM texture {pattern} differ in size; each is resized to "
                               f"{width} x {height}", prim)
        self.world.textures[key] = atlas
        self._grids[key] = grid
        return key, grid

    def _meet(self, key: str) -> None:
        self.files.append(Path(key))
        self._met.append(key)

    def _decode(self, key: str, where: str, prim: str, max_edge: int = MAX_EDGE) -> Decoded | None:
        """The image of resolved path `key`, or None when it is missing or does not decode (warned
        or an error, naming `where` and the file)."""
        try:
            kind = file_kind(key)
            if kind is not None:
                self.problems.warn(f"{where}: texture {key} is {kind}, not a file; drawing a checker instead", prim)
                return None
            if os.path.isfile(key):
                return load(Path(key)) if max_edge == MAX_EDGE else load(Path(key), max_edge)
            asset = open_asset(key)
            if asset is None:
                self.problems.warn(f"{where}: texture file {key} not found; drawing a checker instead", prim)
                return None
            return load_asset(asset, key, max_edge)
        except (TextureError, OSError) as exc:
            self.problems.error(f"{where}: cannot decode texture file {key}: {exc}; drawing a checker instead", prim)
            return None

    def failed(self, key: str) -> bool:
        """Whether `key` holds a checker standing in for a missing or unreadable file: one this
        loader put there, or an earlier one of the same world (a reload's Converter starts afresh
        and finds the checker by its pixels)."""
        if key in self._failed:
            return True
        data = self.world.textures.get(key)
        return data is not None and _is_checker(data.pixels)

    @property
    def failed_files(self) -> list[Path]:
        """The files drawn as a checker (missing or unreadable; UDIM tiles filled), in the order met."""
        return [Path(key) for key in dict.fromkeys(self._met) if key in self._failed]


_CHECKER = checker().pixels


def _is_checker(pixels: np.ndarray) -> bool:
    return pixels.shape == _CHECKER.shape and pixels.dtype == _CHECKER.dtype and bool(np.array_equal(pixels, _CHECKER))


def _atlas(
    grid: UdimGrid, tiles: list[tuple[int, TextureData]], fill: Callable[[bool], tuple[float, float, float, float]]
) -> TextureData:
    """The atlas TextureData of `tiles` ((number - 1001, image)) laid out on `grid`: every tile in
    the widest format and resized to the largest size among them, the rest filled with `fill`."""
    float_ = any(t.pixels.dtype != np.uint8 for _, t in tiles)
    dtype = np.float32 if float_ else np.uint8
    color = any(t.pixels.shape[2] >= 3 for _, t in tiles)
    alpha = any(t.pixels.shape[2] in (2, 4) for _, t in tiles)
    channels = (3 if color else 1) + alpha
    srgb = tiles[0][1].srgb
    height = max(t.pixels.shape[0] for _, t in tiles)
    width = max(t.pixels.shape[1] for _, t in tiles)
    r, g, b, a = fill(srgb)
    texel = np.asarray([[r, g, b, a][i] for i in ((0,), (0, 3), (0, 1, 2), (0, 1, 2, 3))[channels - 1]], np.float32)
    if dtype == np.uint8:
        texel = np.clip(np.rint(texel * 255.0), 0, 255)
    pixels = np.empty((grid.rows * height, grid.columns * width, channels), dtype=dtype)
    pixels[...] = texel.astype(dtype)
    for number, tile in tiles:
        column, row = number % 10 - grid.u0, grid.rows - 1 - (number // 10 - grid.v0)  # v up, rows down
        block = _conform(tile.pixels, dtype, color, alpha, (height, width))
        pixels[row * height : (row + 1) * height, column * width : (column + 1) * width] = block
    return TextureData(pixels=pixels, srgb=srgb)


def _conform(pixels: np.ndarray, dtype: type, color: bool, alpha: bool, size: tuple[int, int]) -> np.ndarray:
    """(H, W, C) `pixels` as `dtype` (uint8 to float: / 255), with colour (grey replicated) and alpha
    (opaque) channels as asked, resized to `size` (OpenImageIO's default filter)."""
    if pixels.dtype != dtype:
        pixels = pixels.astype(np.float32) / 255.0
    count = pixels.shape[2]
    opaque = 255 if dtype == np.uint8 else 1.0
    rgb = pixels[..., :3] if count >= 3 else pixels[..., :1]
    if color and rgb.shape[2] == 1:
        rgb = np.repeat(rgb, 3, axis=2)
    parts = [rgb]
    if alpha:
        parts.append(pixels[..., count - 1 :] if count in (2, 4) else np.full(pixels.shape[:2] + (1,), opaque, dtype))
    out = np.concatenate(parts, axis=2) if len(parts) > 1 else rgb
    if out.shape[:2] != size:
        height, width = size
        roi = oiio.ROI(0, width, 0, height, 0, 1, 0, out.shape[2])
        resized = oiio.ImageBufAlgo.resize(oiio.ImageBuf(np.ascontiguousarray(out)), roi=roi)
        array: np.ndarray = np.asarray(resized.get_pixels(oiio.UINT8 if dtype == np.uint8 else oiio.FLOAT),
                                       dtype=dtype)
        out = _hwc(array, dtype).reshape(height, width, -1)
        if dtype != np.uint8:
            np.clip(out, -HALF_MAX, HALF_MAX, out=out)
    return out
