"""The registry and the trust model: where ids resolve, what an untrusted scene folder may not do,
and ids that would name paths."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import platformdirs
import pytest
from plugin_helpers import write_scene_script

from engine.app import App
from engine.components import ScriptSpec
from engine.scripts import Registry, attach_scene_scripts, plan_scene_scripts
from engine.scripts.registry import id_problem
from engine.scripts.trust import CONFIG_ENV, config_dir, config_file, decide, read_trusted
from engine.world import World

# A scene-folder script whose running leaves a file next to the scene: at import (top-level code)
# and in on_start. The test asserts the files are absent when the folder is not trusted.
MARKER = '''
    from pathlib import Path

    from engine import Script

    HERE = Path(__file__).resolve().parent.parent
    (HERE / "imported.txt").write_text("the module ran")


    class Marker(Script):
        note: str = "ran"

        def on_start(self) -> None:
            (HERE / "started.txt").write_text(self.note)
'''


@pytest.fixture(autouse=True)
def config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A private config folder for each test, so the user's own trusted list never applies."""
    folder = tmp_path / "config"
    monkeypatch.setenv(CONFIG_ENV, str(folder))
    return folder


def _scene(tmp_path: Path, name: str = "game") -> Path:
    folder = tmp_path / name
    write_scene_script(folder, "marker", MARKER)
    (folder / "scene.usda").write_text("#usda 1.0\n")
    return folder / "scene.usda"


def _world(*prims: tuple[str, list[str], dict | None]) -> World:
    world = World()
    for path, ids, params in prims:
        world.spawn(path, ScriptSpec(ids=ids, params=params or {}))
    return world


def _run(world: World, scene: Path | None, trust: bool = False, frames: int = 1):
    report = attach_scene_scripts(world, scene, trust=trust)
    app = App(world)
    app.run(frames)
    app.close()
    return report


def test_untrusted_scene_loads_but_its_scripts_do_not_run_and_one_warning_lists_them(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    scene = _scene(tmp_path)
    world = _world(("/World/A", ["marker", "Rotator"], None), ("/World/B", ["marker"], None))
    with caplog.at_level(logging.WARNING):
        report = _run(world, scene)
    assert not (scene.parent / "imported.txt").exists() and not (scene.parent / "started.txt").exists()
    assert [type(s).__name__ for s in report.instances] == ["Rotator"]  # the built-in still runs
    (warning,) = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert "not trusted" in warning
    assert "/World/A (marker)" in warning and "/World/B (marker)" in warning
    assert "--trust" in warning and str(config_file()) in warning and str(scene.parent.resolve()) in warning
    assert report.errors == []
    assert [u.status for u in report.uses] == ["not trusted", "runs", "not trusted"]


def test_with_trust_the_scene_folders_script_runs(tmp_path: Path) -> None:
    scene = _scene(tmp_path)
    world = _world(("/World/A", ["marker"], {"marker": {"note": ("engine:marker:note", "hello")}}))
    report = _run(world, scene, trust=True)
    assert (scene.parent / "imported.txt").exists()
    assert (scene.parent / "started.txt").read_text() == "hello"
    assert report.warnings == [] and report.trust.reason == "--trust"


def test_a_folder_in_the_config_files_trusted_list_runs_and_so_do_its_subfolders(tmp_path: Path, config: Path) -> None:
    scene = _scene(tmp_path / "projects", "game")
    config.mkdir()
    config_file().write_text(f'trusted = ["{(tmp_path / "projects").as_posix()}"]\n')
    report = _run(_world(("/World/A", ["marker"], None)), scene)
    assert (scene.parent / "started.txt").exists()
    assert report.trust.trusted and str(config_file()) in report.trust.reason


def test_a_folder_next_to_a_trusted_one_is_not_trusted(tmp_path: Path, config: Path) -> None:
    scene = _scene(tmp_path, "game-other")
    (tmp_path / "game").mkdir()
    config.mkdir()
    config_file().write_text(f'trusted = ["{(tmp_path / "game").as_posix()}"]\n')
    _run(_world(("/World/A", ["marker"], None)), scene)
    assert not (scene.parent / "imported.txt").exists()


def test_a_bad_config_file_trusts_nothing_and_says_why(tmp_path: Path, config: Path) -> None:
    config.mkdir()
    config_file().write_text('trusted = ["/ok", "relative/dir", 3\n')  # not TOML
    paths = read_trusted()
    assert paths.folders == [] and "cannot be read as TOML" in paths.problems[0]
    config_file().write_text('trusted = ["relative/dir", 3, "~/x"]\n')
    paths = read_trusted()
    assert paths.folders == [(Path.home() / "x").resolve()]
    assert len(paths.problems) == 2
    assert not decide(tmp_path).trusted


def test_the_config_lives_in_platformdirs_user_config_dir_unless_overridden(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(CONFIG_ENV)
    assert config_dir() == Path(platformdirs.user_config_dir("speculum", appauthor=False))
    monkeypatch.setenv(CONFIG_ENV, "/somewhere/else")
    assert config_file() == Path("/somewhere/else/config.toml")


@pytest.mark.parametrize("bad_id", ["../evil", "../scripts/evil", "/abs/evil", "scripts/evil", "evil.py", "..",
                                    "C:\\evil", "~/evil", "", "a.b", "1abc"])
def test_ids_that_are_not_names_are_refused_even_when_trusted(tmp_path: Path, bad_id: str) -> None:
    scene = _scene(tmp_path)
    # A module the bad id might reach: one level above the scene folder, and under scripts/.
    write_scene_script(tmp_path, "evil", MARKER.replace("imported.txt", "evil.txt"))
    world = _world(("/World/Bad", [bad_id], None), ("/World/Good", ["Rotator"], None))
    report = _run(world, scene, trust=True)
    assert not list(tmp_path.rglob("evil.txt"))
    (error,) = report.errors
    assert error.startswith("/World/Bad: ") and repr(bad_id) in error and "refused" in error
    assert [type(s).__name__ for s in report.instances] == ["Rotator"]  # the rest of the scene runs
    assert id_problem(bad_id) is not None


def test_an_absolute_path_to_a_real_script_is_refused(tmp_path: Path) -> None:
    scene = _scene(tmp_path)
    target = str((scene.parent / "scripts" / "marker.py").resolve())
    report = _run(_world(("/World/Bad", [target], None)), scene, trust=True)
    assert not (scene.parent / "imported.txt").exists()
    assert "is a path" in report.errors[0]


@pytest.mark.skipif(os.name == "nt", reason="symbolic links need privileges on Windows")
def test_links_out_of_the_scene_folder_are_refused(tmp_path: Path) -> None:
    outside = write_scene_script(tmp_path / "elsewhere", "evil", MARKER)
    scene = _scene(tmp_path)
    (scene.parent / "scripts" / "linked.py").symlink_to(outside)
    registry = Registry(scene.parent, trusted=True)
    assert registry.get("linked") is None and registry.get("marker") is not None
    assert any("links outside" in p for p in registry.problems)
    # A scripts/ folder that is itself a link out of the scene folder: all refused.
    other = tmp_path / "other"
    other.mkdir()
    (other / "scripts").symlink_to(tmp_path / "elsewhere" / "scripts")
    registry = Registry(other, trusted=True)
    assert registry.get("evil") is None and "links outside" in registry.problems[0]


def test_an_unknown_id_is_one_error_naming_prim_and_id_and_the_rest_runs(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    world = _world(("/World/A", ["NoSuchScript", "Rotator"], None), ("/World/B", ["Rotator"], None))
    with caplog.at_level(logging.WARNING):
        report = _run(world, None)
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "/World/A" in errors[0] and "'NoSuchScript'" in errors[0]
    assert "Rotator" in errors[0]  # it lists the known ids
    assert len(report.instances) == 2


def test_scene_modules_one_class_each_helpers_and_relative_imports(tmp_path: Path) -> None:
    folder = tmp_path / "game"
    write_scene_script(folder, "_shared", "SPEED = 4.0\n")
    write_scene_script(
        folder,
        "fast",
        """
        from engine import Script

        from . import _shared


        class _Base(Script):
            pass


        class Fast(_Base):
            speed: float = _shared.SPEED
        """,
    )
    write_scene_script(
        folder,
        "two",
        """
        from engine import Script

        class One(Script):
            pass

        class Two(Script):
            pass
        """,
    )
    write_scene_script(folder, "broken", "raise ImportError('no such thing')\n")
    registry = Registry(folder, trusted=True)
    assert "_shared" not in registry.ids()
    world = _world(("/A", ["fast", "two", "broken"], None))
    report = attach_scene_scripts(world, folder, trust=True, registry=registry)
    (fast,) = report.instances
    assert type(fast).__name__ == "Fast" and fast.speed == 4.0
    assert len(report.errors) == 2
    assert "must define one public Script subclass" in report.errors[0] and "One, Two" in report.errors[0]
    assert "'broken'" in report.errors[1] and "no such thing" in report.errors[1]
    world.close()


def test_a_scene_script_shadows_a_built_in_of_the_same_id(tmp_path: Path) -> None:
    folder = tmp_path / "game"
    write_scene_script(folder, "Rotator", "from engine import Script\n\nclass Mine(Script):\n    pass\n")
    registry = Registry(folder, trusted=True)
    info = registry.get("Rotator")
    assert info is not None and info.origin == "scene"
    ((winner, hidden),) = registry.shadowed
    assert (winner.origin, hidden.origin) == ("scene", "built-in")
    # Untrusted, the scene's Rotator does not run, and the built-in does not stand in for it.
    report = plan_scene_scripts(_world(("/A", ["Rotator"], None)), folder)
    assert report.uses[0].status == "not trusted"


def test_planning_an_untrusted_scene_never_imports_its_modules(tmp_path: Path) -> None:
    scene = _scene(tmp_path)
    world = _world(("/World/A", ["marker"], {"marker": {"note": ("engine:marker:note", "x")}}))
    report = plan_scene_scripts(world, scene)
    info = report.registry.get("marker")
    assert info is not None and not info.runs
    assert [p.describe() for p in info.params().values()] == ["note: string = 'ran'"]  # read from the source
    assert not (scene.parent / "imported.txt").exists()
    with pytest.raises(Exception, match="not trusted"):
        info.load()
    assert not (scene.parent / "imported.txt").exists()
    world.close()
