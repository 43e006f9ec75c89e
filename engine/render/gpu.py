"""The OpenGL context the renderer draws with: headless EGL, OpenGL 4.3 core or newer.

4.3 is the floor because the screen-space passes are compute shaders (DESIGN.md). On a machine
without a GPU, Mesa's llvmpipe provides OpenGL 4.5 core with compute through EGL; on an NVIDIA GPU
the same call reaches the proprietary driver through libEGL_nvidia.
"""

from __future__ import annotations

from typing import Any

import moderngl

#: The lowest OpenGL version the renderer accepts, as moderngl spells it (major * 100 + minor * 10).
REQUIRED_GL = 430


class GpuUnavailableError(RuntimeError):
    """No OpenGL 4.3 context could be made through headless EGL."""


def create_context(require: int = REQUIRED_GL) -> moderngl.Context:
    """A standalone (windowless) moderngl context made through EGL, at least OpenGL `require`.

    Raises GpuUnavailableError, with what to install, when EGL or a recent enough driver is missing.
    """
    options: dict[str, Any] = {"backend": "egl"}  # moderngl's stub types `backend` wrongly
    try:
        return moderngl.create_standalone_context(require=require, **options)
    except Exception as exc:  # moderngl raises its own Error, or OSError when libEGL is absent
        major, minor = divmod(require // 10, 10)
        raise GpuUnavailableError(
            f"could not create a headless OpenGL {major}.{minor} core context through EGL ({exc}). "
            "Speculum renders without a window through EGL: install libEGL and a driver that provides "
            "it (Debian/Ubuntu: `apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri` for Mesa's "
            "llvmpipe on CPU, or the NVIDIA driver's libEGL_nvidia on a GPU)."
        ) from exc
