"""Texture files -> TextureData, decoded once per file with OpenImageIO and shared through World.textures.

A texture is keyed by its resolved absolute path (``str``); every material input and dome light that
names the file shares the one decoded image. Pixels keep the file's layout: (H, W, C) with C in 1..4
(extra channels dropped), row 0 at the top; uint8 for 8-bit files, float32 for everything else
(16-bit integers are scaled to [0, 1], half and float files kept as values).

A file that is missing or cannot be decoded gets a checker instead (:func:`checker`: magenta and
black, impossible to mistake for a material), under the same key, so the scene still shows where
the texture should be, and a later reload of the real file replaces it. A missing file is one
warning; an unreadable one (corrupt, truncated, unknown format) one error; each once per file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from engine.components.render import TextureData
from engine.scene.problems import Problems
from engine.scene.usd_log import stderr_text
from engine.world import World

#: Side of the checker texture in pixels, and of one square.
CHECKER_SIZE = 64
CHECKER_SQUARE = 8


class TextureError(Exception):
    """A texture file that exists but cannot be decoded."""


def checker(size: int = CHECKER_SIZE, square: int = CHECKER_SQUARE) -> TextureData:
    """(size, size, 4) uint8 sRGB magenta/black checker with opaque alpha: the missing-texture image."""
    yy, xx = np.mgrid[0:size, 0:size]
    on = ((yy // square + xx // square) % 2 == 0)[..., None]
    magenta = np.array([255, 0, 255, 255], dtype=np.uint8)
    black = np.array([0, 0, 0, 255], dtype=np.uint8)
    return TextureData(pixels=np.where(on, magenta, black).astype(np.uint8), srgb=True)


def decode(path: Path) -> TextureData:
    """The first subimage (top mip level) of image file `path`; TextureError when it cannot be read.

    libpng and friends print their complaints to stderr themselves; those lines are held back (and
    end up in the error message) so that a bad file is one clear line, not several.
    """
    with stderr_text() as printed:
        image = oiio.ImageInput.open(str(path))
        if image is None:
            reason = oiio.geterror() or "OpenImageIO cannot open it"
            pixels = None
        else:
            spec = image.spec()
            eight_bit = spec.format == oiio.TypeDesc("uint8")
            channels = min(int(spec.nchannels), 4)
            pixels = image.read_image(0, 0, 0, channels, oiio.UINT8 if eight_bit else oiio.FLOAT)
            reason = image.geterror()
            color_space = spec.get_string_attribute("oiio:ColorSpace", "").lower()
            image.close()
    if image is None or pixels is None or reason:
        detail = " ".join(f"{reason} {printed[0]}".split()) or "unknown reason"
        raise TextureError(detail)
    array = np.asarray(pixels)
    if array.ndim == 2:
        array = array[..., None]
    srgb = "srgb" in color_space or (eight_bit and "lin" not in color_space)
    dtype = np.uint8 if eight_bit else np.float32
    return TextureData(pixels=np.ascontiguousarray(array, dtype=dtype), srgb=srgb)


class Textures:
    """Decodes texture files into ``world.textures`` on first use; see the module docstring."""

    def __init__(self, world: World, problems: Problems) -> None:
        self.world = world
        self.problems = problems
        #: Every texture file named by the scene (found or not), for hot reload to watch.
        self.files: list[Path] = []
        self._failed: set[str] = set()

    def get(self, file: Path, where: str) -> str:
        """The key of `file` in world.textures, decoding it (or a checker) the first time.

        `where`: the prim path and attribute that names the file, for the messages.
        """
        key = str(file)
        if key in self.world.textures:
            return key
        self.files.append(file)
        prim = where.split(".", 1)[0]
        try:
            if not file.is_file():
                self.problems.warn(f"{where}: texture file {file} not found; drawing a checker instead", prim)
                self._failed.add(key)
                self.world.textures[key] = checker()
                return key
            self.world.textures[key] = decode(file)
        except TextureError as exc:
            self.problems.error(f"{where}: cannot decode texture file {file}: {exc}; drawing a checker instead", prim)
            self._failed.add(key)
            self.world.textures[key] = checker()
        return key

    def failed(self, key: str) -> bool:
        """Whether `key` holds a checker standing in for a missing or unreadable file."""
        return key in self._failed

    @property
    def failed_files(self) -> list[Path]:
        """The files drawn as a checker (missing or unreadable), in the order met."""
        return [f for f in self.files if str(f) in self._failed]
