"""Which scene folders may run their own scripts: ``--trust``, or the user's trusted-paths list.

Scripts from installed packages and the engine's built-ins always run: installing a package is
already trusting its code. A scene's own ``scripts/`` folder is code that came with a file, so it
runs only when the scene's folder is trusted (Blender's "Trusted Paths"): ``--trust`` on the
command line for one run, or a ``trusted`` list in the user's config file::

    # <config dir>/config.toml
    trusted = ["/home/me/projects/game", "~/scenes"]

A trusted folder trusts the folders below it. Paths are compared after resolving ``~`` and
symbolic links; relative entries are ignored with a warning. The config dir is platformdirs'
user config dir for ``speculum`` (``~/.config/speculum`` on Linux), or ``$SPECULUM_CONFIG_DIR``
when set (tests point it elsewhere).

This is not a sandbox: a trusted script is ordinary Python with every power of the process.
"""

from __future__ import annotations

import json
import logging
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import platformdirs

log = logging.getLogger(__name__)

#: Environment variable naming the config folder instead of platformdirs' user config dir.
CONFIG_ENV = "SPECULUM_CONFIG_DIR"
CONFIG_NAME = "config.toml"


def config_dir() -> Path:
    """The folder of the user's config file (``$SPECULUM_CONFIG_DIR``, else platformdirs')."""
    override = os.environ.get(CONFIG_ENV)
    if override:
        return Path(override).expanduser()
    return Path(platformdirs.user_config_dir("speculum", appauthor=False))


def config_file() -> Path:
    """The user's config file (it need not exist)."""
    return config_dir() / CONFIG_NAME


@dataclass(slots=True)
class TrustedPaths:
    """The trusted folders of one config file. problems: what was wrong with it (one line each)."""

    file: Path
    folders: list[Path] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    def covering(self, folder: Path) -> Path | None:
        """The trusted folder that `folder` is (or is inside), or None."""
        resolved = folder.expanduser().resolve()
        for trusted in self.folders:
            if resolved == trusted or resolved.is_relative_to(trusted):
                return trusted
        return None


def read_trusted(file: Path | None = None) -> TrustedPaths:
    """The ``trusted`` list of `file` (default :func:`config_file`); a missing file trusts nothing.

    A file that does not parse, or entries that are not absolute path strings, trust nothing for
    that file or entry and are reported in ``problems`` (and logged as warnings).
    """
    file = config_file() if file is None else file
    out = TrustedPaths(file)
    if not file.is_file():
        return out
    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        out.problems.append(f"{file}: cannot be read as TOML ({error}); no folder is trusted from it")
    else:
        entries = data.get("trusted", [])
        if not isinstance(entries, list):
            out.problems.append(f"{file}: `trusted` must be a list of folder paths; ignored")
            entries = []
        for entry in entries:
            if not isinstance(entry, str) or not entry:
                out.problems.append(f"{file}: trusted entry {entry!r} is not a path string; ignored")
                continue
            path = Path(entry).expanduser()
            if not path.is_absolute():
                out.problems.append(f"{file}: trusted entry {entry!r} is not an absolute path; ignored")
                continue
            out.folders.append(path.resolve())
    for problem in out.problems:
        log.warning("%s", problem)
    return out


@dataclass(frozen=True, slots=True)
class Trust:
    """Whether a scene folder's scripts run, and why. reason: ``--trust``, ``trusted in FILE
    (FOLDER)``, or empty when not trusted."""

    folder: Path | None
    trusted: bool
    reason: str = ""


def decide(folder: Path | None, *, trust: bool = False, config: Path | None = None) -> Trust:
    """Trust of scene folder `folder`: `trust` (``--trust``) grants it, else the config file does."""
    if folder is None:
        return Trust(None, False)
    if trust:
        return Trust(folder, True, "--trust")
    paths = read_trusted(config)
    covering = paths.covering(folder)
    if covering is not None:
        return Trust(folder, True, f"trusted in {paths.file} ({covering})")
    return Trust(folder, False)


def how_to_trust(folder: Path) -> str:
    """The sentence that tells a user how to let `folder`'s scripts run."""
    return (
        f"to run them, pass --trust, or add {json.dumps(str(folder.resolve()))} to "
        f"`trusted = [...]` in {config_file()} "
        "(trust is not a sandbox: only trust scenes whose scripts you would run yourself)"
    )
