"""Identity of an entity: the USD prim it came from."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(slots=True)
class Prim:
    """The prim an entity was made from.

    path: absolute USD prim path (``/World/Ball``), the entity's stable key across reloads.
    name: the prim's name (last path element).
    type_name: the prim's schema type as USD spells it (``Mesh``, ``Xform``, ``Camera``...).
    """

    path: str
    name: str
    type_name: str = ""


@dataclass(slots=True)
class ScriptSpec:
    """The scripts a prim names, as authored, before they are resolved and made.

    ids: script ids in the order authored (``engine:scripts``, or Blender's
    ``userProperties:engine:scripts``). params: script id -> parameter name -> (the attribute's
    full name, its value as USD gives it), from ``engine:<id>:<param>``; the registry checks them
    against the script's declared parameters (a wrong type or an unknown name warns, naming both).
    """

    ids: list[str] = field(default_factory=list)
    params: dict[str, dict[str, tuple[str, Any]]] = field(default_factory=dict)
