"""ScriptSystem hook order and failure isolation; App's frame order."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from pyglm import glm

from engine.app import App
from engine.components import Transform
from engine.scripts import Script, attach
from engine.world import World


class Recorder(Script):
    label: str = ""
    log: list[str] | None = None

    def on_start(self) -> None:
        assert self.log is not None
        self.log.append(f"start {self.label}")

    def update(self, dt: float) -> None:
        assert self.log is not None
        self.log.append(f"update {self.label}")

    def on_destroy(self) -> None:
        assert self.log is not None
        self.log.append(f"destroy {self.label}")


class Exploding(Script):
    calls: int = 0

    def update(self, dt: float) -> None:
        self.calls += 1
        raise RuntimeError("boom")


def test_all_new_scripts_start_before_any_updates() -> None:
    app = App()
    events: list[str] = []
    for name in ("a", "b", "c"):
        e = app.world.spawn(f"/{name}")
        attach(app.world, e, Recorder(label=name, log=events))
    app.step(1 / 60)
    assert events == ["start a", "start b", "start c", "update a", "update b", "update c"]
    events.clear()
    app.step(1 / 60)
    assert events == ["update a", "update b", "update c"]  # on_start ran once only
    app.close()


def test_script_added_later_starts_before_its_first_update() -> None:
    app = App()
    events: list[str] = []
    attach(app.world, app.world.spawn("/a"), Recorder(label="a", log=events))
    app.step(0.1)
    attach(app.world, app.world.spawn("/b"), Recorder(label="b", log=events))
    events.clear()
    app.step(0.1)
    assert events == ["start b", "update a", "update b"]
    app.close()


def test_on_destroy_on_removal_and_on_unload() -> None:
    app = App()
    events: list[str] = []
    parent = app.world.spawn("/p")
    attach(app.world, parent, Recorder(label="p", log=events))
    attach(app.world, app.world.spawn("/p/c", parent=parent), Recorder(label="c", log=events))
    attach(app.world, app.world.spawn("/k"), Recorder(label="k", log=events))
    never_started = app.world.spawn("/late")
    app.step(0.1)
    attach(app.world, never_started, Recorder(label="late", log=events))
    events.clear()
    app.world.destroy(parent)
    assert events == ["destroy c", "destroy p"]  # children first
    events.clear()
    app.close()
    assert events == ["destroy k"]  # the script that never started gets no on_destroy


def test_raising_script_logged_once_with_path_and_disabled(caplog: pytest.LogCaptureFixture) -> None:
    app = App()
    events: list[str] = []
    bad = Exploding()
    attach(app.world, app.world.spawn("/World/Bad"), bad)
    attach(app.world, app.world.spawn("/World/Good"), Recorder(label="good", log=events))
    with caplog.at_level(logging.ERROR):
        for _ in range(5):
            app.step(1 / 60)
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1
    assert "/World/Bad" in errors[0].getMessage() and "update" in errors[0].getMessage()
    assert errors[0].exc_info is not None and "boom" in str(errors[0].exc_info[1])
    assert bad.calls == 1 and not bad.enabled
    assert events.count("update good") == 5  # the others went on
    app.close()


class Mover(Script):
    def update(self, dt: float) -> None:
        self.transform.translation = glm.vec3(self.time + dt, 0.0, 0.0)


class MatrixRecorder:
    """Stands where RenderSystem stands and records what it would draw."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def process(self, world: World, dt: float) -> None:
        e = world.entity("/moved/child")
        assert e is not None
        self.seen.append(world.component(e, Transform).world_matrix)


def test_a_scripts_move_is_drawn_in_the_same_frame() -> None:
    recorder = MatrixRecorder()
    app = App(render=recorder)
    moved = app.world.spawn("/moved")
    app.world.spawn("/moved/child", parent=moved, translation=(0, 1, 0))
    attach(app.world, moved, Mover())
    app.run(3, dt=0.5)
    # Frame k moves the parent to x = 0.5 * (k + 1); the child is drawn there in that same frame.
    xs = [m[0, 3] for m in recorder.seen]
    assert xs == pytest.approx([0.5, 1.0, 1.5])
    assert all(m[1, 3] == pytest.approx(1.0) for m in recorder.seen)
    app.close()


def test_frame_order() -> None:
    app = App(render=MatrixRecorder())
    names = [type(s).__name__ for s in app.systems]
    assert names == ["TransformSystem", "ScriptSystem", "TransformSystem", "MatrixRecorder"]
    app.close()


def test_unknown_parameter_is_refused() -> None:
    with pytest.raises(TypeError, match="speed"):
        Recorder(speed=3.0)
