"""Hot reload of a scene folder's script module with real files and the real observer."""

from __future__ import annotations

import time
from pathlib import Path

from engine.app import App
from engine.hotreload import FileWatcher, HotReload, watch_scripts
from engine.scene.load import load_scene
from engine.scripts import Scripts, attach_scene_scripts
from engine.world import World

SCENE = """#usda 1.0
(
    metersPerUnit = 1
)
def Xform "Thing"
{
    custom string[] engine:scripts = ["counter"]
    custom float engine:counter:step = 2
}
"""

VERSION_1 = '''
from engine import Script

class Counter(Script):
    step: float = 1.0

    def on_start(self) -> None:
        self.total = 0.0

    def update(self, dt: float) -> None:
        self.total += self.step
'''

VERSION_2 = '''
from engine import Script

class Counter(Script):
    step: float = 1.0

    def on_start(self) -> None:
        self.total = 0.0

    def on_reload(self, old) -> None:
        self.total = old.total  # carry the state over

    def update(self, dt: float) -> None:
        self.total += 100 * self.step
'''


def test_edited_script_gets_new_behaviour_and_keeps_state(tmp_path: Path) -> None:
    (tmp_path / "scripts").mkdir()
    module = tmp_path / "scripts" / "counter.py"
    module.write_text(VERSION_1)
    scene = tmp_path / "scene.usda"
    scene.write_text(SCENE)
    world = World("scripts-reload")
    load_scene(scene, world)
    attach_scene_scripts(world, scene, trust=True)
    reload = HotReload(FileWatcher(debounce=0.05))
    app = App(world, reload=reload)
    watch_scripts(reload, world, tmp_path / "scripts")
    reload.start()
    try:
        thing = world.entity("/Thing")
        assert thing is not None
        for _ in range(3):
            app.step(1 / 60)
        old = world.component(thing, Scripts).instances[0]
        assert old.total == 6.0  # 3 frames of step 2

        time.sleep(0.1)
        module.write_text(VERSION_2)
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline and world.component(thing, Scripts).instances[0] is old:
            app.step(1 / 60)
            time.sleep(0.01)
        new = world.component(thing, Scripts).instances[0]
        assert new is not old and old.destroyed
        assert new.step == 2.0  # the same parameters
        total = new.total
        app.step(1 / 60)
        assert new.total == total + 200.0  # the new update
        assert total >= 6.0  # state carried by on_reload (plus the frames before the swap)

        broken = tmp_path / "scripts" / "counter.py"
        broken.write_text("def this is not python\n")
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            app.step(1 / 60)
            time.sleep(0.01)
        assert world.component(thing, Scripts).instances[0] is new and new.enabled  # the old code runs on
    finally:
        reload.stop()
        app.close()
