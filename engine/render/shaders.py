"""The shader library: GLSL files under ``shaders/`` with ``#include``, ``#define`` injection and a cache.

Sources
    A program is named by its stage files relative to the shaders root (``engine.resources.shaders_dir()``),
    e.g. ``gbuffer/gbuffer.vert`` + ``gbuffer/gbuffer.frag`` or ``lighting/lighting.comp``. The stage
    is given by the call (:meth:`ShaderLibrary.program` or :meth:`ShaderLibrary.compute`), not the name.

``#include "path"``
    Resolved relative to the including file's folder first, then to the shaders root. Semantics are
    *include once* (like ``#pragma once``): a file's body is compiled once per program, so library
    files need no include guards and may include what they use. A file first included outside any
    ``#if`` is expanded there only (a later include expands to nothing); one first included inside an
    ``#if`` block, which the driver may drop, is wrapped in a guard (``#ifndef SPECULUM_ONCE_k``) and
    expanded again, guarded, where it is included next, so that it is there whichever ``#if`` holds.
    Including a
    file that is still being expanded is a cycle and raises :class:`ShaderError` naming it
    (``a.glsl -> b.glsl -> a.glsl``); so does a chain deeper than :data:`MAX_INCLUDE_DEPTH`.
    Only the top-level file may hold ``#version``; when it has none, ``#version 430 core`` is used.

``#define``
    ``defines`` given to a program are written as ``#define NAME VALUE`` lines right after
    ``#version`` (bools as 1/0, floats with a decimal point, 3-tuples as ``vec3(...)``, strings verbatim).

Error messages
    Every file gets a GLSL source-string number and is preceded by a ``#line`` directive, so the
    driver's messages (Mesa ``0:12(5): error: ...``, NVIDIA ``0(12) : error ...``) are mapped back to
    ``/real/path/file.glsl:12:5: error: ...`` in the :class:`ShaderError` the library raises.
    Mesa (22.x) reports source string 0 for most semantic errors whatever the ``#line`` said (only
    syntax errors carry the right number), so the line numbers carry the file too: file ``k`` is
    numbered from ``k * LINE_STRIDE + 1`` (``#line 100001 1``), and a reported line is decoded as
    ``divmod(line, LINE_STRIDE)`` -> (file, line), whatever source number came with it.

Cache and reload
    Programs are cached by (stage files, defines). :meth:`ShaderLibrary.invalidate` marks the programs
    that use changed files stale; the next request recompiles them, and when that fails (a typo during
    hot reload) the error is logged and the previous program keeps being served. A program that has
    never compiled raises instead (and :meth:`ShaderLibrary.errors` lists it until it compiles). A
    failed build is tried again when any file it read or looked for is saved or created (writing
    the include that was missing is enough). Passes ask the library for their program every frame
    (a dict look-up), so a reload reaches them without any callback. Expanded sources are kept too,
    until a file they include is invalidated; a pass that keeps a result computed by programs (the
    shadow atlas, the IBL maps) compares their :meth:`ShaderLibrary.digest` from frame to frame to
    know when a save asks for it again.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import moderngl

from engine import resources

log = logging.getLogger(__name__)

#: Longest chain of nested includes accepted (the top-level file is depth 0).
MAX_INCLUDE_DEPTH = 32
#: Line-number offset between files in the expanded source (see "Error messages" above); a file
#: may have at most LINE_STRIDE - 1 lines.
LINE_STRIDE = 100_000
#: The version directive used when a top-level file has none.
DEFAULT_VERSION = "#version 430 core"
#: Work-group edge of every compute shader, in invocations (8 x 8 = 64, a multiple of NVIDIA's 32 and
#: AMD's 64 lanes): :meth:`ShaderLibrary.compute` defines it as ``LOCAL_SIZE``, and
#: engine/render/passes.py's dispatch divides by it.
LOCAL_SIZE = 8
#: Environment variable that turns on strict uniforms (the tests set it): setting a uniform that no
#: stage of the program declares is an error instead of being skipped.
STRICT_ENV = "SPECULUM_STRICT_UNIFORMS"

DefineValue = bool | int | float | str | tuple[float, float, float]
Defines = Mapping[str, DefineValue]

_INCLUDE = re.compile(r'^\s*#\s*include\s+(?:"([^"]+)"|<([^>]+)>)\s*(?://.*)?$')
_VERSION = re.compile(r"^\s*#\s*version\b")
_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# moderngl prefixes each stage's log with e.g. "compute_shader\n==============\n".
_STAGE_HEADER = re.compile(r"^(vertex|fragment|geometry|tess_control|tess_evaluation|compute)_shader\n=+$", re.M)
_MESA_LOCATION = re.compile(r"^(\d+):(\d+)\((\d+)\)", re.M)  # 0:12(5): error: ...
_NVIDIA_LOCATION = re.compile(r"^(\d+)\((\d+)\)", re.M)  # 0(12) : error C0000: ...
_GENERIC_LOCATION = re.compile(r"^(ERROR|WARNING): (\d+):(\d+):", re.M)  # ERROR: 0:12: ...
_UNIFORM = re.compile(r"\buniform\b([^;{]*);")
_DECLARED = re.compile(r"(\w+)\s*(?:\[[^\]]*\])?\s*$")


def default_root() -> Path:
    """The shipped shaders folder (``shaders/`` of the checkout, ``engine._shaders`` when installed)."""
    return resources.shaders_dir()


class ShaderError(Exception):
    """A shader failed to load or compile. The message names the real file and line.

    file: the file of the first error, when known. line: its 1-based line number, when known.
    files: the files read before the error, and those looked for and not found: a save (or the
    creation) of any of them may change the outcome, so the library tries again then.
    """

    def __init__(self, message: str, file: Path | None = None, line: int | None = None,
                 files: frozenset[Path] = frozenset()) -> None:
        super().__init__(message)
        self.file = file
        self.line = line
        self.files = files


@dataclass(frozen=True, slots=True)
class ShaderSource:
    """One stage's expanded source.

    text: GLSL ready for the driver. files: real path of each GLSL source-string number (0 is the
    top-level file) that the ``#line`` directives in `text` use; file k's lines are numbered from
    k * LINE_STRIDE + 1.
    """

    name: str
    text: str
    files: tuple[Path, ...]

    def remap(self, message: str) -> tuple[str, Path | None, int | None]:
        """`message` with source-string:line locations replaced by real paths, and the first location."""
        first: list[tuple[Path, int]] = []

        def where(string: str, line: str) -> str:
            index, number = divmod(int(line), LINE_STRIDE)  # the line says which file; see above
            if index >= len(self.files):
                return f"{string}:{line}"
            if not first:
                first.append((self.files[index], number))
            return f"{self.files[index]}:{number}"

        message = _MESA_LOCATION.sub(lambda m: f"{where(m[1], m[2])}:{m[3]}", message)
        message = _NVIDIA_LOCATION.sub(lambda m: where(m[1], m[2]), message)
        message = _GENERIC_LOCATION.sub(lambda m: f"{m[1]}: {where(m[2], m[3])}:", message)
        file, line = first[0] if first else (None, None)
        return message, file, line


def format_define(value: DefineValue) -> str:
    """GLSL spelling of a define's value."""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(value)
        return text if any(c in text for c in ".eEn") else text + ".0"
    if isinstance(value, tuple):
        return "vec3(" + ", ".join(format_define(float(c)) for c in value) + ")"
    return str(value)


def _define_key(defines: Defines | None) -> tuple[tuple[str, str], ...]:
    """The program-cache key of `defines`: (name, GLSL spelling) pairs, sorted. Remembered per
    (name, value) sequence, since a pass asks for the same few variants for every draw."""
    if not defines:
        return ()
    raw = tuple((name, type(value), value) for name, value in defines.items())  # 1, 1.0 and True differ
    try:
        known = _DEFINE_KEYS.get(raw)
    except TypeError:  # an unhashable value: spelled out each time
        known = None
    if known is not None:
        return known
    for name in defines:
        if not _IDENTIFIER.match(name):
            raise ShaderError(f"invalid #define name {name!r}")
    key = tuple(sorted((name, format_define(value)) for name, value in defines.items()))
    try:
        if len(_DEFINE_KEYS) > 4096:
            _DEFINE_KEYS.clear()
        _DEFINE_KEYS[raw] = key
    except TypeError:
        pass
    return key


#: raw define items -> their program-cache key (see _define_key)
_DEFINE_KEYS: dict[tuple[Any, ...], tuple[tuple[str, str], ...]] = {}


def declared_uniforms(texts: Iterable[str]) -> frozenset[str]:
    """The names of the uniforms the GLSL `texts` declare (inactive #if branches included: a name
    written there is not misspelt, only unused)."""
    names: set[str] = set()
    for text in texts:
        for statement in _UNIFORM.finditer(text):
            for part in statement[1].split(","):
                found = _DECLARED.search(part)
                if found:
                    names.add(found[1])
    return frozenset(names)


def _chain(stack: Iterable[Path], root: Path) -> str:
    return " -> ".join(_display(p, root) for p in stack)


def _display(path: Path, root: Path) -> str:
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


class _Expander:
    """Expands the includes of one stage (include-once set, source-string numbering)."""

    def __init__(self, library: ShaderLibrary, name: str) -> None:
        self.library = library
        self.name = name
        self.files: list[Path] = []
        self.stack: list[Path] = []
        #: Files expanded outside any #if: a later include of one expands to nothing.
        self.done: set[Path] = set()
        #: Depth of the #if blocks open where the expansion is (every file of the stack counted).
        self.depth = 0
        #: Files expanded with a guard: every later expansion of one carries the same guard.
        self._guards: set[Path] = set()

    def expand_top(self, path: Path, defines: tuple[tuple[str, str], ...]) -> str:
        lines = self.library.read(path).splitlines()
        self.files.append(path)
        self.stack.append(path)
        out: list[str] = []
        version_at = next((i for i, line in enumerate(lines) if _VERSION.match(line)), None)
        if version_at is None:
            out.append(DEFAULT_VERSION)
            body_start = 0
        else:
            for i in range(version_at):  # only comments and blank lines may precede #version
                if lines[i].strip() and not lines[i].lstrip().startswith("//"):
                    raise ShaderError(f"{path}:{version_at + 1}: #version must come first", path, version_at + 1)
            out.append(lines[version_at].strip())
            body_start = version_at + 1
        out.extend(f"#define {name} {value}" for name, value in defines)
        out.append(f"#line {body_start + 1} 0")
        self._body(path, 0, lines, body_start, out)
        self.stack.pop()
        self.done.add(path)
        return "\n".join(out) + "\n"

    def _body(self, path: Path, file_id: int, lines: list[str], start: int, out: list[str]) -> None:
        if len(lines) >= LINE_STRIDE:
            raise ShaderError(f"{path}: more than {LINE_STRIDE - 1} lines", path)
        base = file_id * LINE_STRIDE
        for number, line in enumerate(lines[start:], start=start + 1):
            match = _INCLUDE.match(line)
            if match is None:
                directive = line.lstrip()
                if directive.startswith("#if"):
                    self.depth += 1
                elif directive.startswith("#endif"):
                    self.depth -= 1
                if file_id != 0 and _VERSION.match(line):
                    raise ShaderError(
                        f"{path}:{number}: #version belongs in the top-level file only "
                        f"(included as {_chain(self.stack, self.library.root)})",
                        path,
                        number,
                    )
                out.append(line)
                continue
            target = self.library.resolve(match[1] or match[2], path, (path, number))
            if target in self.stack:
                cycle = [*self.stack[self.stack.index(target) :], target]
                raise ShaderError(f"{path}:{number}: include cycle: {_chain(cycle, self.library.root)}", path, number)
            if target in self.done:
                # Not the directive's text: moderngl scans sources for `#include "..."`, comments too.
                out.append(f"// already included: {match[1] or match[2]}")
                continue
            if len(self.stack) > MAX_INCLUDE_DEPTH:
                raise ShaderError(
                    f"{path}:{number}: includes nested deeper than {MAX_INCLUDE_DEPTH}: "
                    f"{_chain([*self.stack, target], self.library.root)}",
                    path,
                    number,
                )
            self._include(target, out)
            out.append(f"#line {base + number + 1} {file_id}")

    def _include(self, path: Path, out: list[str]) -> None:
        if path in self.files:
            file_id = self.files.index(path)  # first included inside an #if: again, guarded
        else:
            file_id = len(self.files)
            self.files.append(path)
        guarded = self.depth > 0 or path in self._guards
        if guarded:
            out += [f"#ifndef SPECULUM_ONCE_{file_id}", f"#define SPECULUM_ONCE_{file_id}"]
        self.stack.append(path)
        out.append(f"#line {file_id * LINE_STRIDE + 1} {file_id}")
        depth = self.depth
        self._body(path, file_id, self.library.read(path).splitlines(), 0, out)
        self.depth = depth  # an unbalanced #if in the file is the driver's error to report
        self.stack.pop()
        if guarded:
            out.append("#endif")
            self._guards.add(path)
        if self.depth == 0:
            self.done.add(path)


@dataclass(slots=True)
class _Entry:
    """A cached program and what it was built from."""

    program: moderngl.Program | moderngl.ComputeShader
    files: frozenset[Path]
    stale: bool = False
    errors: list[str] = field(default_factory=list)
    #: After a failed rebuild: the files that attempt read or looked for (a save of one retries).
    retry: frozenset[Path] = frozenset()


ProgramKey = tuple[str, tuple[str, ...], tuple[tuple[str, str], ...]]


class ShaderLibrary:
    """GLSL sources under `root` (default: the shipped shaders folder), compiled on `ctx` and cached.

    `ctx` may be None for a library that only expands sources (:meth:`source`), e.g. in CPU tests.
    A name is looked for under `root`, then under each folder :meth:`add_root` added (the shader
    folders of passes that live outside the engine). `strict` (default: $SPECULUM_STRICT_UNIFORMS
    set) makes engine.render.uniforms.set_uniform raise for a name no stage of the program
    declares, where it otherwise skips names the driver optimised away.
    """

    def __init__(self, ctx: moderngl.Context | None, root: Path | str | None = None,
                 strict: bool | None = None) -> None:
        self.ctx = ctx
        self.root = Path(root).resolve() if root is not None else default_root().resolve()
        self.roots: list[Path] = [self.root]
        self.strict = bool(os.environ.get(STRICT_ENV)) if strict is None else strict
        self._cache: dict[ProgramKey, _Entry] = {}
        self._sources: dict[tuple[str, tuple[tuple[str, str], ...]], ShaderSource] = {}
        #: Seconds spent building programs (expanding, compiling and linking; the driver may still
        #: generate code at the first draw or dispatch), all builds together.
        self.build_seconds = 0.0
        #: Programs whose first build failed (no previous program to serve): key -> the error and the
        #: files it came from, until the program compiles or one of those files is invalidated.
        self._failed: dict[ProgramKey, tuple[str, frozenset[Path]]] = {}

    # -- sources ------------------------------------------------------------------------------

    def read(self, path: Path) -> str:
        """The text of a resolved shader file."""
        try:
            return path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ShaderError(f"cannot read shader {path}: {exc.strerror}", path) from exc

    def add_root(self, folder: Path | str) -> None:
        """Also look for shader files under `folder`, after the folders already searched."""
        path = Path(folder).resolve()
        if path not in self.roots:
            self.roots.append(path)

    def resolve(self, name: str, including: Path | None = None, at: tuple[Path, int] | None = None) -> Path:
        """The file `name` names: next to `including` first, then under the root, then the added roots.

        `at` (file, line) is where the name was written, for the error message.
        """
        candidates = []
        if including is not None:
            candidates.append(including.parent / name)
        candidates.extend(root / name for root in self.roots)
        for candidate in candidates:
            if candidate.is_file():
                return candidate.resolve()
        where = f"{at[0]}:{at[1]}: " if at else ""
        tried = ", ".join(str(c) for c in candidates)
        file, line = at if at is not None else (None, None)
        raise ShaderError(f"{where}shader file {name!r} not found (tried {tried})", file, line,
                          files=frozenset(c.resolve() for c in candidates))

    def source(self, name: str, defines: Defines | None = None) -> ShaderSource:
        """The expanded source of top-level file `name` (relative to the root) with `defines`."""
        return self._source(name, _define_key(defines))

    def _source(self, name: str, defines: tuple[tuple[str, str], ...]) -> ShaderSource:
        found = self._sources.get((name, defines))
        if found is None:
            expander = _Expander(self, name)
            try:
                text = expander.expand_top(self.resolve(name), defines)
            except ShaderError as exc:
                exc.files |= frozenset(expander.files)
                raise
            found = self._sources[(name, defines)] = ShaderSource(name, text, tuple(expander.files))
        return found

    def digest(self, programs: Iterable[tuple[str, Defines | None]]) -> str:
        """A hash of the expanded sources of `programs`, (stage file, defines) pairs: it changes when
        a file they include is saved with other text and invalidated. A pass that keeps what its
        programs computed compares it with the digest it computed with. A source that cannot be
        expanded (an include not found) hashes its error, so a broken save changes the digest too;
        the work is then redone with the program the library serves, the previous one."""
        h = hashlib.blake2b(digest_size=16)
        for name, defines in programs:
            try:
                text = self.source(name, defines).text
            except ShaderError as exc:
                text = f"error: {exc}"
            h.update(text.encode())
            h.update(b"\0")
        return h.hexdigest()

    # -- programs -----------------------------------------------------------------------------

    def program(self, vertex: str, fragment: str, defines: Defines | None = None) -> moderngl.Program:
        """The raster program of stage files `vertex` and `fragment`, compiled with `defines`."""
        built = self._get(("raster", (vertex, fragment), _define_key(defines)))
        assert isinstance(built, moderngl.Program)
        return built

    def compute(self, name: str, defines: Defines | None = None) -> moderngl.ComputeShader:
        """The compute shader of stage file `name`, compiled with `defines` and ``LOCAL_SIZE``."""
        built = self._get(("compute", (name,), _define_key({"LOCAL_SIZE": LOCAL_SIZE, **(defines or {})})))
        assert isinstance(built, moderngl.ComputeShader)
        return built

    def _get(self, key: ProgramKey) -> moderngl.Program | moderngl.ComputeShader:
        entry = self._cache.get(key)
        if entry is not None and not entry.stale:
            return entry.program
        t0 = time.perf_counter()
        try:
            fresh = self._build(key)
        except ShaderError as exc:
            if entry is None:
                self._failed[key] = (str(exc), self._files_of(key, exc))
                raise
            entry.retry = self._files_of(key, exc)
            log.error("shader reload failed, keeping the previous program: %s", exc)
            entry.stale = False
            entry.errors.append(str(exc))
            return entry.program
        finally:
            self.build_seconds += time.perf_counter() - t0
        if entry is not None:
            entry.program.release()
            log.info("rebuilt %s in %.1f ms", " + ".join(key[1]), 1e3 * (time.perf_counter() - t0))
        self._cache[key] = fresh
        self._failed.pop(key, None)
        return fresh.program

    def _files_of(self, key: ProgramKey, error: ShaderError) -> frozenset[Path]:
        """The files a program that failed to build was read from or looked for."""
        _, names, defines = key
        files = {f for name in names if (s := self._sources.get((name, defines))) is not None for f in s.files}
        files |= error.files
        if error.file is not None:
            files.add(Path(error.file).resolve())
        return frozenset(files)

    def _build(self, key: ProgramKey) -> _Entry:
        if self.ctx is None:
            raise ShaderError("this ShaderLibrary has no GL context: it can only expand sources")
        kind, names, defines = key
        sources = [self._source(name, defines) for name in names]
        by_stage = dict(zip(("vertex", "fragment") if kind == "raster" else ("compute",), sources, strict=True))
        try:
            program: Any
            if kind == "raster":
                program = self.ctx.program(vertex_shader=sources[0].text, fragment_shader=sources[1].text)
            else:
                program = self.ctx.compute_shader(sources[0].text)
        except moderngl.Error as exc:
            raise self._compile_error(str(exc), by_stage) from None
        if self.strict:
            program.extra = declared_uniforms(s.text for s in sources)
        return _Entry(program, frozenset(f for s in sources for f in s.files))

    def _compile_error(self, message: str, by_stage: dict[str, ShaderSource]) -> ShaderError:
        """A ShaderError from moderngl's log, each stage's locations mapped to real files."""
        parts = _STAGE_HEADER.split(message)
        # split() gives [preamble, stage, text, stage, text, ...]
        out = [parts[0].strip()]
        file: Path | None = None
        line: int | None = None
        for stage, text in zip(parts[1::2], parts[2::2], strict=True):
            source = by_stage.get(stage)
            if source is None:
                out.append(f"{stage} shader:\n{text.strip()}")
                continue
            mapped, f, ln = source.remap(text.strip())
            if file is None:
                file, line = f, ln
            out.append(f"{stage} shader {source.name}:\n{mapped}")
        if len(parts) == 1:  # a link error has no stage header; use any stage's numbering
            first = next(iter(by_stage.values()))
            out[0], file, line = first.remap(out[0])
        return ShaderError("\n".join(p for p in out if p), file, line)

    # -- reload and lifetime ------------------------------------------------------------------

    def invalidate(self, changed: Iterable[Path | str]) -> int:
        """Mark programs built from any of the `changed` files stale; returns how many were marked."""
        paths = {Path(p).resolve() for p in changed}
        self._sources = {k: s for k, s in self._sources.items() if paths.isdisjoint(s.files)}
        self._failed = {k: failed for k, failed in self._failed.items() if paths.isdisjoint(failed[1])}
        marked = 0
        for entry in self._cache.values():
            if (entry.files | entry.retry) & paths:
                entry.stale = True
                marked += 1
        return marked

    def errors(self) -> list[str]:
        """The compile errors of programs whose last rebuild failed (each keeps its previous
        program running) and of programs that never compiled; an error is gone once its program
        compiled, or once one of its files was saved again (invalidated) until the next build tells."""
        kept = [entry.errors[-1] for entry in self._cache.values() if entry.errors and not entry.stale]
        return kept + [message for message, _ in self._failed.values()]

    def files(self) -> frozenset[Path]:
        """Every file some cached program was built from (what a hot-reload watcher should watch)."""
        return frozenset(f for entry in self._cache.values() for f in entry.files)

    def release(self) -> None:
        """Release every cached program."""
        for entry in self._cache.values():
            entry.program.release()
        self._cache.clear()
        self._sources.clear()
        self._failed.clear()
