"""Script plugins from installed packages: the example package in examples/, built as a wheel and
unpacked onto sys.path (what pip install does for a pure-Python wheel, so importlib.metadata reads
the real entry_points.txt its pyproject makes); Unity order and error isolation across origins;
`speculum scripts`; and `speculum render` running a scene's scripts, with and without --trust."""

from __future__ import annotations

import logging
import sys
import tomllib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from plugin_helpers import (
    EXAMPLE,
    build_and_unpack_wheel,
    fake_distribution,
    loader_makes_script_specs,
    on_sys_path,
    write_scene_script,
    write_usda,
)

from engine.app import App
from engine.cli import main
from engine.components import Material, MeshRenderer, ScriptSpec, Transform
from engine.scripts import Registry, attach_scene_scripts
from engine.scripts.trust import CONFIG_ENV
from engine.world import World


@pytest.fixture(autouse=True)
def _private_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CONFIG_ENV, str(tmp_path / "config"))


@pytest.fixture(scope="module")
def example_installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The example plugin package, installed (wheel built from its pyproject, unpacked on sys.path)."""
    site = build_and_unpack_wheel(EXAMPLE, tmp_path_factory.mktemp("example-plugin"))
    with on_sys_path(site, "speculum_example_plugin"):
        yield site


ORDER_PLUGIN = '''
    from engine import Script

    EVENTS = []


    class Logger(Script):
        label: str = ""

        def on_start(self):
            EVENTS.append(f"start {self.label}")

        def update(self, dt):
            EVENTS.append(f"update {self.label}")

        def on_destroy(self):
            EVENTS.append(f"destroy {self.label}")


    class Exploder(Script):
        def update(self, dt):
            raise RuntimeError("plugin boom")


    NOT_A_SCRIPT = 42
'''


@pytest.fixture
def order_plugin(tmp_path: Path) -> Iterator[object]:
    """An installed distribution 'order-plugin' registering Logger, Exploder, and two broken ids."""
    site = fake_distribution(
        tmp_path / "site",
        "order-plugin",
        {
            "Logger": "order_plugin:Logger",
            "Exploder": "order_plugin:Exploder",
            "NotAScript": "order_plugin:NOT_A_SCRIPT",
            "Missing": "order_plugin_missing:Thing",
        },
        {"order_plugin.py": ORDER_PLUGIN},
    )
    with on_sys_path(site, "order_plugin"):
        import order_plugin

        yield order_plugin


def test_the_example_pyproject_registers_both_scripts() -> None:
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())
    assert project["project"]["entry-points"]["speculum.scripts"] == {
        "Bobbing": "speculum_example_plugin.bobbing:Bobbing",
        "ColorCycle": "speculum_example_plugin.color_cycle:ColorCycle",
    }


def test_the_installed_example_package_is_found_through_its_entry_points(example_installed: Path) -> None:
    registry = Registry()
    for script_id in ("Bobbing", "ColorCycle"):
        info = registry.get(script_id)
        assert info is not None and info.origin == "package"
        assert info.label == "package speculum-example-plugin"
        assert str(example_installed) in sys.modules[info.load().__module__].__file__
    assert [p.describe() for p in registry.get("Bobbing").params().values()] == [
        "amplitude: float = 0.25",
        "frequency: float = 0.5",
        "phase: float = 0",
        "axis: vec3 = (0, 1, 0)",
    ]


def test_the_example_scripts_run_in_a_scene(example_installed: Path) -> None:
    app = App()
    world = app.world
    world.materials["/Looks/White"] = Material(diffuse_color=(0.8, 0.8, 0.8))
    bob = world.spawn("/World/Bobber", ScriptSpec(["Bobbing"], {"Bobbing": {
        "amplitude": ("engine:Bobbing:amplitude", 0.5), "frequency": ("engine:Bobbing:frequency", 1.0)}}),
        translation=(0, 1, 0))
    world.meshes["/m"] = None  # the key only; nothing is drawn here
    spin = world.spawn("/World/Spinner", MeshRenderer("/m", "/Looks/White"),
                       ScriptSpec(["ColorCycle"], {"ColorCycle": {"period": ("engine:ColorCycle:period", 4.0)}}))
    world.spawn("/World/Other", MeshRenderer("/m", "/Looks/White"))
    report = attach_scene_scripts(world, None)
    assert report.errors == [] and report.warnings == []
    app.run(5, dt=0.05)  # a quarter of a period at 1 Hz: the top of the swing
    assert world.component(bob, Transform).translation.y == pytest.approx(1.5, abs=1e-5)
    renderer = world.component(spin, MeshRenderer)
    assert renderer.material == "/World/Spinner:ColorCycle"
    cycled = world.materials[renderer.material].diffuse_color
    assert cycled != pytest.approx((0.8, 0.8, 0.8))
    assert world.materials["/Looks/White"].diffuse_color == (0.8, 0.8, 0.8)  # the shared one is kept
    app.close()


def test_unity_order_and_error_isolation_hold_across_origins(
    tmp_path: Path, order_plugin: object, caplog: pytest.LogCaptureFixture
) -> None:
    folder = tmp_path / "game"
    write_scene_script(
        folder,
        "local",
        """
        import order_plugin

        from engine import Script


        class Local(Script):
            def on_start(self):
                order_plugin.EVENTS.append("start local")

            def update(self, dt):
                order_plugin.EVENTS.append("update local")
                if self.frame == 1:
                    raise ValueError("local boom")
        """,
    )
    world = World()
    world.spawn("/A", ScriptSpec(["Logger", "Exploder"], {"Logger": {"label": ("engine:Logger:label", "a")}}))
    world.spawn("/B", ScriptSpec(["local", "Rotator"]))
    world.spawn("/C", ScriptSpec(["Logger"], {"Logger": {"label": ("engine:Logger:label", "c")}}))
    report = attach_scene_scripts(world, folder, trust=True)
    assert report.errors == []
    app = App(world)
    with caplog.at_level(logging.ERROR):
        app.run(3)
        app.close()
    events = order_plugin.EVENTS  # type: ignore[attr-defined]
    assert events[:6] == ["start a", "start local", "start c", "update a", "update local", "update c"]
    assert events[6:] == ["update a", "update local", "update c", "update a", "update c", "destroy a", "destroy c"]
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 2
    assert "Exploder on /A raised in update" in errors[0]
    assert "Local on /B raised in update" in errors[1]
    rotator = next(s for s in report.instances if type(s).__name__ == "Rotator")
    assert rotator.enabled and not rotator.failed  # its neighbour's failure did not touch it


def test_a_package_script_that_cannot_load_is_one_error_and_the_rest_runs(order_plugin: object) -> None:
    world = World()
    world.spawn("/A", ScriptSpec(["Missing", "Logger"]))
    world.spawn("/B", ScriptSpec(["NotAScript"]))
    report = attach_scene_scripts(world, None)
    assert len(report.errors) == 2
    assert report.errors[0].startswith("/A: script 'Missing' (package order-plugin) could not be loaded")
    assert report.errors[1].startswith("/B: ") and "not a subclass of engine.Script" in report.errors[1]
    assert [type(s).__name__ for s in report.instances] == ["Logger"]
    world.close()


def test_scripts_command_lists_built_ins_and_packages(
    example_installed: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["scripts"]) == 0
    out = capsys.readouterr().out
    assert "  Bobbing  package speculum-example-plugin (speculum_example_plugin.bobbing:Bobbing)" in out
    assert "  FlyCamera  built-in" in out and "    speed: float = 3" in out
    assert "    axis: vec3 = (0, 1, 0)" in out


# -- end to end, through engine/scene's loader ---------------------------------------------------


@pytest.fixture
def loader_ready(tmp_path: Path) -> None:
    """The loader turns engine:scripts into ScriptSpec (issue 3 landed: a failure, not a skip)."""
    assert loader_makes_script_specs(tmp_path), "engine/scene no longer fills ScriptSpec from engine:scripts"


SIDE_EFFECT = '''
    from pathlib import Path

    from engine import Script


    class Mark(Script):
        def on_start(self) -> None:
            (Path(__file__).resolve().parents[1] / "ran.txt").write_text("ran")
'''


def _scene_with_local_script(tmp_path: Path) -> Path:
    scene = write_usda(tmp_path / "game" / "scene.usda", {
        "Thing": ['custom string[] engine:scripts = ["mark", "Rotator"]', "custom float engine:Rotator:speed = 2"],
        "Typo": ['custom string[] engine:scripts = ["../evil"]'],
    })
    write_scene_script(scene.parent, "mark", SIDE_EFFECT)
    return scene


def test_scripts_command_on_a_scene(
    tmp_path: Path, loader_ready: None, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = _scene_with_local_script(tmp_path)
    assert main(["scripts", str(scene)]) == 0
    out = capsys.readouterr().out
    assert "  mark  scene folder (scripts/mark.py); the folder is not trusted" in out
    assert "  /World/Thing\n    mark  does not run: the scene folder is not trusted\n" in out
    assert "    Rotator  runs\n      speed = 2 (engine:Rotator:speed)\n      axis = (0, 1, 0) (default)\n" in out
    assert "  /World/Typo\n    ../evil  error: engine:scripts names '../evil'" in out
    assert "not trusted: its own scripts do not run; pass --trust" in out
    assert not (scene.parent / "ran.txt").exists()
    assert main(["scripts", str(scene), "--trust"]) == 0
    out = capsys.readouterr().out
    assert "    mark  runs" in out and "(trusted: --trust)" in out
    assert not (scene.parent / "ran.txt").exists()  # listing imports, but runs no hook


def test_render_runs_the_scenes_scripts_only_with_trust(
    tmp_path: Path, loader_ready: None, caplog: pytest.LogCaptureFixture
) -> None:
    scene = _scene_with_local_script(tmp_path)
    with caplog.at_level(logging.WARNING):
        assert main(["render", str(scene), "-o", str(tmp_path / "a.png"), "--size", "16x16"]) == 0
    assert not (scene.parent / "ran.txt").exists()
    warnings = [r.getMessage() for r in caplog.records if "not trusted" in r.getMessage()]
    assert len(warnings) == 1 and "/World/Thing (mark)" in warnings[0] and "--trust" in warnings[0]
    assert any("'../evil'" in r.getMessage() and r.levelno == logging.ERROR for r in caplog.records)
    assert main(["render", str(scene), "-o", str(tmp_path / "b.png"), "--size", "16x16", "--trust"]) == 0
    assert (scene.parent / "ran.txt").read_text() == "ran"


def test_the_example_scene_renders_with_its_scripts(
    tmp_path: Path, example_installed: Path, loader_ready: None
) -> None:
    from engine.scene.load import load_scene

    scene = EXAMPLE / "scenes" / "example.usda"
    app = App()
    load_scene(scene, app.world)
    report = attach_scene_scripts(app.world, scene)
    assert report.errors == [] and report.warnings == []
    assert sorted((u.prim, u.id) for u in report.uses) == [
        ("/World/Bobber", "Bobbing"), ("/World/Camera", "Orbit"), ("/World/Spinner", "ColorCycle"),
        ("/World/Spinner", "Rotator"),
    ]
    spinner = app.world.entity("/World/Spinner")
    app.run(10)
    assert app.world.component(spinner, MeshRenderer).material == "/World/Spinner:ColorCycle"
    q = app.world.component(spinner, Transform).rotation
    assert abs(q.w) < 1.0  # it turned
    app.close()
    out = tmp_path / "example.npy"
    assert main(["render", str(scene), "-o", str(out), "--size", "32x24", "--frames", "3"]) == 0
    assert np.isfinite(np.load(out)).all()
