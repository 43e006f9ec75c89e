"""Where the engine's shipped files are: the shaders folder and the built-in scenes.

shaders/ and scenes/ sit at the top of the repository and are mapped into the installed package as
``engine._shaders`` and ``engine._scenes`` (pyproject.toml), so both a checkout and a plain
``pip install .`` find them through importlib.resources.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parents[1]


def _package_dir(package: str, folder: str) -> Path:
    try:
        return Path(str(importlib.resources.files(package)))
    except ModuleNotFoundError:  # a checkout on sys.path but not pip-installed: no package mapping
        return _CHECKOUT / folder


def shaders_dir() -> Path:
    """The folder holding the GLSL sources (one folder per pass, plus common/)."""
    return _package_dir("engine._shaders", "shaders")


def scenes_dir() -> Path:
    """The folder holding the built-in scenes and their assets."""
    return _package_dir("engine._scenes", "scenes")


def demo_scene() -> Path:
    """The scene that `speculum render` and `speculum play` open when given none."""
    return scenes_dir() / "shaderballs.usda"
