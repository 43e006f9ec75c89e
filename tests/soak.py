"""A soak test of the player: thousands of frames with random live edits, then an account.

:func:`soak` runs the real Player (a glfw window under Xvfb, or the headless EGL window) on a scene
of its own -- a camera, a sun, a textured floor, a cube a trusted scene script places -- with the
shaders compiled from a copy (``--shaders``), drawing every frame. Every few frames one file is
saved, chosen and made at random from a seed, valid or broken: the scene (the cube moved, or a
syntax error), a shader (the tone curve's file with a new constant, or a syntax error), the
texture (another colour, or junk bytes), the script (another height, or a syntax error). A broken
save must keep the last good state running. At the end every file is saved in its first state
again, the player settles, and the report says:

* entities: the World's count, after the warm-up and at the end (equal);
* GPU objects: the moderngl objects alive (by type), and those dropped without being released
  (``ctx.gc_mode = "context_gc"`` keeps them in ``ctx.objects``), after the warm-up and at the end;
* memory: the resident set size, sampled; its growth from the first fifth to the last fifth;
* the last good state: the frame the player draws at the end, against ``speculum render`` of the
  same files in a fresh process.

tools/soak.py runs it (10,000 frames under Xvfb); tests/test_soak.py runs a short one in CI.
SSAO, SSR and TAA are off in the scene: their per-frame noise (TAA's, the jittered frames it has
averaged so far) would make the last frame differ from a fresh render's without anything being wrong.
"""

from __future__ import annotations

import gc
import random
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]

SCENE = """#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)

def Camera "Camera"
{
    float focalLength = 35
    custom bool engine:ssao:enabled = false
    custom bool engine:ssr:enabled = false
    custom bool engine:taa:enabled = false
    double3 xformOp:translate = (0, 1.5, 5)
    float3 xformOp:rotateXYZ = (-12, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}

def DistantLight "Sun"
{
    float inputs:intensity = 3
    float3 xformOp:rotateXYZ = (-50, 30, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}

def Cube "Cube"
{
    double size = 1
    custom string[] engine:scripts = ["Lift"]
    double3 xformOp:translate = (CUBE_X, 0.5, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}

def Mesh "Floor" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-3, 0, 3), (3, 0, 3), (3, 0, -3), (-3, 0, -3)]
    texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
        interpolation = "vertex"
    )
    rel material:binding = </Looks/Floor>
}

def Scope "Looks"
{
    def Material "Floor"
    {
        token outputs:surface.connect = </Looks/Floor/Surface.outputs:surface>

        def Shader "Surface"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/Floor/Texture.outputs:rgb>
            float inputs:roughness = 0.7
            token outputs:surface
        }

        def Shader "Texture"
        {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @./floor.png@
            float3 outputs:rgb
        }
    }
}
"""

SCRIPT = """from engine import Script


class Lift(Script):
    height: float = HEIGHT

    def update(self, dt: float) -> None:
        t = self.transform
        position = t.translation
        position.y = self.height
        t.translation = position
"""


@dataclass(slots=True)
class Report:
    """What a soak run found (see the module docstring)."""

    frames: int
    edits: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    entities: tuple[int, int] = (0, 0)
    gpu_alive: tuple[dict[str, int], dict[str, int]] = ({}, {})
    gpu_dropped: tuple[int, int] = (0, 0)
    rss_mb: list[float] = field(default_factory=list)
    rss_growth_mb: float = 0.0
    last_frame_error: float = 0.0
    shader_errors_at_end: list[str] = field(default_factory=list)

    def problems(self, memory_bound_mb: float = 64.0, image_tolerance: float = 2e-3) -> list[str]:
        """What is wrong, if anything: a leak, growth, the wrong last frame."""
        out = []
        if self.entities[0] != self.entities[1]:
            out.append(f"entities {self.entities[0]} -> {self.entities[1]}")
        if self.gpu_alive[0] != self.gpu_alive[1]:
            out.append(f"GPU objects alive {self.gpu_alive[0]} -> {self.gpu_alive[1]}")
        if self.gpu_dropped[1] > self.gpu_dropped[0]:
            out.append(f"GPU objects dropped without release {self.gpu_dropped[0]} -> {self.gpu_dropped[1]}")
        if self.rss_growth_mb > memory_bound_mb:
            out.append(f"memory grew {self.rss_growth_mb:.0f} MB (bound {memory_bound_mb:.0f} MB)")
        if self.last_frame_error > image_tolerance:
            out.append(f"the last frame differs from a fresh render by {self.last_frame_error:.4f}")
        if self.shader_errors_at_end:
            out.append(f"shader errors at the end: {self.shader_errors_at_end}")
        return out


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    import resource

    return pages * resource.getpagesize() / (1 << 20)


def _gpu_objects(ctx: Any) -> tuple[dict[str, int], int]:
    """(moderngl objects alive by type, objects dropped without release)."""
    import moderngl

    kinds = (moderngl.Texture, moderngl.TextureCube, moderngl.Buffer, moderngl.Framebuffer, moderngl.VertexArray,
             moderngl.Program, moderngl.ComputeShader, moderngl.Sampler, moderngl.Renderbuffer, moderngl.Query)
    gc.collect()
    alive: dict[str, int] = {}
    for obj in gc.get_objects():
        if not isinstance(obj, kinds) or getattr(obj, "ctx", None) is not ctx:
            continue
        if not isinstance(obj.mglo, moderngl.InvalidObject):
            alive[type(obj).__name__] = alive.get(type(obj).__name__, 0) + 1
    # With gc_mode "context_gc", moderngl keeps what a dropped wrapper held; a released object's is
    # an InvalidObject, so only the others were dropped without release (leaked).
    return alive, sum(1 for mglo in ctx.objects if not isinstance(mglo, moderngl.InvalidObject))


class _Files:
    """The soak scene's files, their first texts, and the edits (valid or broken) made to them."""

    def __init__(self, folder: Path, shaders: Path) -> None:
        from PIL import Image

        self.folder = folder
        self.scene = folder / "scene.usda"
        self.script = folder / "scripts" / "lift.py"
        self.texture = folder / "floor.png"
        self.shader = shaders / "post" / "tonemap.comp"
        self.script.parent.mkdir(parents=True, exist_ok=True)
        self.first = {
            self.scene: SCENE.replace("CUBE_X", "0").encode(),
            self.script: SCRIPT.replace("HEIGHT", "0.5").encode(),
            self.shader: self.shader.read_bytes(),
        }
        Image.new("RGB", (8, 8), (120, 160, 90)).save(self.texture)
        self.first[self.texture] = self.texture.read_bytes()
        for path, data in self.first.items():
            path.write_bytes(data)

    def edit(self, rng: random.Random, broken: bool) -> str:
        from PIL import Image

        which = rng.choice(("scene", "shader", "texture", "script"))
        if which == "scene":
            text = "def Xform \"Oops\" (\n{" if broken else SCENE.replace("CUBE_X", f"{rng.uniform(-1, 1):.3f}")
            self.scene.write_text(text if not broken else SCENE[:200] + text)
        elif which == "shader":
            source = self.first[self.shader].decode()
            nonce = f"const float SOAK_{rng.randrange(10**9)} = {rng.random():.6f};\n"
            edited = source.replace("void main()", nonce + ("void main() {{ junk" if broken else "void main()"), 1)
            self.shader.write_text(edited)
        elif which == "texture":
            if broken:
                self.texture.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(rng.randrange(256) for _ in range(40)))
            else:
                Image.new("RGB", (8, 8), tuple(rng.randrange(256) for _ in range(3))).save(self.texture)
        else:
            body = SCRIPT.replace("HEIGHT", f"{rng.uniform(0.3, 1.2):.3f}")
            self.script.write_text(body.replace("def update", "def update(:") if broken else body)
        return f"{which}{' broken' if broken else ''}"

    def restore(self) -> None:
        for path, data in self.first.items():
            path.write_bytes(data)


def soak(frames: int, seed: int, folder: Path, window: str = "headless", size: tuple[int, int] = (48, 32),
         edit_every: int = 20) -> Report:
    """Run the player `frames` frames on a soak scene under `folder` (see the module docstring)."""
    from engine.input import Input
    from engine.player import HeadlessWindow, Player, PlayOptions

    shaders = folder / "shaders"
    shutil.copytree(REPO / "shaders", shaders)
    files = _Files(folder, shaders)
    rng = random.Random(seed)
    options = PlayOptions(scene=files.scene, size=size, trust=True, shaders=shaders, continuous=True, vsync=False)
    player = Player(options, window=HeadlessWindow(size, Input()) if window == "headless" else None)
    report = Report(frames)
    started = time.perf_counter()
    try:
        player.ctx.gc_mode = "context_gc"
        warm = min(50, frames // 5)
        for _ in range(warm):
            player.turn()
        report.entities = (len(player.app.world), 0)
        alive, dropped = _gpu_objects(player.ctx)
        report.gpu_alive, report.gpu_dropped = (alive, {}), (dropped, 0)
        for frame in range(frames):
            if frame % edit_every == edit_every - 1:
                what = files.edit(rng, broken=rng.random() < 0.35)
                report.edits[what] = report.edits.get(what, 0) + 1
            player.turn()
            if frame % 100 == 0:
                report.rss_mb.append(round(_rss_mb(), 1))
        files.restore()
        _settle(player, files)
        report.entities = (report.entities[0], len(player.app.world))
        alive, dropped = _gpu_objects(player.ctx)
        report.gpu_alive, report.gpu_dropped = (report.gpu_alive[0], alive), (report.gpu_dropped[0], dropped)
        report.shader_errors_at_end = player.renderer.shaders.errors()
        drawn = player.renderer.read_hdr()
        report.seconds = time.perf_counter() - started
    finally:
        player.close()
    fifth = max(1, len(report.rss_mb) // 5)
    report.rss_growth_mb = float(np.median(report.rss_mb[-fifth:]) - np.median(report.rss_mb[:fifth]))
    report.last_frame_error = _against_a_fresh_render(files, shaders, size, drawn)
    return report


def _settle(player: Any, files: _Files, seconds: float = 20.0) -> None:
    """Turn the loop until the restored files are all reloaded and nothing changed for a while."""
    from engine.components import Transform

    deadline = time.monotonic() + seconds
    quiet = 0
    cube = player.app.world.entity("/Cube")
    while time.monotonic() < deadline and quiet < 10:
        player.turn()
        changed = bool(player.app.reloaded)
        at_rest = cube is not None and abs(player.app.world.component(cube, Transform).translation.x) < 1e-6
        quiet = quiet + 1 if not changed and at_rest and not player.renderer.shaders.errors() else 0
        time.sleep(0.01)


def _against_a_fresh_render(files: _Files, shaders: Path, size: tuple[int, int], drawn: np.ndarray) -> float:
    out = files.folder / "fresh.npy"
    command = [sys.executable, "-m", "engine.cli", "render", str(files.scene), "--trust", "--shaders", str(shaders),
               "--size", f"{size[0]}x{size[1]}", "--frames", "3", "-o", str(out)]
    subprocess.run(command, check=True, capture_output=True, cwd=str(REPO))
    return float(np.abs(np.load(out) - drawn).max())
