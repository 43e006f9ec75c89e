"""TransformSystem against pxr Gf and pyglm, and its promise to touch only what changed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf
from pyglm import glm

from engine.components import Transform
from engine.systems.transform import TransformSystem, flush
from engine.world import World


def gf_local(t: Transform) -> Gf.Matrix4d:
    """T * R * S in Gf (row vectors: p' = p * S * R * T)."""
    q = t.rotation
    m = Gf.Matrix4d().SetScale(Gf.Vec3d(*t.scale))
    m = m * Gf.Matrix4d().SetRotate(Gf.Quatd(q.w, q.x, q.y, q.z))
    return m * Gf.Matrix4d().SetTranslate(Gf.Vec3d(*t.translation))


def gf_world(w: World, e: int) -> np.ndarray:
    """World matrix by walking up the parents in Gf; returned in column-vector convention."""
    m = Gf.Matrix4d(1.0)
    while e is not None:
        t = w.component(e, Transform)
        m = m * gf_local(t)
        e = t.parent
    return np.array(m).T


def glm_world(w: World, e: int) -> np.ndarray:
    t = w.component(e, Transform)
    local = glm.translate(t.translation) * glm.mat4_cast(t.rotation) * glm.scale(t.scale)
    return np.array(local) if t.parent is None else glm_world(w, t.parent) @ np.array(local)


def random_chain(w: World, depth: int, rng: np.random.Generator, prefix: str = "/c") -> list[int]:
    entities: list[int] = []
    parent = None
    path = ""
    for d in range(depth):
        path += f"{prefix}{d}"
        axis = glm.normalize(glm.vec3(*rng.normal(size=3)))
        parent = w.spawn(
            path,
            parent=parent,
            translation=rng.uniform(-3, 3, 3),
            rotation=glm.angleAxis(float(rng.uniform(0, 2 * math.pi)), axis),
            scale=rng.uniform(0.3, 2.5, 3),  # non-uniform
        )
        entities.append(parent)
    return entities


def assert_matches_references(w: World, entities: list[int]) -> None:
    for e in entities:
        got = w.component(e, Transform).world_matrix
        ref = gf_world(w, e)
        scale = max(1.0, float(np.abs(ref).max()))
        np.testing.assert_allclose(got, ref, atol=2e-5 * scale, err_msg=w.path_of(e))
        np.testing.assert_allclose(got, glm_world(w, e), atol=2e-5 * scale)


def test_depth_six_non_uniform_scale_matches_gf_and_glm() -> None:
    w = World()
    chain = random_chain(w, 6, np.random.default_rng(7))
    TransformSystem().process(w, 0.0)
    assert_matches_references(w, chain)
    w.close()


def test_known_values() -> None:
    w = World()
    root = w.spawn("/r", translation=(1, 0, 0), rotation=glm.angleAxis(math.pi / 2, glm.vec3(0, 0, 1)))
    child = w.spawn("/r/c", parent=root, translation=(2, 0, 0), scale=(1, 3, 1))
    flush(w.transforms)
    # The child's origin: rotate (2, 0, 0) by 90 degrees about Z -> (0, 2, 0), then move by (1, 0, 0).
    np.testing.assert_allclose(w.component(child, Transform).world_position, (1, 2, 0), atol=1e-6)
    # Its local Y axis (scaled by 3) ends up along world -X.
    np.testing.assert_allclose(w.component(child, Transform).world_matrix[:3, 1], (-3, 0, 0), atol=1e-6)
    w.close()


def test_change_recomputes_entity_and_descendants_only() -> None:
    w = World()
    rng = np.random.default_rng(3)
    a = random_chain(w, 5, rng, "/a")
    b = random_chain(w, 5, rng, "/b")
    store = w.transforms
    flush(store)
    before_b = [w.component(e, Transform).world_matrix for e in b]

    w.component(a[2], Transform).translation = glm.vec3(0.5, -1.0, 2.0)
    flush(store)
    updated = {int(store.entity[r]) for r in store.last_updated}
    assert updated == set(a[2:])  # the changed entity and its descendants, nothing else
    assert_matches_references(w, a)
    for e, m in zip(b, before_b, strict=True):
        np.testing.assert_array_equal(w.component(e, Transform).world_matrix, m)

    # A frame with nothing dirty touches nothing.
    version = store.version
    flush(store)
    assert store.last_updated.size == 0 and store.version == version
    w.close()


def test_reparenting_keeps_local_and_follows_new_parent() -> None:
    w = World()
    rng = np.random.default_rng(11)
    a = random_chain(w, 3, rng, "/a")
    b = random_chain(w, 5, rng, "/b")
    flush(w.transforms)
    moved = b[2]
    local_before = w.component(moved, Transform).translation
    w.component(moved, Transform).parent = a[-1]
    flush(w.transforms)
    assert w.component(moved, Transform).parent == a[-1]
    assert w.component(moved, Transform).translation == local_before
    updated = {int(w.transforms.entity[r]) for r in w.transforms.last_updated}
    assert updated == set(b[2:])
    assert_matches_references(w, a + b)
    # To a root, and back under its own descendant is refused.
    w.component(moved, Transform).parent = None
    flush(w.transforms)
    assert_matches_references(w, b)
    with pytest.raises(ValueError, match="descendant"):
        w.component(moved, Transform).parent = b[4]
    w.close()


def test_many_entities_random_forest_matches_glm() -> None:
    w = World()
    rng = np.random.default_rng(5)
    entities: list[int] = []
    for i in range(400):
        parent = entities[int(rng.integers(len(entities)))] if entities and rng.random() < 0.8 else None
        entities.append(
            w.spawn(
                f"/n{i}",
                parent=parent,
                translation=rng.uniform(-1, 1, 3),
                rotation=glm.angleAxis(float(rng.uniform(0, 6)), glm.normalize(glm.vec3(*rng.normal(size=3)))),
                scale=rng.uniform(0.8, 1.25, 3),
            )
        )
    flush(w.transforms)
    for e in entities[::7]:
        ref = glm_world(w, e)
        np.testing.assert_allclose(w.component(e, Transform).world_matrix, ref, atol=1e-4 * max(1, np.abs(ref).max()))
    w.close()


def test_rotation_is_normalised_and_zero_refused() -> None:
    w = World()
    e = w.spawn("/e", rotation=(2.0, 0.0, 0.0, 0.0))
    assert w.component(e, Transform).rotation == glm.quat(1, 0, 0, 0)
    with pytest.raises(ValueError, match="normalised"):
        w.component(e, Transform).rotation = (0, 0, 0, 0)
    w.close()
