"""Scenes of the golden-image tests, shared by tests/test_golden.py and tools/make_goldens.py.

Each scene is a function building a World; :data:`SCENES` names them, and the PNG of scene NAME
is ``tests/goldens/NAME.png``. Keep frames tiny: llvmpipe renders them on the CPU.

* ``sphere_on_plane``: a ball on a floor under a sun and the default uniform sky, every effect on;
* ``shaderballs_<view>``: the demo scene (scenes/shaderballs.usda, issue 3's) in the lit view and
  two debug views, one of the G-buffer (``normal``) and one image-based term (``ibl-specular``);
  its IBL maps at a small size (the look is the same, the precompute a tenth);
* ``chess_set``: the USD Working Group's OpenChessSet (../shared/usd-wg), all MaterialX, from a
  camera among the pawns: marble and brass textures, glass pawn tops refracting what is behind;
* ``mcusd_cutouts``: McUsd (../shared/usd-wg), its fern and sunflower alpha-tested
  (opacityThreshold) with their cut-out shadows, the stained glass blended, its sun given an
  intensity (the file leaves UsdLux's 50,000 lux fallback).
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


#: The USD Working Group's assets, beside the repository.
USD_WG = Path(__file__).resolve().parents[2] / "shared" / "usd-wg" / "full_assets"
CHESS = USD_WG / "OpenChessSet" / "chess_set.usda"
MCUSD = USD_WG / "McUsd" / "McUsd.usda"


def _over(asset: Path, text: str) -> World:
    """A World loaded from a layer that sublayers `asset` and adds `text` (written to a temporary
    folder, removed once loaded). The layer repeats the asset's metersPerUnit and upAxis: USD reads
    them from the root layer alone, so without them McUsd (0.01) would load 100 times too large."""
    import tempfile

    from pxr import Usd, UsdGeom

    from engine.scene.load import load_scene

    stage = Usd.Stage.Open(str(asset), Usd.Stage.LoadNone)
    meters, up = UsdGeom.GetStageMetersPerUnit(stage), UsdGeom.GetStageUpAxis(stage)
    del stage
    with tempfile.TemporaryDirectory() as folder:
        layer = Path(folder) / "golden.usda"
        header = f'#usda 1.0\n(\n    subLayers = [@{asset}@]\n    metersPerUnit = {meters}\n    upAxis = "{up}"\n)\n'
        layer.write_text(header + text)
        world = World(asset.stem)
        load_scene(layer, world)
    camera = world.active_camera
    assert camera is not None
    ibl = world.try_component(camera, IBL)
    if ibl is not None:
        ibl.specular_size, ibl.specular_levels, ibl.specular_samples = 64, 5, 32
    return world


def chess_set() -> World:
    """The OpenChessSet from among the pawns (its own scene has no camera)."""
    return _over(CHESS, """
def Camera "GoldenCamera"
{
    float focalLength = 35
    float2 clippingRange = (0.01, 100)
    double3 xformOp:translate = (0, 0.1, 0.42)
    float3 xformOp:rotateXYZ = (-12, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}
""")


def mcusd_cutouts() -> World:
    """McUsd through its own camera, its sun at an intensity of 3 and its sky at 0.3."""
    return _over(MCUSD, """
over "McUsd"
{
    over "Lights"
    {
        over "Sun"
        {
            float inputs:intensity = 3
        }
        over "DomeLight"
        {
            float inputs:intensity = 0.3
        }
    }
}
""")


SCENES: dict[str, Callable[[], World]] = {
    "sphere_on_plane": sphere_on_plane,
    **{f"shaderballs_{view.replace('-', '_')}": shaderballs(view) for view in SHADERBALL_VIEWS},
    "chess_set": chess_set,
    "mcusd_cutouts": mcusd_cutouts,
}


def size_of(name: str) -> tuple[int, int]:
    return SHADERBALLS_SIZE if name.startswith(("shaderballs", "chess", "mcusd")) else SIZE


def needs(name: str) -> Path | None:
    """The file scene `name` needs, when it needs one."""
    found = {"chess_set": CHESS, "mcusd_cutouts": MCUSD}.get(name)
    return found if found is not None else (SHADERBALLS if name.startswith("shaderballs") else None)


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
