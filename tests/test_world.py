"""World: its own esper context, the prim-path index, destruction of subtrees."""

from __future__ import annotations

import esper
import pytest

from engine.components import Camera, MeshRenderer, Prim, Transform
from engine.world import World


def test_two_worlds_never_see_each_other() -> None:
    a, b = World("a"), World("b")
    ea = a.spawn("/Only/In/A", MeshRenderer("m"))
    b.spawn("/Only/In/B", Camera())
    b.spawn("/Also/In/B", Camera())
    assert [p.path for _, p in a.get_component(Prim)] == ["/Only/In/A"]
    assert sorted(p.path for _, p in b.get_component(Prim)) == ["/Also/In/B", "/Only/In/B"]
    assert a.get_component(Camera) == []
    assert b.get_component(MeshRenderer) == []
    assert a.entity("/Only/In/B") is None and b.entity("/Only/In/A") is None
    assert a.has_component(ea, MeshRenderer)
    a.close()
    b.close()


def test_nothing_lands_in_esper_default_context() -> None:
    w = World()
    w.spawn("/X", Camera())
    esper.switch_world("default")
    assert esper.get_component(Prim) == []
    assert w.get_component(Camera)  # switching back is the World's job
    w.close()


def test_prim_path_index_and_duplicates() -> None:
    w = World()
    root = w.spawn("/Root")
    child = w.spawn("/Root/Child", parent=root)
    assert w.entity("/Root") == root and w.entity("/Root/Child") == child
    assert w.path_of(child) == "/Root/Child"
    assert w.component(child, Prim).name == "Child"
    assert w.component(child, Transform).parent == root
    with pytest.raises(ValueError, match="/Root/Child"):
        w.spawn("/Root/Child")
    w.close()


def test_destroy_removes_subtree_children_first_and_frees_rows() -> None:
    w = World()
    root = w.spawn("/R")
    a = w.spawn("/R/A", parent=root)
    b = w.spawn("/R/A/B", parent=a)
    keep = w.spawn("/K")
    seen: list[str] = []
    w.destroy_hooks.append(lambda world, e: seen.append(world.path_of(e)))
    w.destroy(a)
    assert seen == ["/R/A/B", "/R/A"]
    assert w.entity("/R/A") is None and w.entity("/R/A/B") is None
    assert a not in w and b not in w and keep in w and root in w
    rows_before = w.transforms.count
    w.spawn("/R/New", parent=root)  # reuses a freed row
    assert w.transforms.count == rows_before
    w.close()
    assert len(w) == 0


def test_close_runs_destroy_hooks_for_every_entity() -> None:
    w = World()
    r = w.spawn("/R")
    w.spawn("/R/C", parent=r)
    w.spawn("/S")
    seen: list[str] = []
    w.destroy_hooks.append(lambda world, e: seen.append(world.path_of(e)))
    w.close()
    assert sorted(seen) == ["/R", "/R/C", "/S"]
    assert seen.index("/R/C") < seen.index("/R")
