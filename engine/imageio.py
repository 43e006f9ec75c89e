"""Writing rendered frames: 8-bit sRGB PNG, or linear float EXR / NPY (row 0 at the top)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

LINEAR_SUFFIXES = (".exr", ".npy")
SUFFIXES = (".png", *LINEAR_SUFFIXES)


def write_png(path: Path, ldr: np.ndarray) -> None:
    """`ldr`: (H, W, 3) uint8 sRGB."""
    Image.fromarray(np.ascontiguousarray(ldr), "RGB").save(path)


def write_linear(path: Path, hdr: np.ndarray) -> None:
    """`hdr`: (H, W, 3) float32 linear radiance; .npy as is, .exr as 32-bit float RGB."""
    hdr = np.ascontiguousarray(hdr, dtype=np.float32)
    if path.suffix.lower() == ".npy":
        np.save(path, hdr)
        return
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {"RGB": hdr}).write(str(path))


def read_exr(path: Path) -> np.ndarray:
    """(H, W, 3) float32 from an RGB .exr (as written by write_linear)."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        channels = f.channels()
        if "RGB" in channels:
            return np.asarray(channels["RGB"].pixels, dtype=np.float32)
        return np.stack([channels[c].pixels for c in "RGB"], axis=-1).astype(np.float32)
