"""Array systems over columnar components: real Worlds and App frames. Rows stay right across spawn
and destroy, written Transform rows are recomposed by the flush in the same frame, row indices are
rebuilt only when rows come and go, discovery (built-ins, entry points, the scene folder with and
without trust, USD ``engine:`` data), and a failing system is logged once and disabled."""

from __future__ import annotations

import importlib.metadata
import logging
import math
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from plugin_helpers import on_sys_path, write_scene_script, write_usda
from pyglm import glm

import engine.systems.arrays as arrays
from engine.app import App
from engine.components import Transform
from engine.components.columns import Columnar, ColumnStore, columns, existing_columns
from engine.scene.load import load_scene
from engine.scripts import Registry, attach, attach_scene_scripts
from engine.scripts.builtins import Rotator
from engine.scripts.trust import CONFIG_ENV
from engine.systems.arrays import ArraySystem, Columns, add_system, systems_of
from engine.systems.spin import Spin, Spinner
from engine.world import World

DT = 1.0 / 60.0


@pytest.fixture(autouse=True)
def _private_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CONFIG_ENV, str(tmp_path / "config"))


def _angle_about_y(world: World, entity: int) -> float:
    """The entity's rotation angle about +Y in degrees, in [0, 360), from its world matrix."""
    m = world.component(entity, Transform).world_matrix
    return math.degrees(math.atan2(m[0, 2], m[0, 0])) % 360.0


class Drift(Columnar):
    """A velocity, for a second test system."""

    velocity: glm.vec3 = glm.vec3(0.0, 0.0, 0.0)
    moved: int = 0


class Mover(ArraySystem):
    query: ClassVar[tuple[type, ...]] = (Transform, Drift)
    writes: ClassVar[dict[type, tuple[str, ...]]] = {Transform: ("translation",), Drift: ("moved",)}

    def update(self, dt: float, columns: Columns) -> None:
        columns[Transform].translation += columns[Drift].velocity * np.float32(dt)
        columns[Drift].moved += 1


# -- the built-in Spinner -------------------------------------------------------------------------


def test_spinner_turns_like_the_rotator_script() -> None:
    app = App()
    world = app.world
    scripted = world.spawn("/scripted")
    attach(world, scripted, Rotator(speed=30.0, axis=glm.vec3(1, 2, 3)))
    spun = world.spawn("/spun")
    columns(world).add(spun, Spin(speed=30.0, axis=glm.vec3(1, 2, 3)))
    app.run(90, dt=DT)
    a, b = world.component(scripted, Transform), world.component(spun, Transform)
    assert abs(glm.dot(a.rotation, b.rotation)) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(a.world_matrix, b.world_matrix, atol=1e-4)
    assert glm.length(b.rotation) == pytest.approx(1.0, abs=1e-6)
    app.close()


def test_the_arrays_stage_runs_after_scripts_and_before_the_flush_with_its_own_timing() -> None:
    app = App()
    names = [name for name, _ in app.stages]
    assert names.index("scripts") < names.index("arrays") < names.index("flush")
    app.step(DT)
    assert "arrays" in app.timings
    assert [type(s) for s in app.arrays.systems(app.world)] == [Spinner]  # the built-in, found once
    app.close()


def test_a_world_without_columnar_data_never_makes_a_store() -> None:
    app = App()
    app.world.spawn("/plain")
    app.run(3)
    assert existing_columns(app.world) is None
    app.close()


def test_written_rows_are_recomposed_by_the_flush_in_the_same_frame() -> None:
    app = App()
    world = app.world
    parent = world.spawn("/p")
    child = world.spawn("/p/c", parent=parent, translation=(1.0, 0.0, 0.0))
    columns(world).add(parent, Spin(speed=90.0 / DT))  # a quarter turn per frame
    app.step(DT)
    # The parent turned +90 degrees about +Y, carrying the child from +X to -Z, this frame.
    assert _angle_about_y(world, parent) == pytest.approx(90.0, abs=1e-3)
    np.testing.assert_allclose(world.component(child, Transform).world_position, (0.0, 0.0, -1.0), atol=1e-5)
    assert not world.transforms.any_dirty
    app.close()


# -- rows across spawn and destroy ------------------------------------------------------------------


def test_rows_stay_right_across_spawn_and_destroy(monkeypatch: pytest.MonkeyPatch) -> None:
    builds: list[int] = []
    original = arrays._build_match

    def counting(*args: object) -> object:
        match = original(*args)  # type: ignore[arg-type]
        builds.append(match.count)
        return match

    monkeypatch.setattr(arrays, "_build_match", counting)
    app = App()
    world = app.world
    store = columns(world)
    # Each entity spins at its own rate; its angle after k frames is rate * k frames.
    speeds: dict[int, float] = {}
    frames: dict[int, int] = {}
    for i in range(8):
        e = world.spawn(f"/e{i}")
        if i % 3 != 2:  # some entities have no Spin: never touched
            store.add(e, Spin(speed=float(i + 1)))
            speeds[e] = float(i + 1)
            frames[e] = 0

    def run(n: int) -> None:
        for _ in range(n):
            app.step(1.0)
            for e in frames:
                frames[e] += 1

    run(3)
    assert builds == [6]  # built once; steady frames reuse the rows
    doomed = [e for e in speeds][1:4]
    for e in doomed:
        world.destroy(e)
        del speeds[e], frames[e]
    for i in range(8, 11):  # recycled rows: the runs are no longer contiguous
        e = world.spawn(f"/e{i}")
        store.add(e, Spin(speed=float(i + 1)))
        speeds[e], frames[e] = float(i + 1), 0
    run(4)
    assert builds == [6, 6]
    for e, speed in speeds.items():
        assert _angle_about_y(world, e) == pytest.approx(speed * frames[e] % 360.0, abs=1e-3), world.path_of(e)
    for i in (2, 5):  # no Spin
        assert _angle_about_y(world, world.entity(f"/e{i}")) == pytest.approx(0.0, abs=1e-6)
    # Removing a row and changing values
    some = next(iter(speeds))
    store.remove(some, Spin)
    value = store.get(next(iter(speeds.keys() - {some})), Spin)
    assert isinstance(value, Spin)
    run(1)
    assert builds == [6, 6, 5]
    app.close()


def test_gathered_columns_are_written_back_and_undeclared_fields_are_read_only(
    caplog: pytest.LogCaptureFixture,
) -> None:
    class Sneaky(ArraySystem):
        query: ClassVar[tuple[type, ...]] = (Transform, Drift)

        def update(self, dt: float, columns: Columns) -> None:
            columns[Transform].scale[:] = 2.0  # not in writes

    app = App()
    world = app.world
    store = columns(world)
    entities = [world.spawn(f"/d{i}") for i in range(4)]
    for i, e in enumerate(entities):
        if i != 1:
            store.add(e, Drift(velocity=glm.vec3(i, 0, 0)))
    world.destroy(entities[0])  # rows 1.. of Drift remain; transform rows 2, 3 with a gap before
    add_system(world, Mover())
    add_system(world, Sneaky())
    with caplog.at_level(logging.ERROR):
        app.run(3, dt=1.0)
    assert world.component(entities[2], Transform).world_position.x == pytest.approx(6.0)
    assert world.component(entities[3], Transform).world_position.x == pytest.approx(9.0)
    assert world.component(entities[1], Transform).world_position.x == 0.0
    assert store.get(entities[3], Drift).moved == 3  # type: ignore[union-attr]
    assert world.component(entities[3], Transform).scale == glm.vec3(1.0)
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert errors == ["array system Sneaky raised in update; it is disabled"]
    assert [s.name for s in systems_of(world) if s.failed] == ["Sneaky"]
    app.close()


def test_a_failing_system_is_logged_once_and_the_others_go_on(caplog: pytest.LogCaptureFixture) -> None:
    class Broken(ArraySystem):
        query: ClassVar[tuple[type, ...]] = (Spin,)

        def update(self, dt: float, columns: Columns) -> None:
            raise RuntimeError("array boom")

    app = App()
    world = app.world
    e = world.spawn("/e")
    columns(world).add(e, Spin(speed=60.0))
    broken = Broken()
    add_system(world, broken)
    with caplog.at_level(logging.ERROR):
        app.run(6, dt=0.25)
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1
    assert "array system Broken raised in update" in errors[0].getMessage()
    assert "array boom" in (errors[0].exc_text or "")
    assert broken.failed
    assert _angle_about_y(world, e) == pytest.approx(90.0, abs=1e-3)  # Spinner went on
    app.close()


def test_declarations_are_checked() -> None:
    class NoColumns(ArraySystem):
        query: ClassVar[tuple[type, ...]] = (Transform,)

    class WritesElsewhere(ArraySystem):
        query: ClassVar[tuple[type, ...]] = (Spin,)
        writes: ClassVar[dict[type, tuple[str, ...]]] = {Spin: ("spead",)}

    world = World()
    with pytest.raises(TypeError, match="at least one Columnar"):
        add_system(world, NoColumns())
    with pytest.raises(TypeError, match="no writable field 'spead'"):
        add_system(world, WritesElsewhere())

    class Text(Columnar):
        label: str = ""

    with pytest.raises(TypeError, match="cannot be a column"):
        columns(world).add(world.spawn("/t"), Text())
    with pytest.raises(TypeError, match="no field 'sped'"):
        Spin(sped=1.0)
    world.close()


def test_two_worlds_have_their_own_columns() -> None:
    a, b = World("a"), World("b")
    ea, eb = a.spawn("/x"), b.spawn("/x")
    columns(a).add(ea, Spin(speed=1.0))
    assert isinstance(columns(b), ColumnStore) and columns(b) is not columns(a)
    assert not columns(b).has(eb, Spin)
    assert columns(a).get(ea, Spin).speed == 1.0  # type: ignore[union-attr]
    a.close()
    assert len(columns(a).table(Spin)) == 0  # the world's close destroyed its rows
    b.close()


# -- discovery ----------------------------------------------------------------------------------------


def test_a_scene_gives_entities_spin_from_engine_data(tmp_path: Path) -> None:
    scene = write_usda(tmp_path / "game" / "scene.usda", {
        "Fast": ['custom string[] engine:scripts = ["Spin"]', "custom float engine:Spin:speed = 90",
                 "custom float3 engine:Spin:axis = (0, 2, 0)"],
        "Bad": ['custom string[] engine:scripts = ["Spin"]', 'custom string engine:Spin:speed = "fast"'],
        "Still": [],
    })
    app = App()
    world = app.world
    load_scene(scene, world)
    report = attach_scene_scripts(world, scene)
    assert report.errors == []
    assert len(report.warnings) == 1 and "engine:Spin:speed" in report.warnings[0]
    app.run(30, dt=1.0 / 30.0)
    assert _angle_about_y(world, world.entity("/World/Fast")) == pytest.approx(90.0, abs=1e-3)
    assert _angle_about_y(world, world.entity("/World/Bad")) == pytest.approx(45.0, abs=1e-3)  # the default
    assert _angle_about_y(world, world.entity("/World/Still")) == pytest.approx(0.0, abs=1e-6)
    app.close()


WOBBLE = '''
    from typing import ClassVar

    import numpy as np
    from pathlib import Path
    from pyglm import glm

    from engine.components import Transform
    from engine.components.columns import Columnar
    from engine.systems.arrays import ArraySystem

    HERE = Path(__file__).resolve().parent.parent
    (HERE / "imported.txt").write_text("the module ran")


    class Lift(Columnar):
        rate: float = 1.0


    class Lifter(ArraySystem):
        query: ClassVar[tuple] = (Transform, Lift)
        writes: ClassVar[dict] = {Transform: ("translation",)}

        def update(self, dt, columns):
            columns[Transform].translation[:, 1] += columns[Lift].rate * np.float32(dt)
'''


def _lift_scene(tmp_path: Path) -> Path:
    folder = tmp_path / "game"
    write_scene_script(folder, "lifting", WOBBLE)
    return write_usda(folder / "scene.usda", {
        "Up": ['custom string[] engine:scripts = ["Lift"]', "custom double engine:Lift:rate = 2"],
    })


def test_a_trusted_scene_folder_runs_its_systems(tmp_path: Path) -> None:
    scene = _lift_scene(tmp_path)
    registry = Registry(scene.parent, trusted=True)
    assert [i.id for i in registry.systems()] == ["Lifter", "Spinner"]
    assert registry.get("Lift") is not None and registry.get("lifting") is None  # not a script module
    app = App()
    world = app.world
    load_scene(scene, world)
    report = attach_scene_scripts(world, scene, trust=True)
    assert report.errors == [] and report.warnings == []
    app.run(10, dt=0.1)
    assert world.component(world.entity("/World/Up"), Transform).world_position.y == pytest.approx(2.0, abs=1e-5)
    assert [s.name for s in systems_of(world)] == ["Lifter", "Spinner"]
    app.close()


def test_an_untrusted_scene_folder_imports_nothing_and_says_so(tmp_path: Path) -> None:
    scene = _lift_scene(tmp_path)
    app = App()
    world = app.world
    load_scene(scene, world)
    report = attach_scene_scripts(world, scene, trust=False)
    assert report.errors == []
    assert len(report.warnings) == 2
    assert "/World/Up (Lift)" in report.warnings[0]
    assert "array system(s) Lifter do not run" in report.warnings[1] and "--trust" in report.warnings[1]
    app.run(5, dt=0.1)
    assert not (scene.parent / "imported.txt").exists()
    assert world.component(world.entity("/World/Up"), Transform).world_position.y == 0.0
    assert [s.name for s in systems_of(world)] == ["Spinner"]
    # Listing reads the column's fields from the source, without running it.
    info = report.registry.get("Lift")
    assert info is not None and [p.describe() for p in info.params().values()] == ["rate: float = 1"]
    app.close()


PLUGIN = '''
    from typing import ClassVar

    import numpy as np

    from engine.components.columns import Columnar
    from engine.systems.arrays import ArraySystem


    class Counter(Columnar):
        ticks: int = 0


    class Counting(ArraySystem):
        query: ClassVar[tuple] = (Counter,)
        writes: ClassVar[dict] = {Counter: ("ticks",)}

        def update(self, dt, columns):
            columns[Counter].ticks += 1


    NOT_A_SYSTEM = 3
'''


@pytest.fixture
def systems_plugin(tmp_path: Path) -> Iterator[None]:
    """An installed distribution 'array-plugin' with group speculum.systems: Counting (whose query
    registers Counter), and an entry that is neither a system nor a column."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "array_plugin.py").write_text(textwrap.dedent(PLUGIN))
    info = site / "array_plugin-0.0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: array-plugin\nVersion: 0.0.1\n")
    (info / "entry_points.txt").write_text(
        "[speculum.systems]\nCounting = array_plugin:Counting\nOdd = array_plugin:NOT_A_SYSTEM\n"
    )
    with on_sys_path(site, "array_plugin"):
        assert importlib.metadata.entry_points(group="speculum.systems")
        yield


def test_systems_of_installed_packages_are_found_through_entry_points(systems_plugin: None) -> None:
    registry = Registry()
    assert [(i.id, i.label) for i in registry.systems()] == [
        ("Counting", "package array-plugin"), ("Spinner", "built-in")]
    counter = registry.get("Counter")
    assert counter is not None and counter.kind == "column" and counter.label == "package array-plugin"
    assert any("'Odd'" in p and "neither an ArraySystem nor a Columnar" in p for p in registry.problems)
    world = World()
    app = App(world)
    e = world.spawn("/c", )
    columns(world).add(e, counter.load()())
    app.run(4)  # no scene attached: the built-ins' and packages' systems run
    assert columns(world).table(counter.load())["ticks"][columns(world).table(counter.load()).row_of(e)] == 4
    app.close()


def test_the_documented_example_runs() -> None:
    text = (Path(__file__).resolve().parents[1] / "docs" / "scripts.md").read_text()
    section = text[text.index("## Array systems"):]
    code = section[section.index("```python") + len("```python"):]
    code = code[: code.index("```")]
    namespace: dict[str, object] = {"__name__": "docs_array_example"}
    exec(compile(code, "docs/scripts.md", "exec"), namespace)
    drift, drifter = namespace["Drift"], namespace["Drifter"]
    app = App()
    world = app.world
    e = world.spawn("/moving")
    columns(world).add(e, drift(velocity=glm.vec3(1.0, 0.0, -2.0)))  # type: ignore[operator]
    add_system(world, drifter())  # type: ignore[operator]
    app.run(4, dt=0.5)
    np.testing.assert_allclose(world.component(e, Transform).world_position, (2.0, 0.0, -4.0), atol=1e-6)
    app.close()


def test_speculum_scripts_lists_columns_and_array_systems(capsys) -> None:
    from engine.cli import main

    assert main(["scripts"]) == 0
    out = capsys.readouterr().out
    assert "Spin  built-in (engine.systems.spin:Spin), column" in out
    systems = out.split("array systems (they run over every entity with their columns):\n", 1)[1]
    assert systems.splitlines()[0].strip() == "Spinner  built-in (engine.systems.spin:Spinner)"


def test_a_reload_that_changes_a_column_value_reaches_the_row(tmp_path: Path) -> None:
    from engine.scene.reconcile import SceneReloader

    scene = write_usda(tmp_path / "game" / "scene.usda", {
        "Fast": ['custom string[] engine:scripts = ["Spin"]', "custom float engine:Spin:speed = 90"],
    })
    world = World("reload")
    loaded = load_scene(scene, world)
    attach_scene_scripts(world, scene)
    entity = world.entity("/World/Fast")
    assert columns(world).get(entity, Spin).speed == 90.0  # type: ignore[union-attr]
    scene.write_text(scene.read_text().replace("engine:Spin:speed = 90", "engine:Spin:speed = 30"))
    assert SceneReloader(world, loaded).reload({scene}).error is None
    assert columns(world).get(entity, Spin).speed == 30.0  # type: ignore[union-attr]
    world.close()
