"""Writing rendered frames: 8-bit sRGB PNG, or linear float EXR / NPY (row 0 at the top).

Writes are atomic: the image goes to a temporary file in the destination's folder, which is then
renamed over the destination, so a failed write (a full disk, a file size limit) leaves the file
that was there untouched and no partial file behind. :func:`check_output` says before a render
whether the destination can be written at all.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

LINEAR_SUFFIXES = (".exr", ".npy")
SUFFIXES = (".png", *LINEAR_SUFFIXES)


class OutputError(OSError):
    """A destination that cannot be written; the message names it and says why."""


def check_output(path: Path) -> None:
    """OutputError unless `path` can be written: a known suffix, not a folder, its folder made
    (when missing) and a file created and removed there -- the write itself can then fail only for
    lack of room."""
    if path.suffix.lower() not in SUFFIXES:
        raise OutputError(f"{path}: unknown output type; use one of {', '.join(SUFFIXES)}")
    if path.is_dir():
        raise OutputError(f"{path}: is a folder")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"{path}: the file is not writable")
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: the folder {parent} is not writable")
    try:
        path.absolute().parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path.absolute().parent):
            pass
    except OSError as error:
        raise OutputError(f"{path}: cannot write there ({error.strerror or error})") from None


def write_png(path: Path, ldr: np.ndarray) -> None:
    """`ldr`: (H, W, 3) uint8 sRGB."""
    image = Image.fromarray(np.ascontiguousarray(ldr), "RGB")
    _atomic(path, lambda tmp: image.save(tmp, format="PNG"))


def write_linear(path: Path, hdr: np.ndarray) -> None:
    """`hdr`: (H, W, 3) float32 linear radiance; .npy as is, .exr as 32-bit float RGB."""
    hdr = np.ascontiguousarray(hdr, dtype=np.float32)
    if path.suffix.lower() == ".npy":
        _atomic(path, lambda tmp: np.save(tmp, hdr))
        return
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    _atomic(path, lambda tmp: OpenEXR.File(header, {"RGB": hdr}).write(str(tmp)))


def temporaries(path: Path) -> list[Path]:
    """The temporary files a write of `path` left behind when its process was killed mid-write
    (see _atomic: ``.NAME.XXXXXXXX.SUFFIX`` next to it)."""
    try:
        return sorted(p for p in path.parent.glob(f".{glob_escape(path.name)}.*{path.suffix}") if p.is_file())
    except OSError:
        return []


def glob_escape(text: str) -> str:
    """`text` with glob's special characters taken literally."""
    return "".join(f"[{c}]" if c in "*?[" else c for c in text)


def _atomic(path: Path, write: Callable[[Path], object]) -> None:
    """Run `write(tmp)` on a temporary file next to `path`, then rename it to `path`; OutputError
    (nothing replaced) when either fails."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
        os.close(fd)
    except OSError as error:
        raise OutputError(f"{path}: cannot write there ({error.strerror or error})") from error
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, _mode(path))
        os.replace(tmp, path)
    except (OSError, ValueError, RuntimeError) as error:  # PIL, numpy and OpenEXR raise these
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write it ({error}); nothing was replaced") from error
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _mode(path: Path) -> int:
    """The permissions the written file gets: those of the file it replaces, else what a plain
    open() would give (0666 less the umask; mkstemp's own file is 0600)."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def read_exr(path: Path) -> np.ndarray:
    """(H, W, 3) float32 from an RGB .exr (as written by write_linear)."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        channels = f.channels()
        if "RGB" in channels:
            return np.asarray(channels["RGB"].pixels, dtype=np.float32)
        return np.stack([channels[c].pixels for c in "RGB"], axis=-1).astype(np.float32)
