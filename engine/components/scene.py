"""Identity of an entity: the USD prim it came from."""

from __future__ import annotations

from dataclasses import dataclass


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
