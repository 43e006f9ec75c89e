"""The script registry: script ids -> Script classes, from three places.

1. **The scene's folder**: each module ``<scene folder>/scripts/<id>.py`` is script ``<id>`` (the
   module name; modules whose name starts with ``_`` are helpers, not scripts). The module must
   define one public Script subclass (classes named ``_...`` do not count). The folder's modules
   are imported as one package, so ``from . import _helpers`` works; they are imported only when the
   folder is trusted (engine/scripts/trust.py).
2. **Installed packages**: every entry point in group ``speculum.scripts``; its name is the id,
   its object a Script subclass (``Bobbing = "my_pkg.bobbing:Bobbing"`` in pyproject.toml).
3. **The engine's built-ins** (engine/scripts/builtins.py): FlyCamera, Orbit, Rotator.

When two places give one id, the first in that order wins (a scene's own file shadows a package's
script of the same name, which shadows a built-in); :attr:`Registry.shadowed` lists those.

An id is a Python identifier (letters, digits and ``_``, not starting with a digit) — the
namespace element of ``engine:<id>:<param>`` — so it can never name a path: ``../evil``,
``/abs/path``, ``sub/mod`` and ``a.b`` are refused before any lookup. A scene-folder module that
is a symbolic link out of ``scripts/`` (or a ``scripts/`` that links out of the scene folder) is
refused too.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import sys
import types
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from engine.scripts.base import Script, parameters
from engine.scripts.params import Param, static_params

#: The entry-point group installed packages register their scripts in.
ENTRY_POINT_GROUP = "speculum.scripts"
#: The folder next to a scene whose modules are the scene's own scripts.
SCRIPTS_FOLDER = "scripts"

BUILTIN = "built-in"
PACKAGE = "package"
SCENE = "scene"


class ScriptLoadError(Exception):
    """A script whose class cannot be had: an import that raised, no or several classes, not trusted."""


class UntrustedError(ScriptLoadError):
    """A scene-folder script asked for while its folder is not trusted."""


def id_problem(script_id: str) -> str | None:
    """Why `script_id` is not a valid id (a sentence), or None when it is."""
    if not isinstance(script_id, str) or not script_id:
        return "an empty id"
    if script_id.isidentifier():
        return None
    if "/" in script_id or "\\" in script_id or script_id.startswith(("~", ".")) or ".." in script_id:
        return "a path, and script ids are names (letters, digits and _), never paths"
    return "not a name of letters, digits and _ (not starting with a digit)"


@dataclass(slots=True, eq=False)
class ScriptInfo:
    """One registered script.

    origin: ``built-in``, ``package`` or ``scene``. package: the distribution that registers it
    (packages only). file: the module file (scene scripts only). target: the ``module:Class`` it
    loads (for scene scripts, the module file's name until loaded).
    """

    id: str
    origin: str
    target: str
    package: str = ""
    file: Path | None = None
    _load: Callable[[], type[Script]] | None = None
    _cls: type[Script] | None = None
    _trusted: bool = True

    @property
    def label(self) -> str:
        """Where it comes from, for people: ``built-in``, ``package speculum-example-plugin``,
        ``scene folder``."""
        if self.origin == PACKAGE:
            return f"package {self.package}"
        return "scene folder" if self.origin == SCENE else BUILTIN

    @property
    def runs(self) -> bool:
        """Whether the registry will load it (scene scripts: only from a trusted folder)."""
        return self._trusted

    def load(self) -> type[Script]:
        """The Script class (imported on first use). Raises ScriptLoadError (UntrustedError for a
        scene script of an untrusted folder)."""
        if self._cls is not None:
            return self._cls
        if not self._trusted:
            raise UntrustedError(f"script {self.id!r} is in {self.file}, and that scene folder is not trusted")
        assert self._load is not None
        try:
            cls = self._load()
        except ScriptLoadError:
            raise
        except Exception as error:
            raise ScriptLoadError(f"importing {self.target} raised {type(error).__name__}: {error}") from error
        if not (isinstance(cls, type) and issubclass(cls, Script)):
            raise ScriptLoadError(f"{self.target} is {cls!r}, not a subclass of engine.Script")
        self._cls = cls
        return cls

    def params(self) -> dict[str, Param]:
        """Declared parameters. For a scene script of an untrusted folder they are read from its
        source without running it (literal defaults; inherited ones are not seen)."""
        if self._trusted or self._cls is not None:
            return parameters(self.load())
        assert self.file is not None
        try:
            _, found = static_params(self.file.read_text(encoding="utf-8"))
        except (OSError, SyntaxError, UnicodeDecodeError, ValueError):
            return {}
        return found


@dataclass(slots=True, eq=False)
class Registry:
    """Scripts by id for one scene folder (None: built-ins and packages only).

    trusted: whether the scene folder's scripts may be imported. problems: what was refused or
    inconsistent while registering (one sentence each; attach_scene_scripts logs them). shadowed:
    (winner, hidden) pairs of scripts registered under one id.
    """

    scene_dir: Path | None = None
    trusted: bool = False
    problems: list[str] = field(default_factory=list)
    shadowed: list[tuple[ScriptInfo, ScriptInfo]] = field(default_factory=list)
    _by_id: dict[str, ScriptInfo] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for info in [*self._scene_scripts(), *_package_scripts(self.problems), *_builtin_scripts()]:
            held = self._by_id.get(info.id)
            if held is None:
                self._by_id[info.id] = info
            else:
                self.shadowed.append((held, info))

    @property
    def scripts_dir(self) -> Path | None:
        return None if self.scene_dir is None else self.scene_dir / SCRIPTS_FOLDER

    def get(self, script_id: str) -> ScriptInfo | None:
        """The script registered as `script_id`, or None (also for ids that are not valid)."""
        return self._by_id.get(script_id) if id_problem(script_id) is None else None

    def __iter__(self) -> Iterator[ScriptInfo]:
        """Every script: the scene's, then packages', then built-ins, each sorted by id."""
        rank = {SCENE: 0, PACKAGE: 1, BUILTIN: 2}
        return iter(sorted(self._by_id.values(), key=lambda i: (rank[i.origin], i.id.lower())))

    def ids(self) -> list[str]:
        return [info.id for info in self]

    # -- the scene folder ---------------------------------------------------------------------

    def _scene_scripts(self) -> list[ScriptInfo]:
        folder = self.scripts_dir
        if folder is None or not folder.is_dir():
            return []
        assert self.scene_dir is not None
        root = self.scene_dir.resolve()
        real = folder.resolve()
        if not real.is_relative_to(root):
            self.problems.append(f"{folder} links outside the scene folder {root} (to {real}); its scripts are refused")
            return []
        out = []
        for file in sorted(folder.glob("*.py")):
            name = file.stem
            if name.startswith("_"):
                continue
            problem = id_problem(name)
            if problem is not None:
                self.problems.append(f"{file}: {name!r} is {problem}; not a script (rename the file)")
                continue
            if not file.resolve().is_relative_to(real):
                self.problems.append(f"{file} links outside {folder} (to {file.resolve()}); refused")
                continue
            package = _scene_package_name(real)
            out.append(
                ScriptInfo(
                    id=name,
                    origin=SCENE,
                    target=f"{SCRIPTS_FOLDER}/{file.name}",
                    file=file,
                    _load=_scene_loader(package, real, name, file),
                    _trusted=self.trusted,
                )
            )
        return out


def _scene_package_name(folder: Path) -> str:
    """A module name for scene folder `folder`'s scripts package, unique per folder."""
    return "_speculum_scene_" + hashlib.sha1(str(folder).encode()).hexdigest()[:12]


def _scene_loader(package: str, folder: Path, name: str, file: Path) -> Callable[[], type[Script]]:
    def load() -> type[Script]:
        if package not in sys.modules:
            module = types.ModuleType(package, f"scripts of the scene folder {folder.parent}")
            module.__path__ = [str(folder)]
            sys.modules[package] = module
        module = importlib.import_module(f"{package}.{name}")
        classes = [
            v
            for k, v in vars(module).items()
            if isinstance(v, type) and issubclass(v, Script) and v.__module__ == module.__name__
            and not k.startswith("_")
        ]
        if len(classes) != 1:
            found = ", ".join(c.__name__ for c in classes) or "none"
            raise ScriptLoadError(
                f"{file} must define one public Script subclass, and defines {found} "
                "(name helper classes with a leading _)"
            )
        return classes[0]

    return load


# -- installed packages and built-ins -------------------------------------------------------------


def _package_scripts(problems: list[str]) -> list[ScriptInfo]:
    out: list[ScriptInfo] = []
    seen: dict[str, str] = {}
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = ep.dist.name if ep.dist is not None else "?"
        problem = id_problem(ep.name)
        if problem is not None:
            problems.append(f"package {dist}: entry point {ep.name!r} = {ep.value!r}: the id is {problem}; skipped")
            continue
        if ep.name in seen:
            if seen[ep.name] != ep.value:
                problems.append(
                    f"package {dist}: script id {ep.name!r} = {ep.value!r} is registered already as "
                    f"{seen[ep.name]!r}; the first one is used"
                )
            continue  # the same distribution found twice on sys.path
        seen[ep.name] = ep.value
        out.append(ScriptInfo(id=ep.name, origin=PACKAGE, target=ep.value, package=dist, _load=ep.load))
    return out


def _builtin_scripts() -> list[ScriptInfo]:
    from engine.scripts.builtins import BUILTINS

    return [
        ScriptInfo(id=i, origin=BUILTIN, target=f"{cls.__module__}:{cls.__qualname__}", _cls=cls)
        for i, cls in BUILTINS.items()
    ]
