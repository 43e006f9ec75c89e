"""A mutation fuzzer for the command line: scenes broken the ways real files break, run through
``speculum check`` and ``speculum render`` in a worker process, every outcome classified.

Seeds are scenes of the project's own (a rich scene written here: camera, lights, a dome, a
textured material, meshes, implicit surfaces, engine data; scenes/demo.usda) and the usd-wg test
assets (../shared/usd-wg/test_assets, copied with their folder). A case is one seed and one
mutation, chosen by a seeded random generator:

truncate, flip (bytes: invalid UTF-8, broken crate files), retype (an attribute declared with
another type, or a string value where a number goes), number (NaN, Inf, huge, negative, zero),
engine (an ``engine:`` setting out of range or of the wrong type), light (colour temperature,
intensity, exposure), cycle (a layer that sublayers or references itself), asset (an asset path
to a missing file, a folder, a named pipe, a device, a file of junk), explode (layers that each
reference the next twice), argv (command-line misuse).

A case fails when a command exits with a status other than 0, 1 or 2, prints a traceback, takes
longer than the timeout (a hang), kills the worker (a crash: a segfault, memory exhaustion), writes
an image holding NaN, Inf or negative radiance, or lets raw Python warnings or control characters
reach the terminal. Commands run in one long-lived worker (``python tests/fuzzing.py --worker``)
that is restarted after a crash or a hang, so a case costs a fraction of a second, not a process
start. tools/fuzz.py runs campaigns; tests/test_fuzz.py a short one in CI, and replays
tests/fuzz_corpus/ -- every input that ever failed -- as regression tests.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import random
import re
import select
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
USD_WG = REPO.parent / "shared" / "usd-wg"
CORPUS = REPO / "tests" / "fuzz_corpus"
#: Seconds one command may take before it counts as a hang.
TIMEOUT = 60.0
#: Address-space limit of the worker, bytes: past it an allocation fails (memory exhaustion).
MEMORY_LIMIT = 8 << 30

RICH_SCENE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "World"
{
    def Camera "Camera"
    {
        float focalLength = 35
        float horizontalAperture = 36
        float verticalAperture = 24
        float2 clippingRange = (0.1, 100)
        float exposure = 0
        float fStop = 5.6
        custom float engine:ssao:radius = 0.5
        custom float engine:ssr:stride = 4
        custom bool engine:shadows:enabled = true
        custom float engine:tonemap:exposure = 0
        double3 xformOp:translate = (0, 1.5, 6)
        float3 xformOp:rotateXYZ = (-10, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }

    def DistantLight "Sun"
    {
        float inputs:intensity = 3
        float inputs:exposure = 0
        color3f inputs:color = (1, 0.95, 0.9)
        bool inputs:enableColorTemperature = true
        float inputs:colorTemperature = 5500
        float inputs:angle = 0.53
        float3 xformOp:rotateXYZ = (-45, 30, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }

    def DomeLight "Sky"
    {
        float inputs:intensity = 0.5
        color3f inputs:color = (0.6, 0.7, 1)
        asset inputs:texture:file = @./sky.png@
    }

    def Sphere "Ball" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        double radius = 0.75
        rel material:binding = </World/Looks/Red>
        double3 xformOp:translate = (-1, 0.75, 0)
        float3 xformOp:scale = (1, 1, 1)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    }

    def Cube "Box"
    {
        double size = 1
        color3f[] primvars:displayColor = [(0.2, 0.6, 0.9)]
        double3 xformOp:translate = (1.2, 0.5, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Cylinder "Pole"
    {
        double radius = 0.1
        double height = 2
        uniform token axis = "Y"
        double3 xformOp:translate = (0, 1, -1.5)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Mesh "Floor" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)]
        normal3f[] normals = [(0, 1, 0), (0, 1, 0), (0, 1, 0), (0, 1, 0)] (
            interpolation = "vertex"
        )
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "vertex"
        )
        rel material:binding = </World/Looks/Tiles>
    }

    def Scope "Looks"
    {
        def Material "Red"
        {
            token outputs:surface.connect = </World/Looks/Red/Surface.outputs:surface>

            def Shader "Surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.8, 0.1, 0.1)
                float inputs:roughness = 0.3
                float inputs:metallic = 0
                color3f inputs:emissiveColor = (0, 0, 0)
                float inputs:opacity = 1
                token outputs:surface
            }
        }

        def Material "Tiles"
        {
            token outputs:surface.connect = </World/Looks/Tiles/Surface.outputs:surface>

            def Shader "Surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor.connect = </World/Looks/Tiles/Texture.outputs:rgb>
                float inputs:roughness = 0.6
                token outputs:surface
            }

            def Shader "Texture"
            {
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./tiles.png@
                token inputs:sourceColorSpace = "sRGB"
                token inputs:wrapS = "repeat"
                token inputs:wrapT = "repeat"
                float4 inputs:scale = (1, 1, 1, 1)
                float4 inputs:bias = (0, 0, 0, 0)
                float2 inputs:st.connect = </World/Looks/Tiles/Reader.outputs:result>
                float3 outputs:rgb
            }

            def Shader "Reader"
            {
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname = "st"
                float2 outputs:result
            }
        }
    }
}
"""

_NUMBER = re.compile(r"(?<![\w.@#])-?\d+(?:\.\d+)?(?:e-?\d+)?(?![\w@])")
_DECLARATION = re.compile(
    r"^(?P<indent>\s*)(?P<uniform>uniform |custom )?(?P<type>[a-z][A-Za-z0-9]*(?:\[\])?) (?P<name>[\w:]+)(?P<rest>.*)$",
    re.M,
)
_ASSET = re.compile(r"@[^@\n]*@")
_TYPES = ("string", "token", "int", "float", "double3", "float3", "bool", "asset", "float[]", "color3f[]")
_BAD_NUMBERS = ("nan", "inf", "-inf", "1e308", "-1e308", "1e38", "-1", "0", "-0.0", "1e-308", "2147483648")
_BAD_VALUES = ('"oops"', "nan", "-inf", "1e30", "-5", "0", "(nan, 0, 1)", "[1, 2]", "true", "@./nowhere.png@")
_ENGINE_FIELDS = (
    ("ssao", "samples", "int"), ("ssao", "radius", "float"), ("ssao", "bias", "float"), ("ssao", "mode", "string"),
    ("ssr", "stride", "float"), ("ssr", "max_steps", "int"), ("ssr", "temporal_alpha", "float"),
    ("shadows", "depth_bias", "float"), ("shadows", "cascades", "int"), ("shadows", "resolution", "int"),
    ("lighting", "ambient", "float"), ("lighting", "view", "string"), ("lighting", "ambient_color", "color3f"),
    ("tonemap", "exposure", "float"), ("tonemap", "curve", "string"), ("ibl", "specular_size", "int"),
    ("ibl", "specular_levels", "int"), ("sky", "blur", "float"), ("materials", "roughness_scale", "float"),
    ("ssr", "enabled", "int"), ("nope", "field", "float"), ("ssao", "nothing", "float"),
)
_ARGS = (
    ["--size", "0x10"], ["--size", "99999x2"], ["--size", "16384x16384"], ["--size", "axb"], ["--frames", "-3"],
    ["--frames", "1000000000"], ["--view", "bogus"], ["--set", "ssao.samples=0"], ["--set", "nope"],
    ["--set", "tonemap.exposure=nan"], ["--set", "lighting.ambient=1e400"], ["--camera", "/Nowhere"],
    ["--camera", "/World/Sun"], ["-o", "/proc/nowhere/x.png"], ["-o", "{dir}"], ["-o", "{dir}/x.txt"],
    ["-o", "{scene}/x.png"], ["--shaders", "{dir}"], ["--shaders", "/nonexistent"], ["--bogus-flag"],
)


@dataclass(slots=True)
class Case:
    """One fuzz input: its files under `folder`, the commands to run (``{dir}`` and ``{scene}``
    are replaced by the folder and the root file), what was done, and named pipes to make."""

    folder: str
    scene: str
    mutation: str
    commands: list[list[str]]
    fifos: list[str] = field(default_factory=list)
    #: The exit status each command must end with (corpus cases), or None: any of 0, 1, 2.
    expect: list[int] | None = None

    @property
    def kind(self) -> str:
        """The mutation's name (``number``, ``asset``...), or the whole description."""
        _, _, rest = self.mutation.partition(": ")
        return (rest or self.mutation).split(" ", 1)[0].rstrip(":")

    def argv(self, command: list[str]) -> list[str]:
        return [a.replace("{dir}", self.folder).replace("{scene}", self.scene) for a in command]


@dataclass(slots=True)
class Outcome:
    """What one command did: its exit status (None: the worker died or hung), the failure found
    (empty: none), and the end of what it printed."""

    argv: list[str]
    status: int | None
    failure: str = ""
    output: str = ""


# -- seeds and mutations ----------------------------------------------------------------------------


def write_assets(folder: Path) -> None:
    """The small images the rich scene names (a sky and a tile texture)."""
    from PIL import Image

    yy, xx = np.mgrid[0:16, 0:32]
    sky = np.stack([xx * 8, yy * 12, np.full_like(xx, 200)], axis=-1).astype(np.uint8)
    Image.fromarray(sky, "RGB").save(folder / "sky.png")
    tiles = (((yy[:16, :16] // 4 + xx[:16, :16] // 4) % 2) * 180 + 40).astype(np.uint8)
    Image.fromarray(np.stack([tiles] * 3, axis=-1), "RGB").save(folder / "tiles.png")


def seeds() -> list[tuple[str, Path | None]]:
    """(name, root file) of every seed; None: the rich scene written into the case's folder."""
    out: list[tuple[str, Path | None]] = [("rich", None), ("demo", REPO / "scenes" / "demo.usda")]
    assets = USD_WG / "test_assets"
    if assets.is_dir():
        for path in sorted(assets.rglob("*.usda")):
            if path.stat().st_size < 200_000:
                out.append((str(path.relative_to(USD_WG)), path))
    return out


def make_case(rng: random.Random, root: Path, index: int) -> Case:
    """Case `index` of a campaign under `root`: a seed copied into its own folder, then mutated."""
    # The rich scene has what most mutations aim at (a camera, lights, materials): two cases in five.
    name, seed = ("rich", None) if rng.random() < 0.4 else rng.choice(seeds())
    folder = root / f"case{index:05d}"
    if seed is None:
        folder.mkdir(parents=True)
        write_assets(folder)
        scene = folder / "scene.usda"
        scene.write_text(RICH_SCENE)
    else:
        shutil.copytree(seed.parent, folder, symlinks=True, ignore=shutil.ignore_patterns("*.usdz", "*.exr"))
        scene = folder / seed.name
    mutation = rng.choice(MUTATIONS)
    fifos: list[str] = []
    description = mutation(rng, scene, folder, fifos)
    out = str(folder / "out.npy")
    commands = [["check", "{scene}"], ["render", "{scene}", "--size", "32x24", "--frames", "2", "-o", out]]
    if mutation is _argv:
        commands = [["render", "{scene}", "-o", out, *json.loads(description.split(" ", 1)[1])]]
    return Case(str(folder), str(scene), f"{name}: {description}", commands, fifos)


def _text(scene: Path) -> str | None:
    try:
        return scene.read_text(encoding="utf-8")
    except (UnicodeDecodeError, OSError):
        return None


def _truncate(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    data = scene.read_bytes()
    cut = rng.randrange(0, max(1, len(data)))
    scene.write_bytes(data[:cut])
    return f"truncate at byte {cut} of {len(data)}"


def _flip(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    data = bytearray(scene.read_bytes())
    places = sorted(rng.randrange(len(data)) for _ in range(rng.randint(1, 4))) if data else []
    for at in places:
        data[at] = rng.choice((0xFF, 0xE9, 0x00, 0x1B, rng.randrange(256)))
    scene.write_bytes(bytes(data))
    return f"flip bytes {places}"


def _retype(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    text = _text(scene)
    matches = list(_DECLARATION.finditer(text or ""))
    if text is None or not matches:
        return _flip(rng, scene, folder, fifos)
    m = rng.choice(matches)
    new_type = rng.choice(_TYPES)
    rest = m["rest"]
    if rng.random() < 0.5 and "=" in rest:
        rest = rest.split("=", 1)[0] + "= " + rng.choice(_BAD_VALUES)
    line = f"{m['indent']}{m['uniform'] or ''}{new_type} {m['name']}{rest}"
    scene.write_text(text[: m.start()] + line + text[m.end() :])
    return f"retype {m['name']}: {line.strip()[:80]}"


def _number(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    text = _text(scene)
    matches = list(_NUMBER.finditer(text or ""))
    if text is None or not matches:
        return _flip(rng, scene, folder, fifos)
    chosen = rng.sample(matches, min(len(matches), rng.randint(1, 3)))
    changes = []
    for m in sorted(chosen, key=lambda m: -m.start()):
        bad = rng.choice(_BAD_NUMBERS)
        line = text.count("\n", 0, m.start()) + 1
        changes.append(f"line {line}: {m[0]} -> {bad}")
        text = text[: m.start()] + bad + text[m.end() :]
    scene.write_text(text)
    return "number " + "; ".join(changes)


def _prim_to_edit(text: str, kind: str) -> re.Match[str] | None:
    found = list(re.finditer(rf'def {kind} "\w+"[^{{]*\{{\n', text))
    return found[0] if found else None


def _engine(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    text = _text(scene)
    where = _prim_to_edit(text or "", "Camera")
    if text is None or where is None:
        return _number(rng, scene, folder, fifos)
    key, name, kind = rng.choice(_ENGINE_FIELDS)
    value = rng.choice(_BAD_VALUES)
    line = f"        custom {kind} engine:{key}:{name} = {value}\n"
    scene.write_text(text[: where.end()] + line + text[where.end() :])
    return f"engine {line.strip()}"


def _light(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    text = _text(scene)
    where = _prim_to_edit(text or "", rng.choice(("DistantLight", "DomeLight")))
    if text is None or where is None:
        return _number(rng, scene, folder, fifos)
    lines = rng.choice((
        "        bool inputs:enableColorTemperature = true\n        float inputs:colorTemperature = nan\n",
        "        float inputs:intensity = nan\n",
        "        float inputs:intensity = -5\n",
        "        float inputs:exposure = 1000\n",
        "        color3f inputs:color = (inf, 1, 1)\n",
        "        float inputs:angle = -inf\n",
        '        string inputs:intensity = "bright"\n',
    ))
    scene.write_text(text[: where.end()] + lines + text[where.end() :])
    return "light " + " / ".join(x.strip() for x in lines.splitlines())


def _cycle(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    text = _text(scene)
    if text is None or not text.startswith("#usda"):
        return _flip(rng, scene, folder, fifos)
    if rng.random() < 0.5:
        header = f'#usda 1.0\n(\n    subLayers = [@./{scene.name}@]\n'
        scene.write_text(text.replace("#usda 1.0\n(\n", header, 1) if "#usda 1.0\n(\n" in text else text)
        return "cycle: the layer sublayers itself"
    other = folder / "other.usda"
    back = f'def Xform "B" (\n    references = @./{scene.name}@\n)\n{{\n}}\n'
    other.write_text(f'#usda 1.0\n(\n    defaultPrim = "B"\n)\n{back}')
    scene.write_text(text + '\ndef Xform "Loop" (\n    references = @./other.usda@\n)\n{\n}\n')
    return "cycle: a reference to a layer that references this one"


def _asset(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    text = _text(scene)
    if text is None:
        return _flip(rng, scene, folder, fifos)
    kind = rng.choice(("missing", "folder", "pipe", "device", "junk", "junk-usda"))
    target = {"missing": "./nowhere.png", "folder": "./", "pipe": "./pipe.png", "device": "/dev/zero",
              "junk": "./junk.png", "junk-usda": "./junk.usda"}[kind]
    if kind == "pipe":
        fifos.append("pipe.png")
        if rng.random() < 0.5:
            fifos.append("pipe.usda")
            target = "./pipe.usda"
    if kind.startswith("junk"):
        (folder / target[2:]).write_bytes(bytes(rng.randrange(256) for _ in range(rng.randint(0, 300))))
    matches = list(_ASSET.finditer(text))
    if matches and rng.random() < 0.7:
        m = rng.choice(matches)
        text = text[: m.start()] + f"@{target}@" + text[m.end() :]
    elif target.endswith(".usda"):
        text += f'\ndef Xform "Odd" (\n    references = @{target}@\n)\n{{\n}}\n'
    else:
        text += f'\ndef DomeLight "Odd"\n{{\n    asset inputs:texture:file = @{target}@\n}}\n'
    scene.write_text(text)
    return f"asset -> {kind} {target}"


def _explode(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    depth = rng.randint(18, 26)
    for i in range(depth):
        name = folder / f"x{i}.usda"
        if i == depth - 1:
            name.write_text('#usda 1.0\n(\n    defaultPrim = "P"\n)\ndef Sphere "P"\n{\n}\n')
            continue
        refs = "".join(f'    def Xform "{c}" (\n        references = @./x{i + 1}.usda@\n    )\n    {{\n    }}\n'
                       for c in "ab")
        name.write_text(f'#usda 1.0\n(\n    defaultPrim = "P"\n)\ndef Xform "P"\n{{\n{refs}}}\n')
    text = _text(scene) or "#usda 1.0\n"
    scene.write_text(text + '\ndef Xform "Big" (\n    references = @./x0.usda@\n)\n{\n}\n')
    return f"explode: {depth} layers each referencing the next twice"


def _argv(rng: random.Random, scene: Path, folder: Path, fifos: list[str]) -> str:
    args = [a for pick in rng.sample(_ARGS, rng.randint(1, 2)) for a in pick]
    return "argv " + json.dumps(args)


MUTATIONS = (_truncate, _flip, _retype, _number, _number, _engine, _light, _cycle, _asset, _explode, _argv)


# -- running ------------------------------------------------------------------------------------------

_TRACEBACK = "Traceback (most recent call last)"
_RAW_WARNING = re.compile(r"^\S+\.py:\d+: \w*Warning: ", re.M)
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")


def classify(argv: list[str], status: int | None, output: str, crashed: str = "") -> Outcome:
    """The failure, if any, of one command (see the module docstring)."""
    failure = crashed
    if not failure and status not in (0, 1, 2):
        failure = f"exit status {status}"
    if not failure and _TRACEBACK in output:
        failure = "traceback"
    if not failure and _RAW_WARNING.search(output):
        failure = "raw Python warning on the terminal"
    if not failure and _CONTROL.search(output):
        failure = "control characters on the terminal"
    if not failure and status == 0 and "-o" in argv:
        out = Path(argv[argv.index("-o") + 1])
        if out.suffix == ".npy" and out.is_file():
            image = np.load(out)
            if not np.isfinite(image).all():
                failure = "NaN or Inf in the rendered image"
            elif (image < 0).any():
                failure = "negative radiance in the rendered image"
    return Outcome(argv, status, failure, output[-3000:])


class Worker:
    """A process running commands with engine.cli.main, one at a time (see the module docstring)."""

    def __init__(self) -> None:
        self.process: subprocess.Popen[str] | None = None

    def start(self) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.process = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env,
            cwd=str(REPO),
        )

    def run(self, argv: list[str], timeout: float = TIMEOUT) -> Outcome:
        if self.process is None or self.process.poll() is not None:
            self.start()
        assert self.process is not None and self.process.stdin is not None and self.process.stdout is not None
        try:
            self.process.stdin.write(json.dumps(argv) + "\n")
            self.process.stdin.flush()
        except BrokenPipeError:
            self.stop()
            return classify(argv, None, "", "crash: the worker died before the command")
        ready, _, _ = select.select([self.process.stdout], [], [], timeout)
        if not ready:
            self.stop()
            return classify(argv, None, "", f"hang: no answer in {timeout:.0f} s")
        line = self.process.stdout.readline()
        if not line:
            code = self.process.wait()
            self.process = None
            return classify(argv, None, "", f"crash: the worker died (exit {code})")
        answer = json.loads(line)
        return classify(argv, answer["status"], answer["output"])

    def stop(self) -> None:
        if self.process is not None:
            self.process.kill()
            self.process.wait()
        self.process = None


def prepare(case: Case) -> None:
    """Make the named pipes a case needs (they cannot be stored)."""
    for name in case.fifos:
        path = Path(case.folder) / name
        if not path.exists():
            os.mkfifo(path)


def run_case(worker: Worker, case: Case, timeout: float = TIMEOUT) -> list[Outcome]:
    prepare(case)
    outcomes = [worker.run(case.argv(command), timeout) for command in case.commands]
    for i, outcome in enumerate(outcomes):
        if case.expect is not None and not outcome.failure and outcome.status != case.expect[i]:
            outcome.failure = f"exit status {outcome.status}, expected {case.expect[i]}"
    return outcomes


def campaign(runs: int, seed: int, root: Path, timeout: float = TIMEOUT) -> Iterator[tuple[Case, list[Outcome]]]:
    """`runs` cases from random seed `seed`, made under `root`, each with its outcomes."""
    rng = random.Random(seed)
    worker = Worker()
    try:
        for index in range(runs):
            case = make_case(rng, root, index)
            yield case, run_case(worker, case, timeout)
    finally:
        worker.stop()


def save(case: Case, outcomes: list[Outcome], corpus: Path = CORPUS) -> Path:
    """Keep a failing case in the corpus: its files (pipes listed, not copied) and case.json."""
    failures = [o.failure for o in outcomes if o.failure]
    name = re.sub(r"[^\w]+", "-", f"{failures[0]}-{case.mutation}")[:60].strip("-").lower()
    target = corpus / f"{name}-{abs(hash(case.mutation)) % 10**6:06d}"
    left_out = {*case.fifos, "out.npy"}
    shutil.copytree(case.folder, target, ignore=lambda d, names: [n for n in names if n in left_out])
    folder, scene = case.folder, case.scene
    record = {
        "mutation": case.mutation,
        "failures": failures,
        "scene": os.path.relpath(scene, folder),
        "commands": [[a.replace(folder, "{dir}") for a in c] for c in case.commands],
        "fifos": case.fifos,
    }
    (target / "case.json").write_text(json.dumps(record, indent=2) + "\n")
    return target


def corpus_names(corpus: Path = CORPUS) -> list[str]:
    """The names of the corpus's cases, in order (nothing is copied)."""
    return sorted(p.name for p in corpus.iterdir() if (p / "case.json").is_file()) if corpus.is_dir() else []


def corpus_cases(corpus: Path = CORPUS, work: Path | None = None,
                 only: str | None = None) -> Iterator[tuple[str, Case]]:
    """Every case of the corpus (or the one named `only`), copied into `work` (a temporary folder
    by default, which the caller removes) to run."""
    for folder in (corpus / name for name in corpus_names(corpus) if only in (None, name)):
        record = json.loads((folder / "case.json").read_text())
        base = Path(work or tempfile.mkdtemp(prefix="speculum-corpus-")) / folder.name
        shutil.copytree(folder, base)
        scene = str(base / record["scene"])
        commands = [[a.replace("{dir}", str(base)) for a in c] for c in record["commands"]]
        yield folder.name, Case(str(base), scene, record["mutation"], commands, record.get("fifos", []),
                                record.get("expect_status"))


# -- the worker side ---------------------------------------------------------------------------------


@contextlib.contextmanager
def _captured() -> Iterator[io.StringIO]:
    """Everything written to file descriptors 1 and 2 (Python's and C libraries') inside the block."""
    sink = tempfile.TemporaryFile()  # noqa: SIM115  (closed in the finally below, after the fds are back)
    saved = os.dup(1), os.dup(2)
    text = io.StringIO()
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(sink.fileno(), 1)
    os.dup2(sink.fileno(), 2)
    try:
        yield text
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
        sink.seek(0)
        text.write(sink.read().decode("utf-8", errors="replace"))
        sink.close()


def serve() -> None:
    """Read JSON argv lines from stdin, run each with engine.cli.main, answer with JSON lines on
    the original stdout: {"status": ..., "output": ...}."""
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    answers = os.fdopen(os.dup(1), "w")
    from engine.cli import main

    for line in sys.stdin:
        argv = json.loads(line)
        started = time.perf_counter()
        with _captured() as text:
            try:
                if argv[:1] == ["--worker-test-read"]:  # a command that blocks: for the watchdog's test
                    status: int | None = len(Path(argv[1]).read_bytes())
                else:
                    status = main(argv)
            except SystemExit as exit_:  # argparse's errors
                status = exit_.code if isinstance(exit_.code, int) else 2
            except BaseException:  # what main let through: print it as a traceback would show
                import traceback

                traceback.print_exc()
                status = -1
        answers.write(json.dumps({"status": status, "output": text.getvalue(),
                                  "seconds": time.perf_counter() - started}) + "\n")
        answers.flush()


if __name__ == "__main__":
    if sys.argv[1:] == ["--worker"]:
        sys.path.insert(0, str(REPO))
        serve()
    else:
        print(__doc__)
        print(json.dumps(asdict(Case("x", "y", "z", [])), indent=1))
