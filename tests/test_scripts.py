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
    assert names == ["AnimationSystem", "TransformSystem", "ScriptSystem", "ArraySystems", "TransformSystem",
                     "MatrixRecorder"]
    app.close()


def test_unknown_parameter_is_refused() -> None:
    with pytest.raises(TypeError, match="speed"):
        Recorder(speed=3.0)


# -- destroying and creating entities from scripts ------------------------------------------------


class Killer(Script):
    """Destroys `victim` (a prim path; empty: itself) in its first update, `now` through World.destroy."""

    victim: str = ""
    now: bool = False
    log: list[str] | None = None

    def update(self, dt: float) -> None:
        assert self.log is not None
        self.log.append(f"update killer {self.frame}")
        target = self.entity if not self.victim else self.find(self.victim)
        if target is None:
            return
        if self.now:
            self._world().destroy(target)
        else:
            self.destroy(target)
        self.log.append("killer asked")


def test_a_script_destroying_itself_mid_frame_is_deferred_to_after_the_updates() -> None:
    app = App()
    events: list[str] = []
    attach(app.world, app.world.spawn("/a"), Killer(log=events), Recorder(label="a", log=events))
    attach(app.world, app.world.spawn("/b"), Recorder(label="b", log=events))
    app.step(0.1)
    # Every script updates this frame (Unity's Destroy waits for the end of the update loop),
    # then /a goes and its scripts get on_destroy.
    assert events == ["start a", "start b", "update killer 0", "killer asked", "update a", "update b", "destroy a"]
    assert app.world.entity("/a") is None
    events.clear()
    app.step(0.1)
    assert events == ["update b"]
    app.close()


def test_world_destroy_of_another_entity_mid_frame_is_immediate_and_safe() -> None:
    app = App()
    events: list[str] = []
    attach(app.world, app.world.spawn("/k"), Killer(victim="/v", now=True, log=events))
    victim = app.world.spawn("/v")
    attach(app.world, app.world.spawn("/v/child", parent=victim), Recorder(label="child", log=events))
    attach(app.world, victim, Recorder(label="v", log=events))
    app.step(0.1)
    # Scripts run in entity-creation order (/v before /v/child). /v and its child went inside the
    # killer's update: their on_destroy ran then (children first), and their update was skipped.
    assert events == ["start v", "start child", "update killer 0", "destroy child", "destroy v", "killer asked"]
    assert app.world.entity("/v") is None and app.world.entity("/v/child") is None
    events.clear()
    app.step(0.1)
    assert events == ["update killer 1"]  # /v is gone: nothing to find
    app.close()


def test_destroying_an_entity_twice_in_one_frame_is_harmless() -> None:
    app = App()
    events: list[str] = []
    attach(app.world, app.world.spawn("/k1"), Killer(victim="/v", log=events))
    attach(app.world, app.world.spawn("/k2"), Killer(victim="/v", log=events))
    attach(app.world, app.world.spawn("/v"), Recorder(label="v", log=events))
    app.step(0.1)
    assert events.count("destroy v") == 1 and app.world.entity("/v") is None
    app.close()


class Spawner(Script):
    log: list[str] | None = None

    def update(self, dt: float) -> None:
        if self.frame == 0:
            child = Recorder(label="spawned", log=self.log)
            e = self.spawn(f"{self.path}/Spawned", scripts=[child], parent=self.entity, translation=(1, 2, 3))
            assert self.get(Transform, e) is not None


def test_a_spawned_entitys_scripts_start_next_frame_before_their_first_update() -> None:
    app = App()
    events: list[str] = []
    attach(app.world, app.world.spawn("/s"), Spawner(log=events), Recorder(label="s", log=events))
    app.step(0.1)
    assert events == ["start s", "update s"]
    spawned = app.world.entity("/s/Spawned")
    assert spawned is not None
    events.clear()
    app.step(0.1)
    assert events == ["start spawned", "update s", "update spawned"]
    np.testing.assert_allclose(app.world.component(spawned, Transform).world_matrix[:3, 3], [1, 2, 3])
    app.close()


def test_attaching_to_an_entity_that_has_scripts_and_removing_them() -> None:
    app = App()
    events: list[str] = []
    e = app.world.spawn("/e")
    attach(app.world, e, Recorder(label="first", log=events))
    app.step(0.1)
    attach(app.world, e, Recorder(label="second", log=events))  # the holder exists already
    events.clear()
    app.step(0.1)
    assert events == ["start second", "update first", "update second"]
    from engine.scripts import Scripts

    app.world.remove_component(e, Scripts)
    events.clear()
    app.step(0.1)
    assert events == []
    app.close()


def test_attaching_one_instance_twice_is_refused() -> None:
    world = World()
    script = Recorder()
    attach(world, world.spawn("/a"), script)
    with pytest.raises(ValueError, match="attached already"):
        attach(world, world.spawn("/b"), script)
    world.close()


# -- enabled, failures in other hooks, reload ----------------------------------------------------


def test_enabled_pauses_update_and_a_disabled_script_starts_when_enabled() -> None:
    app = App()
    events: list[str] = []
    running = Recorder(label="r", log=events)
    waiting = Recorder(label="w", log=events)
    waiting.enabled = False
    attach(app.world, app.world.spawn("/r"), running)
    attach(app.world, app.world.spawn("/w"), waiting)
    app.step(0.1)
    assert events == ["start r", "update r"]
    running.enabled = False
    waiting.enabled = True
    events.clear()
    app.step(0.1)
    assert events == ["start w", "update w"]
    app.close()
    assert events[-2:] == ["destroy r", "destroy w"]  # a paused script still gets on_destroy


class RaisesIn(Script):
    hook: str = "on_start"
    log: list[str] | None = None

    def on_start(self) -> None:
        if self.hook == "on_start":
            raise RuntimeError("start failed")

    def update(self, dt: float) -> None:
        assert self.log is not None
        self.log.append("update raiser")

    def on_destroy(self) -> None:
        if self.hook == "on_destroy":
            raise RuntimeError("destroy failed")


def test_a_script_raising_in_on_start_gets_no_update_nor_on_destroy(caplog: pytest.LogCaptureFixture) -> None:
    app = App()
    events: list[str] = []
    bad = RaisesIn(log=events)
    attach(app.world, app.world.spawn("/bad"), bad)
    attach(app.world, app.world.spawn("/good"), Recorder(label="good", log=events))
    with caplog.at_level(logging.ERROR):
        app.run(3)
        app.close()
    assert bad.failed and not bad.enabled
    assert events == ["start good", "update good", "update good", "update good", "destroy good"]
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "/bad" in errors[0] and "on_start" in errors[0]


def test_a_script_raising_in_on_destroy_does_not_stop_the_others(caplog: pytest.LogCaptureFixture) -> None:
    app = App()
    events: list[str] = []
    parent = app.world.spawn("/p")
    attach(app.world, parent, Recorder(label="p", log=events))
    attach(app.world, app.world.spawn("/p/c", parent=parent), RaisesIn(hook="on_destroy", log=events))
    app.step(0.1)
    with caplog.at_level(logging.ERROR):
        app.world.destroy(parent)
    assert "destroy p" in events and app.world.entity("/p") is None
    assert any("on_destroy" in r.getMessage() and "/p/c" in r.getMessage() for r in caplog.records)
    app.close()


def test_on_reload_by_default_starts_the_new_instance() -> None:
    events: list[str] = []
    old, new = Recorder(label="old", log=events), Recorder(label="new", log=events)
    new.on_reload(old)
    assert events == ["start new"]


# -- parameters in code --------------------------------------------------------------------------


def test_mutable_defaults_are_copied_into_each_instance() -> None:
    from engine.scripts.builtins import Rotator

    a, b = Rotator(), Rotator()
    a.axis.x = 5.0
    assert b.axis == glm.vec3(0, 1, 0) and Rotator.axis == glm.vec3(0, 1, 0)
    assert Rotator(speed=3).speed == 3


def test_a_parameter_cannot_hide_what_script_provides() -> None:
    class Bad(Script):
        enabled: bool = True  # would hide Script.enabled

    with pytest.raises(TypeError, match="enabled"):
        Bad()


def test_declared_parameters_follow_the_rules() -> None:
    from typing import ClassVar

    from engine.scripts import parameters

    class Base(Script):
        speed: float = 1.0

    class Child(Base):
        speed = 2.0  # a new default for the inherited parameter
        label: str = "x"
        count: ClassVar[int] = 0
        _hidden: float = 0.0
        later: int  # no default: an instance attribute's type
        constant = 7  # not annotated

    params = parameters(Child)
    assert list(params) == ["speed", "label"]
    assert params["speed"].kind == "float" and params["speed"].default == 2.0
    assert Child().speed == 2.0


# -- input ---------------------------------------------------------------------------------------


class InputProbe(Script):
    seen: list[tuple[bool, bool, float]] | None = None

    def update(self, dt: float) -> None:
        assert self.seen is not None
        self.seen.append((self.input.key("w"), self.input.key_down("w"), self.input.scroll.y))


def test_scripts_read_the_apps_input_and_per_frame_parts_clear_after_the_frame() -> None:
    app = App()
    seen: list[tuple[bool, bool, float]] = []
    attach(app.world, app.world.spawn("/p"), InputProbe(seen=seen))
    app.step(0.1)  # headless: empty
    app.input.press("w")
    app.input.scroll_by(0, 2)
    app.step(0.1)
    app.step(0.1)  # still held; the press and the scroll were last frame's
    app.input.release("w")
    app.step(0.1)
    assert seen == [(False, False, 0.0), (True, True, 2.0), (True, False, 0.0), (False, False, 0.0)]
    app.close()


def test_a_script_outside_any_app_has_an_empty_input() -> None:
    probe = InputProbe()
    assert not probe.input.keys_held and probe.input.mouse_delta == glm.vec2(0)


# -- built-in scripts ----------------------------------------------------------------------------


def _direction(q: glm.quat, v: tuple[float, float, float]) -> glm.vec3:
    return q * glm.vec3(*v)


def test_rotator_turns_speed_degrees_per_second_about_its_axis() -> None:
    from engine.scripts.builtins import Rotator

    app = App()
    e = app.world.spawn("/r")
    attach(app.world, e, Rotator(speed=90.0, axis=glm.vec3(0, 0, 2)))
    app.run(10, dt=0.1)  # one second: a quarter turn about +Z
    q = app.world.component(e, Transform).rotation
    x = _direction(q, (1, 0, 0))
    assert (x.x, x.y, x.z) == pytest.approx((0.0, 1.0, 0.0), abs=1e-5)
    app.close()


def test_fly_camera_moves_looks_and_speeds_up_from_input() -> None:
    from engine.scripts.builtins import FlyCamera

    app = App()
    e = app.world.spawn("/cam", translation=(0, 1, 5))
    cam = FlyCamera(speed=2.0, fast=3.0)
    attach(app.world, e, cam)
    t = app.world.component(e, Transform)
    app.input.press("w")
    app.run(5, dt=0.1)  # 0.5 s forward (-Z) at 2 m/s
    assert tuple(t.translation) == pytest.approx((0.0, 1.0, 4.0), abs=1e-5)
    app.input.press("left_shift")
    app.step(0.1)  # 3x faster
    assert t.translation.z == pytest.approx(3.4, abs=1e-5)
    app.input.release("w")
    app.input.release("left_shift")
    app.input.press("e")
    app.step(0.5)  # up along +Y
    assert t.translation.y == pytest.approx(2.0, abs=1e-5)
    app.input.release("e")
    # Right mouse held, 600 px to the left at 0.15 deg/px: a 90-degree turn to the left.
    app.input.press_button("right")
    app.input.move_mouse(0, 0)
    app.input.next_frame()
    app.input.move_mouse(-600, 0)
    app.step(0.1)
    forward = _direction(t.rotation, (0, 0, -1))
    assert (forward.x, forward.y, forward.z) == pytest.approx((-1.0, 0.0, 0.0), abs=1e-5)
    app.input.release_button("right")
    app.input.scroll_by(0, 2)
    app.step(0.1)
    assert cam.speed == pytest.approx(2.0 * 1.25**2)
    app.close()


def test_orbit_sits_at_distance_from_its_target_and_looks_at_it() -> None:
    from engine.scripts.builtins import Orbit

    app = App()
    app.world.spawn("/target", translation=(1, 0, -2))
    cam = app.world.spawn("/cam")
    attach(app.world, cam, Orbit(target="/target", distance=4.0, yaw=90.0, pitch=0.0, speed=0.0))
    app.step(0.1)
    m = app.world.component(cam, Transform).world_matrix
    np.testing.assert_allclose(m[:3, 3], [5.0, 0.0, -2.0], atol=1e-5)  # yaw 90: on the target's +X side
    np.testing.assert_allclose(m[:3, :3] @ [0, 0, -1], [-1.0, 0.0, 0.0], atol=1e-5)  # looking at it
    app.input.scroll_by(0, 1)
    app.step(0.1)
    np.testing.assert_allclose(app.world.component(cam, Transform).world_matrix[:3, 3], [1 + 4 / 1.1, 0, -2],
                               atol=1e-5)
    app.close()


def test_orbit_under_a_moved_parent_still_lands_in_world_space() -> None:
    from engine.scripts.builtins import Orbit

    app = App()
    rig = app.world.spawn("/rig", translation=(10, 0, 0), rotation=glm.angleAxis(glm.radians(90.0), glm.vec3(0, 1, 0)),
                          scale=(2, 2, 2))
    cam = app.world.spawn("/rig/cam", parent=rig)
    attach(app.world, cam, Orbit(center=glm.vec3(0, 0, 0), distance=3.0, pitch=0.0))
    app.run(2)
    m = app.world.component(cam, Transform).world_matrix
    np.testing.assert_allclose(m[:3, 3], [0, 0, 3], atol=1e-4)
    direction = m[:3, :3] @ [0, 0, -1]
    np.testing.assert_allclose(direction / np.linalg.norm(direction), [0, 0, -1], atol=1e-4)
    app.close()


def test_destroy_outside_a_running_system_happens_at_once() -> None:
    world = World()
    events: list[str] = []
    killer = Killer(log=events)
    attach(world, world.spawn("/k"), killer)
    killer.destroy()
    assert world.entity("/k") is None
    killer.destroy()  # gone already: nothing happens
    world.close()


Vector = glm.vec3  # an alias: the annotation below is evaluated, not just read as text


class Aliased(Script):
    direction: Vector = glm.vec3(1, 0, 0)
    weight: float | None = None


def test_annotations_are_evaluated_in_the_scripts_module() -> None:
    from engine.scripts import parameters

    params = parameters(Aliased)
    assert params["direction"].kind == "vec3" and params["direction"].annotation == "Vector"
    assert params["weight"].kind == "float" and params["weight"].optional


def test_the_app_knows_whether_a_running_script_animates() -> None:
    """What the player's on-demand drawing asks: FlyCamera moves only on input; Rotator animates;
    a script without update() cannot; a failed script no longer runs."""
    from engine.scripts.builtins import FlyCamera, Orbit, Rotator

    class Still(Script):
        def on_start(self) -> None:
            pass

    class Broken(Script):
        def update(self, dt: float) -> None:
            raise RuntimeError("boom")

    app = App(World())
    world = app.world
    camera = world.spawn("/Camera")
    attach(world, camera, FlyCamera(), Still())
    app.step(1 / 60)
    assert not app.scripts.animating()
    app.input.press("w")
    assert app.input.active()
    app.step(1 / 60)
    app.input.release("w")
    app.step(1 / 60)
    assert not app.input.active()  # the release was the last frame's
    broken = world.spawn("/Broken")
    attach(world, broken, Broken())
    app.step(1 / 60)  # raises inside update: logged, stopped
    assert not app.scripts.animating()
    orbit = Orbit()
    attach(world, world.spawn("/Orbiter"), orbit)
    app.step(1 / 60)
    assert not app.scripts.animating()  # an Orbit without a speed waits for input
    orbit.speed = 10.0
    assert app.scripts.animating()
    orbit.speed = 0.0
    attach(world, world.spawn("/Spinner"), Rotator())
    app.step(1 / 60)
    assert app.scripts.animating()
    app.close()
