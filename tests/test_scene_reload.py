"""Scene hot reload with real files and the real watchdog observer: reconcile by prim path."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from engine.app import App
from engine.components import Material, MeshRenderer, Transform
from engine.hotreload import FileWatcher, HotReload, watch_scene
from engine.scene.load import load_scene
from engine.scene.reconcile import SceneReloader
from engine.scripts import Script, attach
from engine.world import World

CUBE = """
    def Mesh "{name}" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
        int[] faceVertexIndices = [0, 1, 3, 2, 4, 6, 7, 5, 0, 4, 5, 1, 2, 3, 7, 6, 0, 2, 6, 4, 1, 5, 7, 3]
        point3f[] points = [(-0.5, -0.5, -0.5), (-0.5, -0.5, 0.5), (-0.5, 0.5, -0.5), (-0.5, 0.5, 0.5),
                            (0.5, -0.5, -0.5), (0.5, -0.5, 0.5), (0.5, 0.5, -0.5), (0.5, 0.5, 0.5)]
        double3 xformOp:translate = ({x}, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        rel material:binding = </World/Looks/Red>
    }}
"""


def scene_text(*, a_x: float = 0.0, roughness: float = 0.4, extra: str = "", drop_b: bool = False,
               speed: float = 10.0) -> str:
    b = "" if drop_b else CUBE.format(name="B", x=3.0)
    return f"""#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "World"
{{
{CUBE.format(name="A", x=a_x)}
{b}
{extra}
    def Camera "Camera"
    {{
        double3 xformOp:translate = (0, 0, 8)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        custom string[] engine:scripts = ["Rotator"]
        custom float engine:Rotator:speed = {speed}
    }}
    def Scope "Looks"
    {{
        def Material "Red"
        {{
            token outputs:surface.connect = </World/Looks/Red/Surface.outputs:surface>
            def Shader "Surface"
            {{
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.8, 0.1, 0.1)
                float inputs:roughness = {roughness}
                token outputs:surface
            }}
        }}
    }}
}}
"""


Running = tuple[App, SceneReloader]


class Counter(Script):
    destroyed_calls: int = 0

    def on_destroy(self) -> None:
        self.destroyed_calls += 1


def open_app(path: Path) -> tuple[App, SceneReloader]:
    from engine.scripts import attach_scene_scripts

    world = World("reload")
    loaded = load_scene(path, world)
    attach_scene_scripts(world, path, trust=False)
    reload = HotReload(FileWatcher(debounce=0.05))
    app = App(world, reload=reload)
    reloader = SceneReloader(
        world, loaded, on_scripts=lambda w, entities: attach_scene_scripts(w, path, entities=entities)
    )
    watch_scene(reload, reloader)
    reload.start()
    time.sleep(0.1)
    return app, reloader


def step_until(app: App, condition: Callable[[], bool], timeout: float = 3.0) -> float:
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        app.step(1 / 60)
        if condition():
            return time.monotonic() - start
        time.sleep(0.005)
    raise AssertionError("the reload did not arrive in time")


def snapshot(world: World) -> dict[str, list[int]]:
    return {path: [id(c) for c in world.components_of(e)] for path in world.paths() if (e := world.entity(path))}


@pytest.fixture
def running(scene: Path) -> Iterator[Running]:
    """The scene open in an App whose hot reload watches it; stopped and closed afterwards."""
    app, reloader = open_app(scene)
    yield app, reloader
    app.reload.stop()  # type: ignore[union-attr]
    app.close()


@pytest.fixture
def scene(tmp_path: Path) -> Path:
    path = tmp_path / "scene.usda"
    path.write_text(scene_text())
    return path


def test_attribute_edit_changes_that_component_and_keeps_every_other_object(scene: Path, running: Running) -> None:
    app, _ = running
    world = app.world
    app.step(1 / 60)
    a = world.entity("/World/A")
    assert a is not None
    before = snapshot(world)
    from engine.scripts import Scripts

    camera = world.entity("/World/Camera")
    assert camera is not None
    rotator = world.component(camera, Scripts).instances[0]
    scene.write_text(scene_text(a_x=1.5, speed=20.0))
    step_until(app, lambda: abs(world.component(a, Transform).translation.x - 1.5) < 1e-6)
    assert snapshot(world) == before  # same entities, same component objects
    assert world.component(camera, Scripts).instances[0] is rotator
    assert rotator.speed == pytest.approx(20.0)  # the new parameter, in place


def test_material_edit_updates_the_material_in_place(scene: Path, running: Running) -> None:
    app, _ = running
    world = app.world
    a = world.entity("/World/A")
    assert a is not None
    key = world.component(a, MeshRenderer).material
    material: Material = world.materials[key]
    mesh = world.meshes[world.component(a, MeshRenderer).mesh]
    scene.write_text(scene_text(roughness=0.9))
    step_until(app, lambda: world.materials[key].roughness == pytest.approx(0.9))
    assert world.materials[key] is material
    assert world.meshes[world.component(a, MeshRenderer).mesh] is mesh  # not re-read into a new object


def test_add_and_delete_prims(scene: Path, running: Running) -> None:
    app, _ = running
    world = app.world
    b = world.entity("/World/B")
    assert b is not None
    counter = Counter()
    attach(world, b, counter)
    app.step(1 / 60)  # started
    keep = snapshot(world)["/World/A"]
    scene.write_text(scene_text(drop_b=True, extra=CUBE.format(name="C", x=-3.0)))
    step_until(app, lambda: world.entity("/World/C") is not None and world.entity("/World/B") is None)
    assert counter.destroyed_calls == 1
    assert snapshot(world)["/World/A"] == keep
    c = world.entity("/World/C")
    assert c is not None and world.component(c, Transform).parent == world.entity("/World")
    app.step(1 / 60)
    assert counter.destroyed_calls == 1


def test_a_truncated_file_keeps_the_last_good_scene(
    scene: Path, running: Running, caplog: pytest.LogCaptureFixture
) -> None:
    app, reloader = running
    world = app.world
    before = snapshot(world)
    text = scene_text(a_x=5.0)
    scene.write_text(text[: len(text) // 2])
    deadline = time.monotonic() + 2
    while time.monotonic() < deadline and not any("refused" in r.getMessage() for r in caplog.records):
        app.step(1 / 60)
        time.sleep(0.01)
    errors = [r.getMessage() for r in caplog.records if "refused" in r.getMessage()]
    assert errors and str(scene) in errors[0] and "line" in errors[0]
    assert snapshot(world) == before
    a = world.entity("/World/A")
    assert a is not None and world.component(a, Transform).translation.x == 0.0
    scene.write_text(text)  # the next good save recovers
    step_until(app, lambda: world.component(a, Transform).translation.x == pytest.approx(5.0))


def test_twenty_saves_in_200_ms_are_one_or_two_reloads(scene: Path, running: Running) -> None:
    app, reloader = running
    world = app.world
    reloads: list[object] = []
    original = reloader.reload

    def counting(paths: set[Path]) -> object:
        result = original(paths)
        reloads.append(result)
        return result

    reloader.reload = counting  # type: ignore[method-assign]
    a = world.entity("/World/A")
    assert a is not None
    for i in range(20):
        scene.write_text(scene_text(a_x=0.1 * (i + 1)))
        app.step(1 / 60)
        time.sleep(0.01)
    step_until(app, lambda: world.component(a, Transform).translation.x == pytest.approx(2.0))
    for _ in range(10):
        app.step(1 / 60)
        time.sleep(0.01)
    assert 1 <= len(reloads) <= 2


def test_scripts_named_by_a_prim_follow_its_engine_scripts(scene: Path, running: Running) -> None:
    from engine.scripts import Scripts

    app, _ = running
    world = app.world
    camera = world.entity("/World/Camera")
    assert camera is not None
    app.step(1 / 60)
    first = world.component(camera, Scripts).instances[0]
    text = scene_text().replace('engine:scripts = ["Rotator"]', 'engine:scripts = ["Rotator", "Orbit"]')
    scene.write_text(text)
    step_until(app, lambda: len(world.component(camera, Scripts).instances) == 2)
    names = [type(s).__name__ for s in world.component(camera, Scripts).instances]
    assert names == ["Rotator", "Orbit"]
    assert first.destroyed  # the old instance got on_destroy; new ones were made from the spec
    b = world.entity("/World/B")
    assert b is not None and not world.has_component(b, Scripts)  # nobody else gained scripts
