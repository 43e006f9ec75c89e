"""The frame's shared textures, by name, all at the output size.

A pass declares the textures it writes when it is built (``targets.declare``) and reads what earlier
passes wrote by their names (each pass module exports its names as constants). :meth:`Targets.resize`
recreates every texture at the new size and bumps :attr:`Targets.generation`, which passes compare
against to rebuild framebuffers and other objects that hold textures.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl


@dataclass(frozen=True, slots=True)
class TargetSpec:
    """How a target is allocated: `components` channels of moderngl dtype `dtype` ("f1", "f2", "f4"),
    or a 32-bit float depth texture when `depth`."""

    components: int = 4
    dtype: str = "f1"
    depth: bool = False


class Targets:
    """Named textures of `size` (width, height) pixels on `ctx`."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]) -> None:
        self.ctx = ctx
        self.size = _check_size(size)
        #: Bumped by every resize: what holds a texture of an older generation must rebuild.
        self.generation = 0
        self._specs: dict[str, TargetSpec] = {}
        self._textures: dict[str, moderngl.Texture] = {}

    def declare(self, name: str, components: int = 4, dtype: str = "f1", depth: bool = False) -> None:
        """Allocate target `name` now (and at every resize). Raises ValueError if it exists."""
        if name in self._specs:
            raise ValueError(f"render target {name!r} is declared twice")
        spec = TargetSpec(components, dtype, depth)
        self._specs[name] = spec
        self._textures[name] = self._create(spec)

    def __getitem__(self, name: str) -> moderngl.Texture:
        try:
            return self._textures[name]
        except KeyError:
            raise KeyError(f"no render target {name!r} (declared: {', '.join(self._textures)})") from None

    def __contains__(self, name: str) -> bool:
        return name in self._textures

    def names(self) -> list[str]:
        return list(self._textures)

    def resize(self, size: tuple[int, int]) -> None:
        """Recreate every target at `size` (width, height); contents are lost."""
        size = _check_size(size)
        if size == self.size:
            return
        self.size = size
        for name, spec in self._specs.items():
            self._textures[name].release()
            self._textures[name] = self._create(spec)
        self.generation += 1

    def release(self) -> None:
        for texture in self._textures.values():
            texture.release()
        self._textures.clear()
        self._specs.clear()

    def _create(self, spec: TargetSpec) -> moderngl.Texture:
        if spec.depth:
            texture = self.ctx.depth_texture(self.size)
            texture.compare_func = ""  # sampled as plain values by compute passes, not as shadow maps
        else:
            texture = self.ctx.texture(self.size, spec.components, dtype=spec.dtype)
        texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        texture.repeat_x = False
        texture.repeat_y = False
        return texture


def _check_size(size: tuple[int, int]) -> tuple[int, int]:
    width, height = (int(v) for v in size)
    if width < 1 or height < 1:
        raise ValueError(f"render size must be at least 1x1 pixels, got {width}x{height}")
    return width, height
