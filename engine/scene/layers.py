"""The layer graph of a scene, walked before USD composes it: guards and a budget.

USD composes a stage by opening every layer its sublayers, references and payloads name, and by
expanding every arc. Two inputs a few bytes long can hang or exhaust the process there: a layer
that names a named pipe (or a device) blocks forever in the read; layers that each reference the
next twice expand to 2^n prims. :func:`preflight` opens the layer graph with Sdf alone (no
composition), layer by layer, and:

* puts an empty in-memory layer under the identifier of every asset that is not a regular file
  (a named pipe, a device, a folder), so that composition finds it instead of reading the file,
  with a warning naming the layer and the asset;
* reports a layer that does not parse with its own file, line and column (the root layer: a
  SceneError; another: an error, and an empty layer in its place so USD does not read it again);
* estimates the number of prims the stage will compose -- each prim spec counts 1, and each arc
  (reference, payload, inherit, specialize, on a prim or in one of its variants) adds the
  composed size of its target; an instanceable prim adds its target's size once, as USD shares
  prototypes -- and raises a SceneError when it exceeds ``max_prims`` (default
  :data:`MAX_PRIMS`, or ``$SPECULUM_MAX_PRIMS``), before anything is composed.

The estimate is an upper bound (every variant is counted, and opinions of several layers on one
prim are counted once each). The layers opened stay in the returned :class:`LayerGraph`, so that
composition reuses them instead of reading the files again.
"""

from __future__ import annotations

import os
import re
import stat
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pxr import Ar, Sdf, Tf

from engine import progress
from engine.scene import usd_log
from engine.scene.problems import Problems
from engine.scene.usd_text import invalid_utf8, printable, safe_text

#: Most prims a stage may compose, by the estimate above (about 1 KB of memory each in USD).
MAX_PRIMS = 1_000_000
#: Environment variable that overrides MAX_PRIMS.
MAX_PRIMS_ENV = "SPECULUM_MAX_PRIMS"


class LayerError(ValueError):
    """The scene's layer graph cannot be composed safely; the message names the file."""

    def __init__(self, message: str, path: Path | None = None, line: int | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.line = line


@dataclass(slots=True)
class LayerGraph:
    """What :func:`preflight` found: the layers opened (kept alive until the stage is open), the
    placeholders put in place of non-regular assets, and the estimated number of composed prims."""

    root: Any
    layers: dict[str, Any] = field(default_factory=dict)
    placeholders: list[Any] = field(default_factory=list)
    prims: int = 0
    #: id of a layer read fresh (anonymous) -> the file it was read from.
    sources: dict[int, str] = field(default_factory=dict)


def max_prims() -> int:
    """The prim budget: $SPECULUM_MAX_PRIMS when set to a positive integer, else MAX_PRIMS."""
    text = os.environ.get(MAX_PRIMS_ENV, "")
    return int(text) if text.isdigit() and int(text) > 0 else MAX_PRIMS


def file_kind(path: str) -> str | None:
    """None for a regular file (or one that does not exist: USD reports that itself), else what
    it is: ``a named pipe``, ``a folder``, ``a device``, ``a socket``."""
    outer = path.split("[", 1)[0]  # a file inside a .usdz package: its package
    try:
        mode = os.stat(outer).st_mode
    except OSError:
        return None
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a device"


def preflight(
    root: Path, problems: Problems, limit: int | None = None, fresh: frozenset[str] = frozenset()
) -> LayerGraph:
    """Open the layer graph of `root` (see the module docstring); LayerError when the root layer
    does not parse or the estimate exceeds the budget.

    `fresh`: real paths of layers to read from disk as they are now, not as the registry holds
    them (a hot reload's saved files, before they are reloaded into the stage)."""
    budget = max_prims() if limit is None else limit
    root_layer = _open(str(root), problems, None, str(root) in fresh)
    assert root_layer is not None
    graph = LayerGraph(root_layer, {str(root): root_layer, root_layer.identifier: root_layer})
    if str(root) in fresh:
        graph.sources[id(root_layer)] = str(root)
    queue: deque[Any] = deque([root_layer])
    with progress.task(f"reading the layers of {root.name}", unit="layers") as task:  # shown when it takes a while
        while queue:
            layer = queue.popleft()
            task.advance(note=layer.identifier.rsplit("/", 1)[-1])
            for asset in layer.GetCompositionAssetDependencies():
                if not asset:
                    continue
                path = _absolute(layer, asset, graph)
                if path is None or path in graph.layers:
                    continue
                outer = path.split("[", 1)[0]
                if not os.path.lexists(outer) or Sdf.FileFormat.FindByExtension(outer) is None:
                    continue  # missing, or no format USD reads: USD reports it, without reading anything
                kind = file_kind(path)
                if kind is not None:
                    graph.layers[path] = _placeholder(path, graph)
                    problems.warn(f"{layer.identifier}: @{asset}@ is {kind}, not a file; it is left out")
                    continue
                opened = _open(path, problems, layer.identifier, path in fresh)
                if opened is not None and opened is not UNREADABLE and path in fresh:
                    graph.sources[id(opened)] = path
                if opened is UNREADABLE:
                    graph.layers[path] = _placeholder(path, graph)
                if opened is None or opened is UNREADABLE:
                    continue
                graph.layers[path] = opened
                graph.layers.setdefault(opened.identifier, opened)
                queue.append(opened)
    graph.prims = _Estimate(graph, budget).stage(root_layer)
    return graph


def _absolute(layer: Any, asset: str, graph: LayerGraph | None = None) -> str | None:
    """The identifier USD will open for `asset` written in `layer` (anchored, then resolved). A
    layer read fresh (anonymous: it anchors nothing) anchors at the file it was read from."""
    try:
        source = graph.sources.get(id(layer)) if graph is not None else None
        if source is not None and not os.path.isabs(asset):
            anchored = os.path.normpath(os.path.join(os.path.dirname(source), asset))
        else:
            anchored = layer.ComputeAbsolutePath(asset)
        resolved = str(Ar.GetResolver().Resolve(anchored))
    except (Tf.ErrorException, UnicodeDecodeError):
        return None
    return resolved or anchored


def _placeholder(path: str, graph: LayerGraph) -> Any:
    """An empty layer registered under identifier `path` (kept in `graph`), or None when its
    extension names no file format (USD cannot read such a file anyway)."""
    fmt = Sdf.FileFormat.FindByExtension(path.split("[", 1)[0])
    if fmt is None:
        return None
    layer = Sdf.Layer.New(fmt, path)
    graph.placeholders.append(layer)
    return layer


#: What :func:`_open` returns for a layer whose text is not UTF-8 (reported; to be left out).
UNREADABLE: Any = object()


def _open(path: str, problems: Problems, parent: str | None, fresh: bool = False) -> Any:
    """Sdf.Layer.FindOrOpen(path). When it fails: LayerError for the root (`parent` None), with
    the layer's own file, line and column; for another layer None (USD reports it when it
    composes), or UNREADABLE, reported here, when the text is not UTF-8 (USD's message about it
    could not be decoded)."""
    error: str | None = None
    with usd_log.capture() as captured:
        try:
            layer = Sdf.Layer.OpenAsAnonymous(path) if fresh else Sdf.Layer.FindOrOpen(path)
        except Tf.ErrorException as exc:
            layer, error = None, safe_text(exc)
    if layer is not None:
        return layer
    if error is None:  # no exception: what USD posted says why (an unknown format, say)
        error = "; ".join(p.message for p in captured.problems()) or "USD could not open it"
    file = Path(path.split("[", 1)[0])
    found = invalid_utf8(file) if file.suffix in (".usda", ".usd") else None
    line = None
    if found is not None:
        line, column, byte = found
        message = f"{file}:{line}:{column}: byte 0x{byte:02x} is not UTF-8 text; USD cannot read the layer"
    else:
        message, file, line = open_error(file, error)
    if parent is None:
        raise LayerError(message, file, line)
    if found is None:
        return None  # USD reports it again while composing, legibly
    # USD's own message about this layer could not be read: say it here, once, and keep USD from
    # reading the layer again.
    problems.error(f"{message} (used by {parent}); it is left out")
    return UNREADABLE


_SYNTAX = re.compile(r"'(?P<file>[^'\n]+?):(?P<line>\d+):(?P<column>\d+): (?P<message>[^\n]*)")
_TF_ERROR = re.compile(r"Error in '[^']*' at line \d+ in file [^\n]*? : '(?P<message>.*?)'\s*(?=Error in|$)", re.S)


def open_error(file: Path, text: str) -> tuple[str, Path, int | None]:
    """(message, file at fault, line) for the Tf error text of a failed open of layer `file`:
    ``FILE:LINE:COLUMN: USD syntax error on line LINE: ...`` for a syntax error."""
    syntax = _SYNTAX.search(text)
    if syntax:
        bad_file = Path(syntax["file"])
        line = int(syntax["line"])
        message = _clean(syntax["message"]).rstrip("'").strip()
        where = "" if bad_file == file else f" (in a layer of scene {file})"
        text = f"{bad_file}:{line}:{syntax['column']}: USD syntax error on line {line}: {message}{where}"
        return printable(text), bad_file, line
    details = [_clean(m["message"]) for m in _TF_ERROR.finditer(text)] or [_clean(text)]
    return printable(f"{file}: USD could not open the scene: {'; '.join(details)}"), file, None


def _clean(text: str) -> str:
    """USD's message without C++ namespaces and line breaks."""
    text = re.sub(r"pxrInternal_v\w+?__pxrReserved__::", "", text)
    text = text.replace("Sdf_TextFileFormatParser::", "")
    return " ".join(text.split())


class _Estimate:
    """The composed-prim estimate of the module docstring, memoised by (layer stack, prim path)."""

    def __init__(self, graph: LayerGraph, budget: int) -> None:
        self.graph = graph
        self.budget = budget
        self.memo: dict[tuple[str, str], int] = {}
        self.active: set[tuple[str, str]] = set()
        self.prototypes: set[tuple[str, str]] = set()
        self.stacks: dict[str, list[Any]] = {}

    def stage(self, root: Any) -> int:
        """The estimate for the stage of `root`; -1 when the hierarchy is too deep to walk here
        (USD composes it; the budget is then not checked)."""
        try:
            return self.size(root, Sdf.Path.absoluteRootPath)
        except RecursionError:
            return -1

    def stack(self, layer: Any) -> list[Any]:
        """`layer` and its sublayers, strongest first (those the graph opened)."""
        found = self.stacks.get(layer.identifier)
        if found is None:
            found = self.stacks[layer.identifier] = self._stack(layer)
        return found

    def _stack(self, layer: Any) -> list[Any]:
        out, seen, todo = [], set(), [layer]
        while todo:
            current = todo.pop(0)
            if current is None or current.identifier in seen:
                continue
            seen.add(current.identifier)
            out.append(current)
            for sub in current.subLayerPaths:
                path = _absolute(current, sub, self.graph)
                todo.append(self.graph.layers.get(path) if path else None)
        return out

    def target(self, layer: Any, asset: str, prim: Any) -> tuple[Any, Any] | None:
        """(layer, prim path) an arc to `asset` (empty: this layer stack) and `prim` reaches."""
        if asset:
            path = _absolute(layer, asset, self.graph)
            layer = self.graph.layers.get(path) if path else None
            if layer is None:
                return None
        if prim is None or prim.isEmpty:
            name = layer.defaultPrim
            if not name:
                return None
            prim = Sdf.Path.absoluteRootPath.AppendChild(name)
        return layer, prim

    def size(self, layer: Any, path: Any) -> int:
        key = (layer.identifier, str(path))
        if key in self.memo:
            return self.memo[key]
        if key in self.active:
            return 0  # a cycle: USD reports it
        self.active.add(key)
        count = 0 if path == Sdf.Path.absoluteRootPath else 1
        children: dict[str, None] = {}
        for member in self.stack(layer):
            spec = member.GetPrimAtPath(path) if path != Sdf.Path.absoluteRootPath else member.pseudoRoot
            if spec is None:
                continue
            for holder in self._holders(spec):
                children.update(dict.fromkeys(holder.nameChildren.keys()))
                count += self._arcs(member, holder, spec.instanceable if path != Sdf.Path.absoluteRootPath else False)
        for name in children:
            count += self.size(layer, path.AppendChild(name))
        self.active.discard(key)
        self.memo[key] = count
        if count > self.budget:
            raise LayerError(
                f"{self.graph.root.identifier}: the scene would compose more than {self.budget:,} prims "
                f"(at least {count:,} under {path} of {layer.identifier}: its references, payloads and "
                f"inherits multiply what they bring in); it is not opened. Set ${MAX_PRIMS_ENV} to allow more.",
                Path(self.graph.root.realPath or self.graph.root.identifier),
            )
        return count

    @staticmethod
    def _holders(spec: Any) -> list[Any]:
        """`spec` and the prim specs of its variants (each may hold children and arcs)."""
        out = [spec]
        for variant_set in spec.variantSets.values():
            for variant in variant_set.variants.values():
                if variant.primSpec is not None:
                    out.extend(_Estimate._holders(variant.primSpec))
        return out

    def _arcs(self, layer: Any, spec: Any, instanceable: bool) -> int:
        if spec.path == Sdf.Path.absoluteRootPath:
            return 0
        targets: list[tuple[Any, Any]] = []
        for item in (*spec.referenceList.GetAddedOrExplicitItems(), *spec.payloadList.GetAddedOrExplicitItems()):
            found = self.target(layer, item.assetPath, item.primPath)
            if found is not None:
                targets.append(found)
        for path in (*spec.inheritPathList.GetAddedOrExplicitItems(), *spec.specializesList.GetAddedOrExplicitItems()):
            targets.append((layer, path))
        count = 0
        for target_layer, target_path in targets:
            key = (target_layer.identifier, str(target_path))
            if instanceable:
                if key in self.prototypes:
                    continue
                self.prototypes.add(key)
            count += self.size(target_layer, target_path)
        return count
