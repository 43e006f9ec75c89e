"""Scenes of the golden-image tests, shared by tests/test_golden.py and tools/make_goldens.py.

Each scene is a function building a World; :data:`SCENES` names them, and the PNG of scene NAME
is ``tests/goldens/NAME.png``. Keep frames tiny: llvmpipe renders them on the CPU.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import moderngl
import numpy as np
from render_helpers import add_sun, camera_world, render_world

from engine import geometry
from engine.components import Camera, Lighting, Material, MeshRenderer, Tonemap
from engine.render.renderer import Renderer
from engine.world import World

GOLDENS = Path(__file__).resolve().parent / "goldens"
#: (width, height) of every golden frame.
SIZE = (128, 96)


def sphere_on_plane() -> World:
    """A glossy orange ball resting on a grey floor, sun from the upper left, default sky."""
    w = camera_world((0.0, 1.6, 4.2), (0.0, 0.6, 0.0), Lighting(), Tonemap(), camera=Camera(vertical_fov=0.7))
    w.meshes["sphere"] = geometry.uv_sphere(0.75, segments=48, rings=24)
    w.meshes["floor"] = geometry.plane(8.0)
    w.materials["orange"] = Material(diffuse_color=(0.8, 0.3, 0.08), roughness=0.35, metallic=0.0)
    w.materials["floor"] = Material(diffuse_color=(0.5, 0.5, 0.5), roughness=0.8)
    w.spawn("/ball", MeshRenderer("sphere", "orange"), translation=(0.0, 0.75, 0.0))
    w.spawn("/floor", MeshRenderer("floor", "floor"))
    add_sun(w, (-0.6, 0.8, 0.45), illuminance=3.0)
    return w


SCENES: dict[str, Callable[[], World]] = {"sphere_on_plane": sphere_on_plane}


def render_scene(ctx: moderngl.Context, name: str) -> np.ndarray:
    """(H, W, 3) uint8 sRGB frame of scene `name` at SIZE, row 0 at the top."""
    renderer = Renderer(ctx, SIZE)
    try:
        render_world(renderer, SCENES[name]())
        return renderer.read_ldr()
    finally:
        renderer.release()


def golden_path(name: str) -> Path:
    return GOLDENS / f"{name}.png"
