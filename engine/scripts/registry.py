"""The script registry: script ids -> Script classes, from three places.

1. **The scene's folder**: each module ``<scene folder>/scripts/<id>.py`` is script ``<id>`` (the
   module name; modules whose name starts with ``_`` are helpers, not scripts). The module must
   define one public Script subclass (classes named ``_...`` do not count). The folder's modules
   are imported as one package, so ``from . import _helpers`` works; they are imported only when the
   folder is trusted (engine/scripts/trust.py).
2. **Installed packages**: every entry point in group ``speculum.scripts``; its name is the id,
   its object a Script subclass (``Bobbing = "my_pkg.bobbing:Bobbing"`` in pyproject.toml).
3. **The engine's built-ins** (engine/scripts/builtins.py): FlyCamera, Orbit, Rotator.

Array systems and the columnar components they run over (engine/systems/arrays.py,
engine/components/columns.py) are registered from the same three places: a scene-folder module
whose public classes subclass ``ArraySystem`` or ``Columnar`` (and no ``Script``) registers each
by its class name (read from the source, so listing never imports an untrusted folder); the
entry-point group ``speculum.systems`` names ArraySystem or Columnar classes (loaded when the
registry is made: package code is trusted), a system's query registering its columnar types too;
and the built-ins (engine/systems/spin.py: Spinner over Spin). A columnar type's id is named in
``engine:scripts`` like a script's (its fields are its parameters); systems are not named, they
run where entities have their columns (:meth:`Registry.systems`).

When two places give one id, the first in that order wins (a scene's own file shadows a package's
script of the same name, which shadows a built-in); :attr:`Registry.shadowed` lists those.

An id is a Python identifier (letters, digits and ``_``, not starting with a digit) — the
namespace element of ``engine:<id>:<param>`` — so it can never name a path: ``../evil``,
``/abs/path``, ``sub/mod`` and ``a.b`` are refused before any lookup. A scene-folder module that
is a symbolic link out of ``scripts/`` (or a ``scripts/`` that links out of the scene folder) is
refused too.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.metadata
import sys
import types
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.scripts.base import Script, parameters
from engine.scripts.params import Param, static_params

#: The entry-point group installed packages register their scripts in.
ENTRY_POINT_GROUP = "speculum.scripts"
#: The entry-point group installed packages register their array systems and columnar types in.
SYSTEMS_ENTRY_POINT_GROUP = "speculum.systems"
#: The folder next to a scene whose modules are the scene's own scripts.
SCRIPTS_FOLDER = "scripts"

BUILTIN = "built-in"
PACKAGE = "package"
SCENE = "scene"

#: What a ScriptInfo registers: a Script class, a Columnar type, or an ArraySystem class.
SCRIPT = "script"
COLUMN = "column"
SYSTEM = "system"
_BASES = {SCRIPT: "engine.Script", COLUMN: "engine.components.columns.Columnar",
          SYSTEM: "engine.systems.arrays.ArraySystem"}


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
    """One registered script (or columnar type, or array system: `kind`).

    origin: ``built-in``, ``package`` or ``scene``. package: the distribution that registers it
    (packages only). file: the module file (scene scripts only). target: the ``module:Class`` it
    loads (for scene scripts, the module file's name until loaded). kind: ``script``, ``column``
    or ``system``; class_name: the class a scene-folder column or system is in its module.
    """

    id: str
    origin: str
    target: str
    package: str = ""
    file: Path | None = None
    _load: Callable[[], Any] | None = None
    _cls: type[Any] | None = None
    _trusted: bool = True
    kind: str = SCRIPT
    class_name: str = ""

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

    def load(self) -> type[Any]:
        """The Script class (the Columnar or ArraySystem class for those kinds; imported on first
        use). Raises ScriptLoadError (UntrustedError for a scene script of an untrusted folder)."""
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
        if not (isinstance(cls, type) and issubclass(cls, _base(self.kind))):
            raise ScriptLoadError(f"{self.target} is {cls!r}, not a subclass of {_BASES[self.kind]}")
        self._cls = cls
        return cls

    def params(self) -> dict[str, Param]:
        """Declared parameters. For a scene script of an untrusted folder they are read from its
        source without running it (literal defaults; inherited ones are not seen)."""
        if self._trusted or self._cls is not None:
            if self.kind == SYSTEM:
                return {}
            if self.kind == COLUMN:
                from engine.components.columns import column_fields

                return {name: f.param for name, f in column_fields(self.load()).items()}
            return parameters(self.load())
        assert self.file is not None
        try:
            _, found = static_params(self.file.read_text(encoding="utf-8"), self.class_name or None)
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
    _systems: dict[str, ScriptInfo] = field(default_factory=dict)

    def __post_init__(self) -> None:
        found = [*self._scene_scripts(), *_package_scripts(self.problems), *_package_systems(self.problems),
                 *_builtin_scripts(), *_builtin_systems()]
        for info in found:
            table = self._systems if info.kind == SYSTEM else self._by_id
            held = table.get(info.id)
            if held is None:
                table[info.id] = info
            elif held._cls is None or held._cls is not info._cls:  # not one type named twice
                self.shadowed.append((held, info))

    def systems(self) -> list[ScriptInfo]:
        """The array systems (kind ``system``): the scene folder's, then packages', then built-ins."""
        rank = {SCENE: 0, PACKAGE: 1, BUILTIN: 2}
        return sorted(self._systems.values(), key=lambda i: (rank[i.origin], i.id.lower()))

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
            classes = _array_classes(file)
            if classes:  # a module of array systems and columnar types: each class is one id
                for class_name, kind in classes:
                    if problem := id_problem(class_name):
                        self.problems.append(f"{file}: class {class_name!r} is {problem}; not registered")
                        continue
                    out.append(
                        ScriptInfo(
                            id=class_name,
                            origin=SCENE,
                            target=f"{SCRIPTS_FOLDER}/{file.name}:{class_name}",
                            file=file,
                            _load=_scene_class_loader(package, real, name, class_name),
                            _trusted=self.trusted,
                            kind=kind,
                            class_name=class_name,
                        )
                    )
                continue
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


def _import_scene_module(package: str, folder: Path, name: str) -> types.ModuleType:
    if package not in sys.modules:
        module = types.ModuleType(package, f"scripts of the scene folder {folder.parent}")
        module.__path__ = [str(folder)]
        sys.modules[package] = module
    return importlib.import_module(f"{package}.{name}")


def _scene_class_loader(package: str, folder: Path, name: str, class_name: str) -> Callable[[], Any]:
    def load() -> Any:
        return getattr(_import_scene_module(package, folder, name), class_name)

    return load


def _array_classes(file: Path) -> list[tuple[str, str]]:
    """(class name, kind) of the public top-level ArraySystem and Columnar subclasses that `file`
    defines, read from its source without running it; [] when it defines a Script (or none of
    them, or does not parse): then it is a script module."""
    try:
        tree = ast.parse(file.read_text(encoding="utf-8"))
    except (OSError, SyntaxError, UnicodeDecodeError, ValueError):
        return []
    out: list[tuple[str, str]] = []
    for node in tree.body:
        if not isinstance(node, ast.ClassDef) or node.name.startswith("_"):
            continue
        bases = [ast.unparse(b).split(".")[-1] for b in node.bases]
        if any(b.endswith("Script") for b in bases):
            return []
        if "ArraySystem" in bases:
            out.append((node.name, SYSTEM))
        elif "Columnar" in bases:
            out.append((node.name, COLUMN))
    return out


def _base(kind: str) -> type:
    if kind == COLUMN:
        from engine.components.columns import Columnar

        return Columnar
    if kind == SYSTEM:
        from engine.systems.arrays import ArraySystem

        return ArraySystem
    return Script


def _scene_loader(package: str, folder: Path, name: str, file: Path) -> Callable[[], type[Script]]:
    def load() -> type[Script]:
        module = _import_scene_module(package, folder, name)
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


def _package_systems(problems: list[str]) -> list[ScriptInfo]:
    """The array systems and columnar types of group ``speculum.systems`` (loaded now: a system's
    query names its columnar types, which scenes name by id)."""
    from engine.components.columns import Columnar, column_id
    from engine.systems.arrays import ArraySystem

    out: list[ScriptInfo] = []
    seen: set[str] = set()
    for ep in importlib.metadata.entry_points(group=SYSTEMS_ENTRY_POINT_GROUP):
        dist = ep.dist.name if ep.dist is not None else "?"
        where = f"package {dist}: entry point {ep.name!r} = {ep.value!r}"
        if problem := id_problem(ep.name):
            problems.append(f"{where}: the id is {problem}; skipped")
            continue
        if ep.name in seen:
            continue  # the same distribution found twice on sys.path
        seen.add(ep.name)
        try:
            cls = ep.load()
        except Exception as error:
            problems.append(f"{where}: importing it raised {type(error).__name__}: {error}; skipped")
            continue
        if isinstance(cls, type) and issubclass(cls, ArraySystem):
            out.append(ScriptInfo(id=ep.name, origin=PACKAGE, target=ep.value, package=dist, _cls=cls, kind=SYSTEM))
            out.extend(
                ScriptInfo(id=column_id(t), origin=PACKAGE, target=f"{t.__module__}:{t.__qualname__}",
                           package=dist, _cls=t, kind=COLUMN)
                for t in cls.query if isinstance(t, type) and issubclass(t, Columnar)
            )
        elif isinstance(cls, type) and issubclass(cls, Columnar):
            out.append(ScriptInfo(id=ep.name, origin=PACKAGE, target=ep.value, package=dist, _cls=cls, kind=COLUMN))
        else:
            problems.append(f"{where} is {cls!r}, neither an ArraySystem nor a Columnar class; skipped")
    # A column both listed and named by a system's query is one type: keep its first entry.
    unique: dict[tuple[str, str], ScriptInfo] = {}
    for info in out:
        held = unique.setdefault((info.kind, info.id), info)
        if held is not info and held._cls is not info._cls:
            problems.append(
                f"package {info.package}: {info.kind} id {info.id!r} ({info.target}) is registered already as "
                f"{held.target!r}; the first one is used"
            )
    return list(unique.values())


def _builtin_systems() -> list[ScriptInfo]:
    from engine.components.columns import Columnar, column_id
    from engine.systems.spin import BUILTIN_SYSTEMS

    out: list[ScriptInfo] = []
    for i, cls in BUILTIN_SYSTEMS.items():
        out.append(ScriptInfo(id=i, origin=BUILTIN, target=f"{cls.__module__}:{cls.__qualname__}", _cls=cls,
                              kind=SYSTEM))
        for t in cls.query:
            if isinstance(t, type) and issubclass(t, Columnar):
                out.append(ScriptInfo(id=column_id(t), origin=BUILTIN, target=f"{t.__module__}:{t.__qualname__}",
                                      _cls=t, kind=COLUMN))
    return out


def _builtin_scripts() -> list[ScriptInfo]:
    from engine.scripts.builtins import BUILTINS

    return [
        ScriptInfo(id=i, origin=BUILTIN, target=f"{cls.__module__}:{cls.__qualname__}", _cls=cls)
        for i, cls in BUILTINS.items()
    ]
