"""GPU copies of the World's decoded images (World.textures), shared by every material that reads them.

One texture per (key, decode): an image read as sRGB colour by one material and as raw data by
another is uploaded twice, once per interpretation; otherwise once, however many materials use it.
An entry is re-uploaded when the TextureData under its key is replaced or its ``version`` bumped,
and released when its key leaves the World (:meth:`TextureCache.prune`).

Layout on the GPU: always four channels (1 channel -> L L L 1, 2 -> L L L A, 3 -> R G B 1), rows
flipped so that GL's t = 0 is the bottom of the image (MeshData uvs have v up), with a full mip
chain built by glGenerateMipmap. 8-bit images are RGBA8, or SRGB8_ALPHA8 when they are read as sRGB:
the texture unit then decodes sRGB to linear before filtering (and mipmaps are averaged in linear),
so shaders always see linear values. Float images are RGBA16F (clamped to the half-float range);
other integer types are normalised to [0, 1] as float.

Wrap modes live in sampler objects (:meth:`TextureCache.sampler`): ``repeat`` and ``mirror`` use
GL_REPEAT (the shader mirrors the coordinate itself: moderngl's samplers have no mirrored mode),
``clamp`` and ``black`` use GL_CLAMP_TO_EDGE (the shader returns 0 outside [0, 1] for black).
Samplers filter trilinearly, with 8x anisotropic filtering on a GPU and none on a software
rasteriser (:func:`anisotropy_for` says why). The G-buffer pass unbinds them when it is done.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import moderngl
import numpy as np

from engine.components.render import TextureData

#: GL_SRGB8_ALPHA8: 8-bit sRGB-encoded colour with linear alpha, decoded by the texture unit.
GL_SRGB8_ALPHA8 = 0x8C43
#: Anisotropic filtering of material textures on a GPU, samples (GL_EXT_texture_filter_anisotropic):
#: 8, the usual "high" setting of game engines, nearly free in hardware.
MAX_ANISOTROPY = 8.0
#: Renderer strings of software rasterisers, which filter in software: there each anisotropic sample
#: is one more trilinear lookup on the CPU (8x cost the shaderballs' G-buffer pass 440 ms instead of
#: 110 ms at 1280x720 on llvmpipe), so they get none.
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swiftshader", "lavapipe")


def anisotropy_for(ctx: moderngl.Context) -> float:
    """The anisotropic filtering material textures get on `ctx` (see MAX_ANISOTROPY)."""
    renderer = str(ctx.info.get("GL_RENDERER", "")).lower()
    if any(name in renderer for name in SOFTWARE_RENDERERS):
        return 1.0
    return min(MAX_ANISOTROPY, float(ctx.max_anisotropy))
#: The largest finite half float, what an RGBA16F texture holds.
HALF_MAX = 65504.0
#: Wrap mode names (TextureRef.wrap_s / wrap_t), in the order of their WRAP_* numbers in the shaders.
WRAP_MODES = ("repeat", "mirror", "clamp", "black")


@dataclass(slots=True, eq=False)
class GpuTexture:
    source: TextureData
    version: int
    texture: moderngl.Texture


def rgba(pixels: np.ndarray) -> np.ndarray:
    """(H, W, 4) of an (H, W) or (H, W, C) image, C in 1..4 (grey -> L L L, missing alpha -> opaque)."""
    a = np.asarray(pixels)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or not 1 <= a.shape[2] <= 4:
        raise ValueError(f"texture pixels must be (H, W, C) with C in 1..4, got shape {a.shape}")
    opaque = np.iinfo(a.dtype).max if np.issubdtype(a.dtype, np.integer) else 1.0
    h, w, c = a.shape
    out = np.empty((h, w, 4), dtype=a.dtype)
    if c <= 2:
        out[..., :3] = a[..., :1]
        out[..., 3] = a[..., 1] if c == 2 else opaque
    else:
        out[..., :c] = a
        if c == 3:
            out[..., 3] = opaque
    return out


class TextureCache:
    """TextureData -> mipmapped GL texture, by (key, decode sRGB), on `ctx`."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._entries: dict[tuple[str, bool], GpuTexture] = {}
        self._samplers: dict[tuple[bool, bool], moderngl.Sampler] = {}
        #: Anisotropic filtering of the samplers (anisotropy_for).
        self.anisotropy = anisotropy_for(ctx)
        #: How many uploads happened (first uploads and re-uploads), for tests and stats.
        self.uploads = 0

    def get(self, key: str, data: TextureData, srgb: bool) -> moderngl.Texture:
        """The texture of image `key` (uploading `data` when new or changed); `srgb`: decode sRGB."""
        srgb = bool(srgb and data.pixels.dtype == np.uint8)  # only 8-bit images are sRGB-encoded
        entry = self._entries.get((key, srgb))
        if entry is not None and entry.source is data and entry.version == data.version:
            return entry.texture
        if entry is not None:
            entry.texture.release()
        texture = self._upload(data, srgb)
        self._entries[(key, srgb)] = GpuTexture(data, data.version, texture)
        self.uploads += 1
        return texture

    def sampler(self, wrap_s: str, wrap_t: str) -> moderngl.Sampler:
        """The trilinear, anisotropic sampler for these TextureRef wrap modes."""
        for mode in (wrap_s, wrap_t):
            if mode not in WRAP_MODES:
                raise ValueError(f"unknown texture wrap mode {mode!r}; valid: {', '.join(WRAP_MODES)}")
        repeat = (wrap_s in ("repeat", "mirror"), wrap_t in ("repeat", "mirror"))
        sampler = self._samplers.get(repeat)
        if sampler is None:
            sampler = self.ctx.sampler(
                repeat_x=repeat[0],
                repeat_y=repeat[1],
                filter=(moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR),
                anisotropy=self.anisotropy,
            )
            self._samplers[repeat] = sampler
        return sampler

    def prune(self, live: Iterable[str]) -> list[str]:
        """Release the textures whose key is not in `live`; returns the released keys."""
        keep = set(live)
        gone = [k for k in self._entries if k[0] not in keep]
        for k in gone:
            self._entries.pop(k).texture.release()
        return sorted({k[0] for k in gone})

    def __contains__(self, key: str) -> bool:
        return any(k[0] == key for k in self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def release(self) -> None:
        for entry in self._entries.values():
            entry.texture.release()
        self._entries.clear()
        for sampler in self._samplers.values():
            sampler.release()
        self._samplers.clear()

    def _upload(self, data: TextureData, srgb: bool) -> moderngl.Texture:
        pixels = rgba(data.pixels)[::-1]  # row 0 at the bottom, as GL's t = 0
        h, w = pixels.shape[:2]
        if h == 0 or w == 0:
            raise ValueError(f"texture of size {w}x{h}")
        if pixels.dtype == np.uint8:
            texture = self.ctx.texture(
                (w, h), 4, np.ascontiguousarray(pixels).tobytes(), internal_format=GL_SRGB8_ALPHA8 if srgb else None
            )
        else:
            if np.issubdtype(pixels.dtype, np.integer):
                values = pixels.astype(np.float32) / float(np.iinfo(pixels.dtype).max)
            else:
                values = np.nan_to_num(pixels.astype(np.float32), nan=0.0, posinf=HALF_MAX, neginf=-HALF_MAX)
            half = np.clip(values, -HALF_MAX, HALF_MAX).astype(np.float16)
            texture = self.ctx.texture((w, h), 4, np.ascontiguousarray(half).tobytes(), dtype="f2")
        texture.build_mipmaps()
        texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        return texture
