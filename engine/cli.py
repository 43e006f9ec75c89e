"""`speculum`: the command line.

    speculum render [SCENE] [-o OUT] [--size WxH] [--camera PRIM] [--time CODE] [--frames N] [--fps FPS]
                    [--view NAME] [--set NAME.FIELD=VALUE ...] [--trust]
    speculum check [SCENE ...] [--json] [--trust]
    speculum --version
    speculum scripts [SCENE] [--trust]
    speculum play [SCENE] [--size WxH] [--fullscreen] [--no-vsync] [--frames N] [--screenshot PATH]
                  [--camera PRIM] [--time CODE] [--view NAME] [--set NAME.FIELD=VALUE ...] [--trust] [--no-watch]

SCENE defaults to the built-in demo scene (for `scripts`: none, only the available scripts are
listed). OUT's suffix picks the output: .png is tonemapped 8-bit sRGB; .exr and .npy hold the linear
HDR radiance before exposure and tonemapping (row 0 at the top). A render runs whole frames, scripts
included, so a scene looks the same in the player and here. `--trust` lets the scripts in the
scene's own `scripts/` folder run for this command (docs/scripts.md; trust is not a sandbox).
Animated scenes: `render --time CODE` renders at that USD time code (default: the stage's
startTimeCode), `--frames N` runs N frames from there, the play head advancing timeCodesPerSecond /
FPS codes a frame; `play` plays the stage's range and loops. The frames of a still accumulate
temporal anti-aliasing (`taa`): `render --frames 16` writes the resolve of a whole jitter cycle,
and .exr/.npy hold that resolved radiance; one frame is unjittered, as without TAA.

Exit status: 0 done (warnings allowed); 1 the scene loaded with errors (`check`), or the render or
the write failed; 2 bad arguments, or a scene that cannot be opened. Bad input never ends in a
traceback: a traceback is a bug in Speculum, and the message says so.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import re
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import moderngl

from engine import progress
from engine.imageio import OutputError
from engine.render.gpu import GpuUnavailableError
from engine.render.renderer import RenderSizeError, check_size
from engine.render.shaders import ShaderError
from engine.scene.usd_text import printable
from engine.session import SessionError, apply_camera_overrides, open_scene, start_animation

if TYPE_CHECKING:
    from engine.scene.load import LoadedScene
    from engine.world import World

log = logging.getLogger("speculum")


class CliError(Exception):
    """A problem with the command's input: printed as one line, exit status 2."""


class RunError(Exception):
    """The command's work failed (a render, a write): printed as one line, exit status 1."""


#: Exit statuses (the module docstring).
OK, FAILED, BAD_INPUT = 0, 1, 2
#: Most frames one command runs.
MAX_FRAMES = 100_000


class _Printable(logging.Formatter):
    """Log lines with control characters escaped: a message quoting a binary file cannot drive
    the terminal."""

    def format(self, record: logging.LogRecord) -> str:
        return printable(super().format(record))


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise argparse.ArgumentTypeError(f"--size {text!r}: each side must be in 1..16384")
    return w, h


def _level(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--subdivision {text!r}: expected a level, 0..8") from None
    if not 0 <= value <= 8:
        raise argparse.ArgumentTypeError(f"--subdivision {text!r}: the level must be in 0..8 (0: the cages)")
    return value


_SUBDIVISION_HELP = ("refine every subdivision surface to LEVEL (0..8; 0 draws the control cages); default: per "
                     "mesh, about a pixel from the limit surface at 1080p, or its engine:subdivision:level")


def _time_code(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--time {text!r}: expected a time code (a number, e.g. 12 or 12.5)") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"--time {text!r}: the time code must be finite")
    return value


@dataclass(frozen=True, slots=True)
class TimeRange:
    """`--time START:END[:STEP]`: the time codes START, START + STEP, ... up to END (inclusive)."""

    start: float
    end: float
    step: float = 1.0

    def codes(self) -> list[float]:
        count = int(math.floor((self.end - self.start) / self.step + 1e-9)) + 1
        return [self.start + i * self.step for i in range(count)]


def _chunk(text: str) -> tuple[int, int]:
    try:
        first, last = (int(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--chunk {text!r}: expected FIRST:LAST") from None
    if not 0 <= first <= last:
        raise argparse.ArgumentTypeError(f"--chunk {text!r}: expected 0 <= FIRST <= LAST")
    return first, last


def _time_spec(text: str) -> float | TimeRange:
    """`--time CODE` or `--time START:END[:STEP]` (a sequence, for `render`)."""
    if ":" not in text:
        return _time_code(text)
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(f"--time {text!r}: expected CODE or START:END[:STEP], e.g. 1:48 or 0:96:2")
    start, end = _time_code(parts[0]), _time_code(parts[1])
    step = _time_code(parts[2]) if len(parts) == 3 else 1.0
    if step <= 0:
        raise argparse.ArgumentTypeError(f"--time {text!r}: STEP must be above 0")
    if end < start:
        raise argparse.ArgumentTypeError(f"--time {text!r}: END is before START")
    spec = TimeRange(start, end, step)
    if len(spec.codes()) > MAX_FRAMES:
        raise argparse.ArgumentTypeError(f"--time {text!r}: more than {MAX_FRAMES} frames")
    return spec


def frame_path(pattern: Path, code: float, spec: TimeRange) -> Path:
    """The file of time code `code` in a sequence written to `pattern`: its first run of ``#``
    replaced by the code, zero-padded to the run's width (``out.####.png`` -> ``out.0012.png``);
    fractional codes (a fractional START or STEP) keep as many decimals as those have, up to 3."""
    name = pattern.name
    run = re.search(r"#+", name)
    assert run is not None
    width = len(run.group())
    decimals = max(_decimals(spec.start), _decimals(spec.step))
    text = f"{round(code):0{width}d}" if decimals == 0 else f"{code:0{width + 1 + decimals}.{decimals}f}"
    return pattern.with_name(name[:run.start()] + text + name[run.end():])


def _decimals(value: float) -> int:
    for decimals in range(4):
        if abs(round(value, decimals) - value) < 1e-9:
            return decimals
    return 3


def _fps(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--fps {text!r}: expected frames per second (a number, e.g. 24)") from None
    if not (math.isfinite(value) and 0 < value <= 10_000):
        raise argparse.ArgumentTypeError(f"--fps {text!r}: must be in (0, 10000]")
    return value


_TIME_HELP = "USD time code to start at (default: the stage's startTimeCode)"


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("speculum")
    except PackageNotFoundError:  # a checkout on sys.path, not installed
        return "unknown (not installed)"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="speculum", description="USD scenes, lit by a deferred PBR renderer.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors; no progress")
    parser.add_argument("--version", action="version", version=f"speculum {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    render = sub.add_parser("render", help="render a scene headless to an image")
    render.add_argument("scene", nargs="?", type=Path, help="USD file (default: the built-in demo scene)")
    render.add_argument("-o", "--output", type=Path, default=Path("render.png"),
                        help="output file: .png (sRGB 8-bit), .exr or .npy (linear HDR); default render.png")
    render.add_argument("--size", type=_size, default=(1280, 720), help="WIDTHxHEIGHT, default 1280x720")
    render.add_argument("--camera", metavar="PRIM", help="camera prim path (default: the scene's first camera)")
    render.add_argument("--frames", type=int, default=1,
                        help="frames to run from --time, each --fps apart; the last is written (default 1); in "
                             "a sequence, frames run at each time code before it is written; a still's frames "
                             "accumulate TAA (16: a whole jitter cycle)")
    render.add_argument("--time", type=_time_spec, metavar="CODE|START:END[:STEP]",
                        help=_TIME_HELP + "; START:END[:STEP] renders a sequence, one file per time code "
                             "(-o with #### for the frame number, e.g. out.####.png)")
    render.add_argument("--skip-existing", action="store_true",
                        help="in a sequence, leave the time codes whose file exists (resume an interrupted job)")
    render.add_argument("--jobs", type=int, metavar="N",
                        help="render a sequence with N local worker processes (with --ray: the CPUs of a local Ray)")
    render.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                        help="render a sequence as Ray tasks on the cluster at ADDRESS (none: a local Ray)")
    render.add_argument("--retries", type=int, default=2, metavar="N",
                        help="with --jobs/--ray, render missing frames again up to N times (default 2)")
    render.add_argument("--chunk", type=_chunk, help=argparse.SUPPRESS)  # a worker's share of a sequence
    render.add_argument("--fps", type=_fps, default=24.0,
                        help="frame rate of --frames: the play head advances timeCodesPerSecond / FPS codes "
                             "a frame (default 24)")
    render.add_argument("--view", metavar="NAME", help="debug view (lighting.view): lit, albedo, normal, ...")
    render.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME.FIELD=VALUE",
                        help="override a camera setting, e.g. lighting.ambient=0 (repeatable)")
    render.add_argument("--trust", action="store_true", help=_TRUST_HELP)
    render.add_argument("--subdivision", type=_level, metavar="LEVEL", help=_SUBDIVISION_HELP)
    render.add_argument("--shaders", type=Path, metavar="DIR", help=_SHADERS_HELP)

    check = sub.add_parser("check", help="load scenes and report what the engine makes of them")
    check.add_argument("scenes", nargs="*", type=Path, metavar="SCENE",
                       help="USD files or folders (their .usd/.usda/.usdc/.usdz files, recursively); "
                            "default: the built-in demo scene")
    check.add_argument("--json", action="store_true",
                       help="write the report as JSON (docs/check-json.md) instead of text")
    check.add_argument("--camera", metavar="PRIM")
    check.add_argument("--trust", action="store_true", help=_TRUST_HELP)
    check.add_argument("--subdivision", type=_level, metavar="LEVEL", help=_SUBDIVISION_HELP)

    play = sub.add_parser("play", help="open a window on a scene: fly around it, edits reload live")
    play.add_argument("scene", nargs="?", type=Path, help="USD file (default: the built-in demo scene)")
    play.add_argument("--size", type=_size, default=(1280, 720), help="window WIDTHxHEIGHT, default 1280x720")
    play.add_argument("--fullscreen", action="store_true", help="fill the primary monitor")
    play.add_argument("--vsync", action=argparse.BooleanOptionalAction, default=True,
                      help="wait for the display's refresh (default on)")
    play.add_argument("--frames", type=int, help="quit after N frames (for automation)")
    play.add_argument("--screenshot", type=Path, metavar="PATH", help="write the last frame as PNG on exit")
    play.add_argument("--camera", metavar="PRIM", help="camera prim path (default: the scene's first camera)")
    play.add_argument("--time", type=_time_code, metavar="CODE",
                      help=_TIME_HELP + "; the range plays and loops (space pauses, left/right step)")
    play.add_argument("--view", metavar="NAME", help="debug view to start in (V cycles them)")
    play.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME.FIELD=VALUE",
                      help="override a camera setting, e.g. lighting.ambient=0 (repeatable)")
    play.add_argument("--trust", action="store_true", help=_TRUST_HELP)
    play.add_argument("--subdivision", type=_level, metavar="LEVEL", help=_SUBDIVISION_HELP)
    play.add_argument("--no-watch", dest="watch", action="store_false", help="do not hot-reload edited files")
    play.add_argument("--continuous", action="store_true",
                      help="draw every frame (default: only when something changed: input, an edited file, "
                           "a script that animates)")
    play.add_argument("--shaders", type=Path, metavar="DIR", help=_SHADERS_HELP + "; edits to it reload live")
    play.add_argument("--inspector", action="store_true",
                      help="show the inspector's overlay from the start (Tab shows and hides it; docs/inspector.md)")
    play.add_argument("--overlay-in-screenshot", action="store_true",
                      help="screenshots show the inspector's overlay when it is shown (default: the frame alone)")

    scripts = sub.add_parser("scripts", help="list the scripts available and, for a scene, which prims use them")
    scripts.add_argument("scene", nargs="?", type=Path, help="USD file (default: none, list the available scripts)")
    scripts.add_argument("--trust", action="store_true", help=_TRUST_HELP)
    return parser


_TRUST_HELP = "run the scripts of the scene's own scripts/ folder (not a sandbox: only for scenes you trust)"
_SHADERS_HELP = "compile the shaders of this folder (a copy of the shipped shaders/ to experiment on) instead"


def _check_view(view: str | None) -> None:
    """CliError unless `view` is None or a view of the pipeline."""
    from engine.settings import default_catalog

    views = default_catalog().sets["views"]
    if view is not None and view not in views:
        raise CliError(f"--view {view}: unknown view; valid ones: {', '.join(views)}")


def _shaders(folder: Path | None) -> Path | None:
    """The --shaders folder, checked: a folder holding the pipeline's shaders (a copy of the
    engine's; the lighting pass's file is the one looked for)."""
    if folder is None:
        return None
    if not folder.is_dir():
        raise CliError(f"--shaders {folder}: not a folder (give a copy of the engine's shaders/ folder)")
    from engine.render import lighting

    if not (folder / lighting.SHADER).is_file():
        raise CliError(f"--shaders {folder}: has no {lighting.SHADER}; give a copy of the engine's shaders/ "
                       "folder (python -c \"import engine.resources as r; print(r.shaders_dir())\" prints it)")
    return folder


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    handler = logging.StreamHandler()
    handler.setFormatter(_Printable("%(levelname)s %(name)s: %(message)s"))
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    logging.basicConfig(level=level, handlers=[handler])
    if args.verbose or args.quiet:  # (basicConfig leaves a root logger that has handlers as it is)
        logging.getLogger().setLevel(level)
    progress.configure(quiet=args.quiet)
    logging.captureWarnings(True)  # a library's RuntimeWarning is a log line, not raw text on stderr
    if hasattr(signal, "SIGXFSZ"):  # past a file size limit, a write fails (an error) instead of killing us
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        if args.command == "render":
            return _render(args)
        if args.command == "scripts":
            return _scripts(args)
        if args.command == "play":
            return _play(args)
        return _check(args)
    except CliError as error:
        _say(args.command, str(error))
        return BAD_INPUT
    except RunError as error:
        _say(args.command, str(error))
        return FAILED
    except KeyboardInterrupt:
        _say(args.command, "interrupted")
        return 130
    except BrokenPipeError:  # the reader went away (`speculum check --json | head`): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return FAILED
    except Exception as error:  # not the input's fault: a bug, reported as one
        import traceback

        traceback.print_exc()
        _say(args.command, f"internal error ({type(error).__name__}): this is a bug in Speculum, not a problem "
                           "with your input; please report it with the command and the scene")
        return FAILED


def _say(command: str, message: str) -> None:
    print(f"speculum {command}: {printable(message)}", file=sys.stderr)  # noqa: T201


def _frames(frames: int | None) -> None:
    if frames is not None and not 1 <= frames <= MAX_FRAMES:
        raise CliError(f"--frames must be in 1..{MAX_FRAMES}; got {frames}")


def _output(path: Path) -> None:
    """CliError unless `path` can be written (engine.imageio.check_output)."""
    from engine.imageio import OutputError, check_output

    try:
        check_output(path)
    except OutputError as error:
        raise CliError(f"-o {error}") from None


def _open_scene(
    scene: Path | None, camera: str | None, trust: bool = False, scripts: bool = True,
    subdivision_level: int | None = None,
) -> tuple[World, LoadedScene]:
    """engine.session.open_scene, its errors as CliError."""
    try:
        return open_scene(scene, camera, trust=trust, scripts=scripts, subdivision_level=subdivision_level)
    except SessionError as error:
        raise CliError(str(error)) from None


def _camera_overrides(world: World, overrides: list[str], view: str | None) -> None:
    try:
        apply_camera_overrides(world, overrides, view)
    except SessionError as error:
        raise CliError(str(error)) from None


def _play(args: argparse.Namespace) -> int:
    from engine.player import NoDisplayError, PlayOptions, play

    _frames(args.frames)
    _check_view(args.view)
    if args.screenshot is not None:
        _output(args.screenshot)
    options = PlayOptions(
        scene=args.scene, size=args.size, fullscreen=args.fullscreen, vsync=args.vsync, frames=args.frames,
        screenshot=args.screenshot, camera=args.camera, overrides=args.overrides, view=args.view,
        trust=args.trust, watch=args.watch, shaders=_shaders(args.shaders), continuous=args.continuous,
        time=args.time, subdivision=args.subdivision, inspector=args.inspector,
        overlay_in_screenshot=args.overlay_in_screenshot,
    )
    try:
        return play(options)
    except (NoDisplayError, SessionError) as error:
        raise CliError(str(error)) from None
    except (OutputError, GpuUnavailableError, ShaderError, moderngl.Error) as error:
        raise RunError(str(error)) from None


def _render(args: argparse.Namespace) -> int:
    from engine.app import App
    from engine.render.gpu import create_context
    from engine.render.renderer import Renderer
    from engine.render.shaders import ShaderLibrary
    from engine.systems.render import RenderSystem

    out: Path = args.output
    sequence = args.time if isinstance(args.time, TimeRange) else None
    if sequence is not None and not re.search(r"#+", out.name):
        raise CliError(f"-o {out}: a sequence (--time START:END) needs #### in the file name for the frame number, "
                       "e.g. out.####.png")
    for flag, given in (("--skip-existing", args.skip_existing), ("--jobs", args.jobs is not None),
                        ("--ray", args.ray is not None), ("--chunk", args.chunk is not None)):
        if sequence is None and given:
            raise CliError(f"{flag} is for sequences (--time START:END[:STEP])")
    if args.jobs is not None and not 1 <= args.jobs <= 1024:
        raise CliError(f"--jobs must be in 1..1024; got {args.jobs}")
    if not 0 <= args.retries <= 100:
        raise CliError(f"--retries must be in 0..100; got {args.retries}")
    _output(out if sequence is None else frame_path(out, sequence.start, sequence))  # before anything is rendered
    _frames(args.frames)
    _check_view(args.view)
    shaders = _shaders(args.shaders)
    if sequence is not None and args.chunk is None and (args.jobs is not None or args.ray is not None):
        return _render_farmed(args, sequence)
    world, loaded = _open_scene(args.scene, args.camera, trust=args.trust, subdivision_level=args.subdivision)
    _camera_overrides(world, args.overrides, args.view)
    animator = start_animation(world, loaded, sequence.start if sequence is not None else args.time)
    try:
        ctx = create_context()
    except GpuUnavailableError as error:
        raise RunError(str(error)) from None
    try:
        check_size(ctx, args.size)
    except RenderSizeError as error:
        raise CliError(f"--size {args.size[0]}x{args.size[1]}: {error}") from None
    library = ShaderLibrary(ctx, root=shaders) if shaders is not None else None
    renderer = Renderer(ctx, size=args.size, shaders=library)
    render = RenderSystem(renderer)
    app = App(world, render=render, animator=animator)
    try:
        t0 = time.perf_counter()
        if sequence is None:
            app.run(args.frames, dt=1.0 / args.fps)
            _write(out, renderer)
            written = [out]
        else:
            written = _render_sequence(app, render, out, sequence, args)
        elapsed = time.perf_counter() - t0
    except (OutputError, ShaderError, moderngl.Error) as error:
        raise RunError(str(error)) from None
    finally:
        app.close()
        renderer.release()
        if library is not None:
            library.release()
        ctx.release()
    if sequence is not None:
        log.info("%s: %d of %d time code(s) written at %dx%d in %.2f s -> %s", loaded.root_layer, len(written),
                 len(sequence.codes()), *args.size, elapsed, out)
        return 0
    at = f" at time code {world.timeline.time:g}" if world.timeline.animated or args.time is not None else ""
    log.info("%s: %d frame(s) at %dx%d in %.2f s%s -> %s", loaded.root_layer, args.frames, *args.size, elapsed, at,
             out)
    return 0


def _write(path: Path, renderer: Any) -> None:
    from engine import imageio

    if path.suffix.lower() in imageio.LINEAR_SUFFIXES:
        imageio.write_linear(path, renderer.read_hdr())
    else:
        imageio.write_png(path, renderer.read_ldr())


def _render_sequence(app: Any, render: Any, pattern: Path, sequence: TimeRange, args: argparse.Namespace) -> list[Path]:
    """Render each time code of `sequence` to its file (see frame_path): the play head held there,
    history cut (RenderSystem.cut), `--frames` frames, the last written; so each file is what
    ``render --time CODE`` writes alone. Returns the files written."""
    timeline = app.world.timeline
    timeline.playing = False
    written: list[Path] = []
    codes = sequence.codes()
    if args.chunk is not None:  # a worker of --jobs/--ray: its share only
        codes = codes[args.chunk[0]:args.chunk[1] + 1]
    with progress.task("frames", total=len(codes), unit="frames") as task:
        for code in codes:
            path = frame_path(pattern, code, sequence)
            if args.skip_existing and path.exists():
                task.advance(note=f"{path.name} exists, skipped")
                continue
            timeline.seek(code)
            render.cut()
            app.run(args.frames, dt=1.0 / args.fps)
            _write(path, render.renderer)
            written.append(path)
            task.advance(note=path.name)
    return written


def _render_farmed(args: argparse.Namespace, sequence: TimeRange) -> int:
    """`render --time START:END --jobs N` or `--ray [ADDRESS]`: the sequence split among worker
    processes (engine/farm.py); missing frames are rendered again, and those still missing after
    the retries are reported one by one (exit status 1)."""
    import os

    from engine.farm import render_farm

    files = [frame_path(args.output, code, sequence) for code in sequence.codes()]
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)

    def worker_argv(chunk: tuple[int, int]) -> list[str]:
        argv = ["--quiet", "render", *([str(args.scene)] if args.scene is not None else []), "-o", str(args.output),
                "--size", f"{args.size[0]}x{args.size[1]}", "--frames", str(args.frames), "--fps", repr(args.fps),
                "--time", f"{sequence.start!r}:{sequence.end!r}:{sequence.step!r}", "--chunk", f"{chunk[0]}:{chunk[1]}"]
        argv += ["--camera", args.camera] if args.camera else []
        argv += ["--view", args.view] if args.view else []
        argv += [a for o in args.overrides for a in ("--set", o)]
        argv += ["--trust"] if args.trust else []
        argv += ["--subdivision", str(args.subdivision)] if args.subdivision is not None else []
        argv += ["--shaders", str(args.shaders)] if args.shaders is not None else []
        argv += ["--skip-existing"] if args.skip_existing else []
        return argv

    t0 = time.perf_counter()
    try:
        result = render_farm(worker_argv, files, jobs=jobs, skip_existing=args.skip_existing, retries=args.retries,
                             ray_address=args.ray)
    except RuntimeError as error:
        raise RunError(str(error)) from None
    elapsed = time.perf_counter() - t0
    where = f"Ray ({args.ray})" if args.ray is not None else f"{jobs} process(es)"
    if result.missing:
        lines = [f"  {files[i].name} (time code {sequence.codes()[i]:g}): {why}"
                 for i, why in sorted(result.missing.items())]
        raise RunError(f"{len(result.missing)} of {len(files)} frame(s) not written after {result.tries} "
                       f"tr{'y' if result.tries == 1 else 'ies'} on {where}:\n" + "\n".join(lines))
    log.info("%s: %d frame(s) written at %dx%d on %s in %.2f s (%d tr%s) -> %s", args.scene or "demo", result.written,
             *args.size, where, elapsed, result.tries, "y" if result.tries == 1 else "ies", args.output)
    return 0


#: The suffixes `check FOLDER` looks for.
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def _check(args: argparse.Namespace) -> int:
    """`speculum check [SCENE ...] [--json]`: one report per scene; for several, a summary table
    (text) or a list with a summary (JSON). The exit status is the worst of the scenes'."""
    import json

    scenes = _check_targets(args.scenes)
    results: list[tuple[Path | None, Any, int, str]] = []  # (scene, report or None, status, error)
    for scene in scenes:
        try:
            report = _check_one(scene, args.camera, args.trust, args.subdivision)
        except CliError as error:
            if len(scenes) == 1 and not args.json:
                raise
            results.append((scene, None, BAD_INPUT, str(error)))
            continue
        results.append((scene, report, report.exit_status, ""))
    status = max(r[2] for r in results)
    if args.json:
        entries = [report.to_json() if report is not None else
                   {"scene": str(scene), "exit_status": code, "error": error}
                   for scene, report, code, error in results]
        document: Any = entries[0] if len(entries) == 1 else {
            "schema": "speculum-check-many/1", "exit_status": status, "scenes": entries,
            "summary": {"scenes": len(entries), "failed": sum(1 for r in results if r[2] != 0),
                        "warnings": sum(len(r[1].warnings) for r in results if r[1] is not None),
                        "errors": sum(len(r[1].errors) for r in results if r[1] is not None)},
        }
        print(json.dumps(document, indent=2, ensure_ascii=True))  # noqa: T201
        return status
    texts = [printable(report.text()) if report is not None else f"scene: {scene}\nerror: {printable(error)}"
             for scene, report, _, error in results]
    print("\n\n".join(texts))  # noqa: T201
    if len(results) > 1:
        print("\n" + _summary_table(results))  # noqa: T201
    return status


def _check_targets(paths: list[Path]) -> list[Path | None]:
    """The scenes `check` was given: files as they are, folders as their USD files (sorted,
    recursively); none: the demo scene (None). A folder with no USD file is an error."""
    if not paths:
        return [None]
    out: list[Path | None] = []
    for path in paths:
        if path.is_dir():
            found = sorted(p for p in path.rglob("*") if p.suffix.lower() in USD_SUFFIXES and p.is_file())
            if not found:
                raise CliError(f"{path}: the folder holds no USD file ({', '.join(USD_SUFFIXES)})")
            out += found
        else:
            out.append(path)
    return out


def _check_one(scene: Path | None, camera: str | None, trust: bool, subdivision_level: int | None = None) -> Any:
    """The SceneReport of one scene, its scripts planned as --trust would make them."""
    from engine.scene.problems import ERROR, WARNING, Problem
    from engine.scene.report import build_report
    from engine.scripts import plan_scene_scripts

    # The report lists every loader problem itself: keep them off the log so each shows once.
    scene_log = logging.getLogger("engine.scene")
    level = scene_log.level
    scene_log.setLevel(logging.CRITICAL)
    try:
        world, loaded = _open_scene(scene, camera, trust=trust, scripts=False, subdivision_level=subdivision_level)
    finally:
        scene_log.setLevel(level)
    try:
        report = build_report(world, loaded)
        # The scripts as they would be made (--trust included), without running any of them.
        scripts = plan_scene_scripts(world, loaded.root_layer, trust=trust)
        report.problems += [Problem(WARNING, m, source="scripts") for m in scripts.warnings]
        report.problems += [Problem(ERROR, m, source="scripts") for m in scripts.errors]
    finally:
        world.close()
    return report


def _summary_table(results: list[tuple[Path | None, Any, int, str]]) -> str:
    rows = [("scene", "entities", "meshes", "triangles", "warnings", "errors", "status")]
    for scene, report, code, _ in results:
        name = printable(str(scene))
        if report is None:
            rows.append((name, "-", "-", "-", "-", "-", f"{code} (not opened)"))
        else:
            rows.append((name, str(report.entities), str(report.mesh_renderers), f"{report.triangles:,}",
                         str(len(report.warnings)), str(len(report.errors)), str(code)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) if i == 0 else cell.rjust(w)
                       for i, (cell, w) in enumerate(zip(row, widths, strict=True)))
             for row in rows]
    failed = sum(1 for r in results if r[2] != 0)
    return "\n".join([*lines, f"{len(results)} scene(s), {failed} with errors"])


def _scripts(args: argparse.Namespace) -> int:
    """`speculum scripts [SCENE]`: the scripts available, then the scene's uses of them."""
    from engine.scripts import Registry, plan_scene_scripts
    from engine.scripts.scene import RUNS, UNTRUSTED, scene_folder
    from engine.scripts.trust import how_to_trust

    report = None
    world = None
    if args.scene is not None:
        world, loaded = _open_scene(args.scene, None, scripts=False)
        report = plan_scene_scripts(world, loaded.root_layer, trust=args.trust)
        registry = report.registry
    else:
        registry = Registry()
    lines = ["available scripts (and columnar components, marked column):"]
    for info in registry:
        where = f"{info.label} ({info.target})" + (", column" if info.kind == "column" else "")
        if not info.runs:
            where += "; the folder is not trusted: parameters read from the source, not run"
        lines.append(f"  {info.id}  {where}")
        try:
            params = info.params()
        except Exception as error:  # a package whose import fails: say so, list the rest
            lines.append(f"    cannot be loaded: {error}")
            continue
        lines.extend(f"    {p.describe()}" for p in params.values())
    systems = registry.systems()
    if systems:
        lines.append("array systems (they run over every entity with their columns):")
        lines += [f"  {info.id}  {info.label} ({info.target})" for info in systems]
    for winner, hidden in registry.shadowed:
        lines.append(f"  ({winner.id} from {winner.label} hides the one from {hidden.label})")
    if report is None and registry.problems:
        lines += ["", "problems:"] + [f"  {m}" for m in registry.problems]
    if report is not None and world is not None:
        folder = scene_folder(loaded.root_layer)
        trust = report.trust
        lines += ["", f"scene: {loaded.root_layer}"]
        if trust.trusted:
            lines.append(f"scene folder: {folder} (trusted: {trust.reason})")
        elif folder is not None:
            lines.append(f"scene folder: {folder} (not trusted: its own scripts do not run; "
                         f"{how_to_trust(folder).removeprefix('to run them, ')})")
        if not report.uses:
            lines.append("no prim names a script")
        prim = None
        for use in report.uses:
            if use.prim != prim:
                prim = use.prim
                lines.append(f"  {prim}")
            if use.status == RUNS:
                status = "runs"
            elif use.status == UNTRUSTED:
                status = "does not run: the scene folder is not trusted"
            else:
                status = f"error: {use.reason}"
            lines.append(f"    {use.id}  {status}")
            lines.extend(f"      {p.describe()}" for p in use.params)
        problems = [*report.errors, *report.warnings]
        if problems:
            lines += ["", "problems:"] + [f"  {m}" for m in problems]
        world.close()
    print(printable("\n".join(lines)))  # noqa: T201
    return 0


if __name__ == "__main__":
    sys.exit(main())
