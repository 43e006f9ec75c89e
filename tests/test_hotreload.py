"""FileWatcher and HotReload with real files and the real watchdog observer."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from engine.hotreload import FileWatcher, HotReload


def wait_for(watcher: FileWatcher, timeout: float = 3.0) -> set[Path]:
    """Poll until something comes out (or `timeout` seconds pass); then collect what follows it."""
    deadline = time.monotonic() + timeout
    got: set[Path] = set()
    while time.monotonic() < deadline:
        got |= watcher.poll()
        if got and not watcher.pending():
            time.sleep(watcher.debounce * 3)
            got |= watcher.poll()
            if not watcher.pending():
                return got
        time.sleep(0.01)
    return got


@pytest.fixture
def watcher() -> Iterator[FileWatcher]:
    w = FileWatcher(debounce=0.05)
    w.start()
    yield w
    w.stop()


def test_a_write_is_reported_once(tmp_path: Path, watcher: FileWatcher) -> None:
    scene = tmp_path / "scene.usda"
    scene.write_text("#usda 1.0\n")
    watcher.watch_file(scene)
    time.sleep(0.1)
    scene.write_text("#usda 1.0\n# edited\n")
    assert wait_for(watcher) == {scene.resolve()}
    time.sleep(0.2)
    assert watcher.poll() == set()  # nothing more without another write


def test_unwatched_files_beside_it_are_ignored(tmp_path: Path, watcher: FileWatcher) -> None:
    scene = tmp_path / "scene.usda"
    scene.write_text("a")
    watcher.watch_file(scene)
    time.sleep(0.1)
    (tmp_path / "other.usda").write_text("b")
    (tmp_path / "notes.txt").write_text("c")
    time.sleep(0.4)
    assert watcher.poll() == set()


def test_a_burst_of_saves_is_one_change(tmp_path: Path, watcher: FileWatcher) -> None:
    scene = tmp_path / "scene.usda"
    scene.write_text("0")
    watcher.watch_file(scene)
    time.sleep(0.1)
    batches = []
    start = time.monotonic()
    for i in range(20):  # 20 saves in about 200 ms
        scene.write_text(str(i))
        time.sleep(0.01)
        if got := watcher.poll():
            batches.append(got)
    assert time.monotonic() - start < 0.6
    deadline = time.monotonic() + 2
    while time.monotonic() < deadline and (watcher.pending() or not batches):
        if got := watcher.poll():
            batches.append(got)
        time.sleep(0.01)
    assert 1 <= len(batches) <= 2, batches


def test_editor_save_by_rename_is_seen(tmp_path: Path, watcher: FileWatcher) -> None:
    shader = tmp_path / "lit.glsl"
    shader.write_text("void main() {}\n")
    watcher.watch_file(shader)
    time.sleep(0.1)
    temp = tmp_path / ".lit.glsl.swp"
    temp.write_text("void main() { /* new */ }\n")
    os.replace(temp, shader)
    assert shader.resolve() in wait_for(watcher)


def test_tree_watch_filters_by_suffix(tmp_path: Path, watcher: FileWatcher) -> None:
    (tmp_path / "common").mkdir()
    watcher.watch_tree(tmp_path, suffixes=(".glsl", ".comp"))
    time.sleep(0.1)
    (tmp_path / "common" / "brdf.glsl").write_text("// x\n")
    (tmp_path / "common" / "README.md").write_text("x\n")
    assert wait_for(watcher) == {(tmp_path / "common" / "brdf.glsl").resolve()}


def test_set_files_drops_what_a_scene_no_longer_uses(tmp_path: Path, watcher: FileWatcher) -> None:
    a, b = tmp_path / "a.usda", tmp_path / "b.usda"
    a.write_text("a")
    b.write_text("b")
    watcher.watch_file(a)
    watcher.watch_file(b)
    watcher.set_files([b])
    assert watcher.watched_files() == {b.resolve()}
    time.sleep(0.1)
    a.write_text("a2")
    b.write_text("b2")
    assert wait_for(watcher) == {b.resolve()}


def test_hot_reload_routes_changes_and_survives_a_failing_handler(tmp_path: Path) -> None:
    shader, scene = tmp_path / "x.glsl", tmp_path / "x.usda"
    shader.write_text("1")
    scene.write_text("1")
    reload = HotReload(FileWatcher(debounce=0.05))
    reload.watcher.watch_file(shader)
    reload.watcher.watch_file(scene)
    seen: dict[str, set[Path]] = {}

    def broken(paths: set[Path]) -> None:
        raise RuntimeError("handler bug")

    reload.on("broken", lambda p: True, broken)
    reload.on("shaders", lambda p: p.suffix == ".glsl", lambda paths: seen.setdefault("shaders", set()).update(paths))
    reload.on("scenes", lambda p: p.suffix == ".usda", lambda paths: seen.setdefault("scenes", set()).update(paths))
    reload.start()
    try:
        time.sleep(0.1)
        shader.write_text("2")
        scene.write_text("2")
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline and len(seen) < 2:
            reload.drain()
            time.sleep(0.01)
    finally:
        reload.stop()
    assert seen == {"shaders": {shader.resolve()}, "scenes": {scene.resolve()}}


def test_a_whole_save_is_handed_out_without_waiting_the_interval(tmp_path: Path) -> None:
    scene = tmp_path / "scene.usda"
    scene.write_text("0")
    watcher = FileWatcher(debounce=2.0)  # an interval far longer than the wait below
    watcher.watch_file(scene)
    with watcher:
        time.sleep(0.1)
        start = time.monotonic()
        scene.write_text("1")  # open, write, close: inotify reports the close
        got: set[Path] = set()
        while not got and time.monotonic() - start < 1.0:
            got = watcher.poll()
            time.sleep(0.005)
        assert got == {scene.resolve()}
        assert not watcher.pending()  # nothing left for the trailing edge


def test_an_unfinished_write_waits_for_the_quiet_interval(tmp_path: Path) -> None:
    scene = tmp_path / "scene.usda"
    scene.write_text("0")
    watcher = FileWatcher(debounce=0.3)
    watcher.watch_file(scene)
    with watcher:
        time.sleep(0.1)
        with scene.open("a") as f:  # still open: the save is not known to be whole
            f.write("1")
            f.flush()
            os.fsync(f.fileno())
            deadline = time.monotonic() + 3.0
            while not watcher.pending() and time.monotonic() < deadline:
                time.sleep(0.005)
            seen = time.monotonic()
            assert watcher.pending() and watcher.poll() == set()  # the event came; not handed out
            got: set[Path] = set()
            while not got and time.monotonic() < deadline:
                got = watcher.poll()
                time.sleep(0.005)
            assert got == {scene.resolve()}  # quiet for the interval: handed out
            assert time.monotonic() - seen >= 0.25
        closed = time.monotonic()
        got = set()
        while not got and time.monotonic() < closed + 2.0:
            got = watcher.poll()
            time.sleep(0.005)
        assert got == {scene.resolve()}  # the close ends a new save: its leading edge,
        assert time.monotonic() - closed < 0.2  # not after a quiet interval (0.3 s)


def test_leading_and_trailing_edges_of_a_burst(tmp_path: Path) -> None:
    """The debounce rules on their own, with the clock given: a whole save goes out at once, the
    rest of its burst once, after the burst has been quiet for the interval."""
    path = tmp_path / "a.usda"
    watcher = FileWatcher(debounce=0.05)
    watcher.watch_file(path)
    p = path.resolve()
    watcher._record(str(path), now=10.0)  # modified: not whole yet
    assert watcher.poll(now=10.01) == set()
    watcher._record(str(path), whole=True, now=10.02)  # closed after writing
    assert watcher.poll(now=10.02) == {p}
    assert watcher.poll(now=10.03) == set()
    for i in range(10):  # more saves within the interval of each other
        watcher._record(str(path), now=10.03 + 0.01 * i)
        watcher._record(str(path), whole=True, now=10.035 + 0.01 * i)
        assert watcher.poll(now=10.035 + 0.01 * i) == set()  # this burst already went out once
    assert watcher.poll(now=10.125 + 0.049) == set()
    assert watcher.poll(now=10.125 + 0.05) == {p}  # the trailing edge, with the final content
    assert watcher.poll(now=11.0) == set() and not watcher.pending()
    watcher._record(str(path), whole=True, now=12.0)  # a later save: a new burst, at once
    assert watcher.poll(now=12.0) == {p}
    assert watcher.poll(now=13.0) == set()  # nothing after it: no trailing hand-out


def test_due_says_when_a_change_will_be_ready_and_events_call_on_event(tmp_path: Path) -> None:
    path = tmp_path / "a.usda"
    path.write_text("0")
    watcher = FileWatcher(debounce=0.05)
    watcher.watch_file(path)
    assert watcher.due(now=1.0) is None
    watcher._record(str(path), now=1.0)  # not whole: waits out the interval
    assert watcher.due(now=1.02) == pytest.approx(0.03)
    assert watcher.due(now=1.06) == 0.0 and watcher.poll(now=1.06) == {path.resolve()}
    watcher._record(str(path), whole=True, now=2.0)
    assert watcher.due(now=2.0) == 0.0  # a whole save: now
    assert watcher.poll(now=2.0) == {path.resolve()} and watcher.due(now=2.01) is None

    calls: list[float] = []
    watcher.on_event = lambda: calls.append(time.monotonic())
    with watcher:
        time.sleep(0.1)
        path.write_text("1")
        deadline = time.monotonic() + 2
        while not calls and time.monotonic() < deadline:
            time.sleep(0.005)
        (tmp_path / "unwatched.txt").write_text("x")
        time.sleep(0.2)
    assert calls  # from the observer's thread
    assert watcher.poll() == {path.resolve()}
    assert len(calls) <= 3  # the write's events (modified, closed); not the unwatched file's


def test_metadata_after_a_save_is_part_of_it_and_a_touch_alone_reloads(tmp_path: Path) -> None:
    path = tmp_path / "a.usda"
    p = path.resolve()
    watcher = FileWatcher(debounce=0.05)
    watcher.watch_file(path)
    watcher._record(str(path), now=1.0)
    watcher._record(str(path), whole=True, now=1.001)
    assert watcher.poll(now=1.001) == {p}
    watcher._record(str(path), attrib=True, now=1.002)  # the editor sets the file's permissions
    assert watcher.due(now=1.01) is None and watcher.poll(now=1.2) == set()  # one save, one change
    watcher._record(str(path), attrib=True, now=2.0)  # `touch a.usda`, later: a change of its own
    assert watcher.poll(now=2.06) == {p}
    watcher._record(str(path), now=3.0)
    watcher._record(str(path), whole=True, now=3.001)
    watcher._record(str(path), attrib=True, now=3.002)  # before the poll: the save is still whole
    assert watcher.poll(now=3.002) == {p} and watcher.poll(now=3.2) == set()


def test_touching_a_watched_file_hands_it_out(tmp_path: Path, watcher: FileWatcher) -> None:
    scene = tmp_path / "scene.usda"
    scene.write_text("0")
    watcher.watch_file(scene)
    time.sleep(0.1)
    os.utime(scene)  # metadata only (IN_ATTRIB)
    assert wait_for(watcher) == {scene.resolve()}


def test_a_save_then_its_permissions_is_one_change(tmp_path: Path, watcher: FileWatcher) -> None:
    scene = tmp_path / "scene.usda"
    scene.write_text("0")
    watcher.watch_file(scene)
    time.sleep(0.1)
    scene.write_text("1")
    os.chmod(scene, 0o644)  # as an editor does after writing the file
    batches = []
    deadline = time.monotonic() + 0.5
    while time.monotonic() < deadline:
        if got := watcher.poll():
            batches.append(got)
        time.sleep(0.005)
    assert batches == [{scene.resolve()}]
