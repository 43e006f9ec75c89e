"""Scenes of the golden-image tests, shared by tests/test_golden.py and tools/make_goldens.py.

Each scene is a function building a World; :data:`SCENES` names them, and the PNG of scene NAME
is ``tests/goldens/NAME.png``. Keep frames tiny: llvmpipe renders them on the CPU.

* ``sphere_on_plane``: a ball on a floor under a sun and the default uniform sky, every effect on;
* ``shaderballs_<view>``: the demo scene (scenes/shaderballs.usda, issue 3's) in the lit view and
  two debug views, one of the G-buffer (``normal``) and one image-based term (``ibl-specular``);
  its IBL maps at a small size (the look is the same, the precompute a tenth).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import moderngl
import numpy as np
from render_helpers import add_sun, camera_world, render_world

from engine import geometry
from engine.components import Camera, Lighting, Material, MeshRenderer, Tonemap
from engine.components.effects import IBL, Shadows, Sky
from engine.render.renderer import Renderer
from engine.world import World

GOLDENS = Path(__file__).resolve().parent / "goldens"
#: The demo scene of the shaderball goldens.
SHADERBALLS = Path(__file__).resolve().parents[1] / "scenes" / "shaderballs.usda"
#: (width, height) of every golden frame.
SIZE = (128, 96)
#: (width, height) of the shaderball goldens (the scene's camera is 16:9).
SHADERBALLS_SIZE = (160, 90)
#: Views of the shaderball goldens.
SHADERBALL_VIEWS = ("all", "normal", "ibl-specular")


def sphere_on_plane() -> World:
    """A glossy orange ball resting on a grey floor, sun from the upper left, default sky."""
    w = camera_world(
        (0.0, 1.6, 4.2),
        (0.0, 0.6, 0.0),
        Lighting(),
        Tonemap(),
        Shadows(resolution=256),
        IBL(),
        Sky(),
        camera=Camera(vertical_fov=0.7),
    )
    w.meshes["sphere"] = geometry.uv_sphere(0.75, segments=48, rings=24)
    w.meshes["floor"] = geometry.plane(8.0)
    w.materials["orange"] = Material(diffuse_color=(0.8, 0.3, 0.08), roughness=0.35, metallic=0.0)
    w.materials["floor"] = Material(diffuse_color=(0.5, 0.5, 0.5), roughness=0.8)
    w.spawn("/ball", MeshRenderer("sphere", "orange"), translation=(0.0, 0.75, 0.0))
    w.spawn("/floor", MeshRenderer("floor", "floor"))
    add_sun(w, (-0.6, 0.8, 0.45), illuminance=3.0)
    return w


def shaderballs(view: str) -> Callable[[], World]:
    def build() -> World:
        from engine.scene.load import load_scene

        world = World("shaderballs")
        load_scene(SHADERBALLS, world)
        camera = world.active_camera
        assert camera is not None
        world.component(camera, Lighting).view = view
        ibl = world.component(camera, IBL)
        ibl.specular_size, ibl.specular_levels, ibl.specular_samples = 64, 5, 32
        world.component(camera, Shadows).resolution = 512
        return world

    build.__doc__ = f"The demo scene, view {view!r}."
    return build


SCENES: dict[str, Callable[[], World]] = {
    "sphere_on_plane": sphere_on_plane,
    **{f"shaderballs_{view.replace('-', '_')}": shaderballs(view) for view in SHADERBALL_VIEWS},
}


def size_of(name: str) -> tuple[int, int]:
    return SHADERBALLS_SIZE if name.startswith("shaderballs") else SIZE


def needs(name: str) -> Path | None:
    """The file scene `name` needs, when it needs one."""
    return SHADERBALLS if name.startswith("shaderballs") else None


def render_scene(ctx: moderngl.Context, name: str) -> np.ndarray:
    """(H, W, 3) uint8 sRGB frame of scene `name` at its size, row 0 at the top."""
    renderer = Renderer(ctx, size_of(name))
    world = SCENES[name]()
    try:
        render_world(renderer, world)
        return renderer.read_ldr()
    finally:
        renderer.release()
        world.close()


def golden_path(name: str) -> Path:
    return GOLDENS / f"{name}.png"
