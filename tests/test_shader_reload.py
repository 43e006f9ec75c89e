"""Shader hot reload with real files and the real observer: edit, broken edit, fix."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from pathlib import Path

import moderngl
import numpy as np
from render_helpers import add_sun, camera_world

from engine import geometry
from engine.app import App
from engine.components import Material, MeshRenderer
from engine.hotreload import FileWatcher, HotReload, watch_shaders
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.resources import shaders_dir
from engine.systems.render import RenderSystem
from engine.world import World

MARKER = "imageStore(u_hdr, pixel"


def scene() -> World:
    world = camera_world(eye=(0, 3, 6), target=(0, 0, 0))
    world.meshes["plane"] = geometry.plane(20.0)
    world.materials["grey"] = Material(diffuse_color=(0.5, 0.5, 0.5), roughness=0.8)
    world.spawn("/Floor", MeshRenderer("plane", "grey"))
    add_sun(world, (0.3, 1.0, 0.2))
    return world


def frames_until(app: App, renderer: Renderer, condition: Callable[[np.ndarray], bool], timeout: float) -> float:
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        app.step(1 / 60)
        if condition(renderer.read_hdr()):
            return time.monotonic() - start
        time.sleep(0.01)
    raise AssertionError(f"no frame met the condition within {timeout} s")


def test_edit_broken_edit_and_fix(tmp_path: Path, gl_ctx: moderngl.Context) -> None:
    root = tmp_path / "shaders"
    shutil.copytree(shaders_dir(), root, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    library = ShaderLibrary(gl_ctx, root=root)
    renderer = Renderer(gl_ctx, size=(32, 24), shaders=library)
    reload = HotReload(FileWatcher(debounce=0.05))
    app = App(scene(), render=RenderSystem(renderer), reload=reload)
    watch_shaders(reload, library)
    reload.start()
    lighting = root / "lighting" / "lighting.comp"
    original = lighting.read_text()
    assert MARKER in original
    try:
        app.step(1 / 60)
        baseline = renderer.read_hdr()
        assert not np.allclose(baseline, 7.0)
        time.sleep(0.1)

        # An edit: every pixel becomes 7. It is used within a second.
        lighting.write_text(original.replace(MARKER, "color = vec3(7.0);\n    " + MARKER, 1))
        latency = frames_until(app, renderer, lambda hdr: np.allclose(hdr, 7.0), timeout=1.0)
        assert latency < 1.0

        # A broken edit in an included file: the previous program keeps rendering; the error names
        # the real file and line.
        brdf = root / "common" / "brdf.glsl"
        good_brdf = brdf.read_text()
        lines = good_brdf.splitlines()
        lines.insert(10, "this is not glsl;")
        brdf.write_text("\n".join(lines) + "\n")
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and not library.errors():
            app.step(1 / 60)
            time.sleep(0.01)
        errors = library.errors()
        assert errors, "the broken edit was not reported"
        assert "brdf.glsl:11" in errors[0], errors[0]
        app.step(1 / 60)
        assert np.allclose(renderer.read_hdr(), 7.0)  # the last good program still runs

        # The fix: recovered, errors gone; and the original lighting comes back. (The IBL's DFG
        # program includes brdf.glsl too: its error goes once the fixed brdf.glsl is handed out,
        # which can be a frame after lighting.comp, a later save of the same burst.)
        brdf.write_text(good_brdf)
        lighting.write_text(original)
        frames_until(app, renderer, lambda hdr: np.allclose(hdr, baseline, atol=1e-3) and not library.errors(),
                     timeout=2.0)
        assert library.errors() == []
    finally:
        reload.stop()
        app.close()
        renderer.release()
