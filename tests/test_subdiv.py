"""Subdivision surfaces (engine/scene/subdiv.py, and their reading in engine/scene/mesh.py): facts of
Catmull-Clark, Loop and bilinear refinement that can be checked independently of the code."""

from __future__ import annotations

import logging
import math

import moderngl
import numpy as np
import pytest
from pxr import Sdf, UsdGeom
from render_helpers import camera_world, render_world
from usd_helpers import add_mesh, new_stage

from engine.components import MeshRenderer
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.scene import load_scene, subdiv
from engine.scene.mesh import read_mesh, refined_vertices
from engine.scene.problems import Problems
from engine.scene.report import build_report
from engine.scene.subdiv import INFINITE, Refiner, RefinerCache, Sharpness, default_level, read_sharpness
from engine.world import World

# The cube [-1, 1]^3, faces counter-clockwise seen from outside.
CUBE_POINTS = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])


def _v(x: int, y: int, z: int) -> int:
    return (x > 0) * 4 + (y > 0) * 2 + (z > 0)


CUBE_FACES = np.array([
    [_v(-1, -1, -1), _v(-1, 1, -1), _v(1, 1, -1), _v(1, -1, -1)],  # -z
    [_v(-1, -1, 1), _v(1, -1, 1), _v(1, 1, 1), _v(-1, 1, 1)],  # +z
    [_v(-1, -1, -1), _v(1, -1, -1), _v(1, -1, 1), _v(-1, -1, 1)],  # -y
    [_v(-1, 1, -1), _v(-1, 1, 1), _v(1, 1, 1), _v(1, 1, -1)],  # +y
    [_v(-1, -1, -1), _v(-1, -1, 1), _v(-1, 1, 1), _v(-1, 1, -1)],  # -x
    [_v(1, -1, -1), _v(1, 1, -1), _v(1, 1, 1), _v(1, -1, 1)],  # +x
])
CUBE_COUNTS = np.full(6, 4)
CUBE_EDGES = np.array([[f[k], f[(k + 1) % 4]] for f in CUBE_FACES for k in range(4)])


def cube(level: int, sharpness: Sharpness | None = None, scheme: str = "catmullClark") -> Refiner:
    return Refiner(CUBE_COUNTS, CUBE_FACES.ravel(), 8, scheme, level, sharpness)


def grid(n: int, z=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, counts, indices) of an n x n grid of unit quads in the XY plane, facing +Z."""
    ij = np.stack(np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij"), -1).reshape(-1, 2)
    points = np.concatenate([ij.astype(float), np.zeros((len(ij), 1))], axis=1)
    if z is not None:
        points[:, 2] = z(points[:, 0], points[:, 1])
    base = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    quads = np.stack([base, base + n + 1, base + n + 2, base + 1], axis=1)
    return points, np.full(n * n, 4), quads.ravel()


def icosahedron() -> tuple[np.ndarray, np.ndarray]:
    t = (1 + 5**0.5) / 2
    points = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
                       [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float)
    faces = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                      [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
                      [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return points, faces


# -- Catmull-Clark limit positions ----------------------------------------------------------------


@pytest.mark.parametrize("level", [1, 2, 3, 4])
def test_cube_corner_goes_to_its_known_limit_point(level):
    # Halstead et al. 1993: the limit of a valence-n vertex V of a quad mesh is
    # (n^2 V + 4 sum e_j + sum d_j) / (n (n + 5)). At the cube corner (1, 1, 1), n = 3, the edge
    # neighbours sum to (1, 1, 1) and the three diagonals to (-1, -1, -1): (9 + 4 - 1) / 24 = 1/2.
    limit, _ = cube(level).refine_points(CUBE_POINTS)
    np.testing.assert_allclose(limit[:8], CUBE_POINTS * 0.5, atol=1e-12)
    # and the cube is symmetric: every face centre lands at the same distance
    centres = limit[8:14]
    np.testing.assert_allclose(np.abs(centres).max(axis=1), np.abs(centres).max(), atol=1e-12)


def test_limit_points_lie_on_the_limit_surface_at_every_level():
    # A vertex of level L is still a vertex of level L+1 (same index): both limit positions are the
    # same point of the one limit surface. Irregular: a cube with jittered points, plus an n-gon mesh.
    rng = np.random.default_rng(7)
    points = CUBE_POINTS + rng.normal(0.0, 0.2, CUBE_POINTS.shape)
    for level in (1, 2, 3):
        a, _ = cube(level).refine_points(points)
        b, _ = cube(level + 1).refine_points(points)
        np.testing.assert_allclose(b[: len(a)], a, atol=1e-12)
    # a pentagon and two triangles, with an open boundary (edgeAndCorner)
    pts = np.array([[0, 0, 0], [2, 0, 0.3], [3, 1.5, 0], [1.5, 3, 0.5], [-0.5, 1.5, 0], [4, 3, 0.2], [3, 4, 1.0]])
    counts, idx = np.array([5, 3, 3]), np.array([0, 1, 2, 3, 4, 2, 5, 3, 3, 5, 6])
    for level in (1, 2, 3):
        a, _ = Refiner(counts, idx, len(pts), "catmullClark", level).refine_points(pts)
        b, _ = Refiner(counts, idx, len(pts), "catmullClark", level + 1).refine_points(pts)
        np.testing.assert_allclose(b[: len(a)], a, atol=1e-12)
    # a boundary corner (in one face only) stays put under edgeAndCorner
    a, _ = Refiner(counts, idx, len(pts), "catmullClark", 3).refine_points(pts)
    np.testing.assert_allclose(a[[0, 1, 4, 6]], pts[[0, 1, 4, 6]], atol=1e-12)


def test_limit_normals_are_the_limit_surface_normals():
    rng = np.random.default_rng(3)
    points = CUBE_POINTS + rng.normal(0.0, 0.2, CUBE_POINTS.shape)
    refiner = cube(5)
    limit, normals = refiner.refine_points(points)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    # the tangent-mask normals against the normals of the finely refined faces around each vertex
    exact = refiner._exact.copy()
    refiner._exact[:] = False
    _, faceted = refiner.refine_points(points)
    refiner._exact = exact
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", normals, faceted), -1.0, 1.0)))
    assert angle.max() < 1.0
    assert exact.mean() > 0.99  # almost every vertex is a smooth one with exact tangents
    # on the undisturbed cube, every normal points away from the centre
    limit, normals = cube(3).refine_points(CUBE_POINTS)
    assert (np.einsum("ij,ij->i", normals, limit[cube(3).indices]) > 0.0).all()


def test_a_flat_grid_stays_flat_with_upward_normals():
    points, counts, idx = grid(4)
    refiner = Refiner(counts, idx, len(points), "catmullClark", 3)
    limit, normals = refiner.refine_points(points)
    assert np.abs(limit[:, 2]).max() < 1e-12
    np.testing.assert_allclose(normals, np.tile([0.0, 0.0, 1.0], (len(normals), 1)), atol=1e-12)
    # edgeAndCorner: the four corners stay, the boundary stays on the square (B-spline of a line)
    corners = [0, 4, 20, 24]
    np.testing.assert_allclose(limit[corners], points[corners], atol=1e-12)
    assert limit[:, :2].min() >= -1e-12 and limit[:, :2].max() <= 4 + 1e-12
    # edgeOnly rounds the corners off: the corner moves inside
    rounded, _ = Refiner(counts, idx, len(points), "catmullClark", 3, boundary="edgeOnly").refine_points(points)
    np.testing.assert_allclose(rounded[0, :2], [1 / 6, 1 / 6], atol=1e-12)  # (a + 4 V + b) / 6: (1,0), 0, (0,1)


def test_interpolate_boundary_none_hides_the_faces_at_the_boundary():
    points, counts, idx = grid(4)
    refiner = Refiner(counts, idx, len(points), "catmullClark", 2, boundary="none")
    kept = np.unique(refiner.parent[~refiner.hole])
    # only the 2 x 2 inner quads have no vertex on the boundary
    assert sorted(kept.tolist()) == [5, 6, 9, 10]


# -- creases and corners ----------------------------------------------------------------------------


def test_infinitely_sharp_creases_keep_the_cube_a_cube():
    sharp = Sharpness(CUBE_EDGES, np.full(len(CUBE_EDGES), np.inf))
    refiner = cube(3, sharp)
    limit, normals = refiner.refine_points(CUBE_POINTS)
    np.testing.assert_allclose(np.abs(limit).max(axis=1), 1.0, atol=1e-12)  # every point on the cube
    np.testing.assert_allclose(np.abs(normals).max(axis=1), 1.0, atol=1e-12)  # flat faces, axis normals


def test_a_creased_cube_edge_with_sharp_ends_stays_the_straight_edge():
    a, b = _v(1, 1, -1), _v(1, 1, 1)
    sharp = Sharpness(np.array([[a, b]]), np.array([np.inf]), np.array([a, b]), np.array([np.inf, np.inf]))
    refiner = cube(4, sharp)
    limit, normals = refiner.refine_points(CUBE_POINTS)
    on_edge = np.flatnonzero(np.isclose(limit[:, 0], 1.0) & np.isclose(limit[:, 1], 1.0))
    # the edge's 2^4 + 1 points, evenly along the straight cube edge from z = -1 to 1
    np.testing.assert_allclose(np.sort(limit[on_edge, 2]), np.linspace(-1, 1, 17), atol=1e-12)
    # the crease is sharp: the two sides' normals at an inner point of it are far apart
    inner = on_edge[np.abs(limit[on_edge, 2]) < 0.5][0]
    around = normals[refiner.indices == inner]
    assert np.einsum("ij,ij->i", around[:1], around).min() < math.cos(math.radians(45))
    # without the crease, the same point is rounded off
    smooth, _ = cube(4).refine_points(CUBE_POINTS)
    assert smooth[inner, 0] < 0.9


def test_semi_sharp_creases_lie_between_smooth_and_sharp():
    a, b = _v(1, 1, -1), _v(1, 1, 1)
    middle = []
    for s in (0.0, 0.5, 1.0, 2.0, 3.0, np.inf):
        sharp = Sharpness(np.array([[a, b]]), np.array([s]), np.array([a, b]), np.array([np.inf, np.inf]))
        refiner = cube(4, sharp)
        limit, _ = refiner.refine_points(CUBE_POINTS)
        # the edge's midpoint is the edge point of level 1: vertex index 8 faces + its edge id
        mid = np.flatnonzero(np.isclose(limit[:, 0], limit[:, 1]) & np.isclose(limit[:, 2], 0.0)
                             & (limit[:, 0] > 0))
        middle.append(limit[mid, 0].max())
    assert all(x < y for x, y in zip(middle, middle[1:], strict=False)), middle
    assert middle[-1] == pytest.approx(1.0, abs=1e-12)


def test_a_corner_of_sharpness_10_stays_at_its_cage_point():
    corner = _v(1, 1, 1)
    sharp, problems = read_sharpness(8, None, None, None, np.array([corner]), np.array([10.0]))
    assert not problems and sharp.corner_sharpness[0] == np.inf and INFINITE == 10.0
    limit, _ = cube(3, sharp).refine_points(CUBE_POINTS)
    np.testing.assert_allclose(limit[corner], [1.0, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(limit[_v(-1, -1, -1)], [-0.5, -0.5, -0.5], atol=1e-12)  # the others: smooth


def test_crease_data_is_read_per_crease_or_per_edge_and_checked():
    s, problems = read_sharpness(8, np.array([0, 1, 3, 2, 6]), np.array([3, 2]), np.array([2.0, 5.0]), None, None)
    assert not problems
    assert s.edges.tolist() == [[0, 1], [1, 3], [2, 6]] and s.edge_sharpness.tolist() == [2.0, 2.0, 5.0]
    s, problems = read_sharpness(8, np.array([0, 1, 3]), np.array([3]), np.array([1.0, 12.0]), None, None)
    assert s.edge_sharpness.tolist() == [1.0, np.inf]
    for bad in ((np.array([0, 9]), np.array([2]), np.array([1.0])),  # outside the points
                (np.array([0, 1, 2]), np.array([2]), np.array([1.0])),  # lengths do not sum
                (np.array([0, 1, 2]), np.array([3]), np.array([1.0, 1.0, 1.0]))):  # neither count
        s, problems = read_sharpness(8, *bad, None, None)
        assert len(problems) == 1 and not len(s.edges)


# -- Loop and bilinear ---------------------------------------------------------------------------------


@pytest.mark.parametrize("level", [1, 2, 3])
def test_loop_limit_of_an_icosahedron_is_round(level):
    points, faces = icosahedron()
    refiner = Refiner(np.full(20, 3), faces.ravel(), 12, "loop", level)
    limit, normals = refiner.refine_points(points)
    radius = np.linalg.norm(limit, axis=1)
    # the 12 original vertices are equivalent: all at the same distance, the same at every level
    np.testing.assert_allclose(radius[:12], radius[0], rtol=1e-12)
    first, _ = Refiner(np.full(20, 3), faces.ravel(), 12, "loop", 1).refine_points(points)
    np.testing.assert_allclose(limit[:12], first[:12], atol=1e-12)
    assert radius.max() / radius.min() < 1.02  # close to a sphere everywhere
    assert refiner.counts.size == 20 * 4**level
    assert (np.einsum("ij,ij->i", normals, limit[refiner.indices]) > 0).all()


def test_loop_needs_triangles():
    with pytest.raises(ValueError, match="triangle"):
        cube(1, scheme="loop")


def test_bilinear_keeps_points_on_the_cage_faces():
    refiner = cube(3, scheme="bilinear")
    limit, _ = refiner.refine_points(CUBE_POINTS)
    np.testing.assert_allclose(np.abs(limit).max(axis=1), 1.0, atol=1e-12)
    assert len(np.unique(np.round(limit, 9), axis=0)) == 6 * 64 + 2  # V - E + F = 2 on the 8x8 faces


# -- the level rule -----------------------------------------------------------------------------------


def test_default_level_follows_the_cage_density():
    assert default_level("catmullClark", CUBE_COUNTS, CUBE_FACES.ravel(), CUBE_POINTS) == 4  # coarse: most
    points, counts, idx = grid(64, z=lambda x, y: 0.02 * np.sin(x / 5.0))
    assert default_level("catmullClark", counts, idx, points) == 1  # dense and gently curved: one level
    assert default_level("bilinear", CUBE_COUNTS, CUBE_FACES.ravel(), CUBE_POINTS) == 1
    points, counts, idx = grid(600)  # 360,000 quads: four levels would be far over the budget
    points[:, 2] = np.sin(points[:, 0])  # strongly curved
    assert default_level("catmullClark", counts, idx, points) == 1


# -- reading USD meshes --------------------------------------------------------------------------------


def usd_cube(stage, path="/Cube", scheme="catmullClark"):
    mesh = add_mesh(stage, path, CUBE_POINTS.tolist(), CUBE_COUNTS.tolist(), CUBE_FACES.ravel().tolist())
    mesh.CreateSubdivisionSchemeAttr(scheme)
    return mesh


def read(mesh, **kwargs):
    from pxr import Usd

    problems = Problems()
    result = read_mesh(mesh, Usd.TimeCode.Default(), problems, **kwargs)
    return result, problems


def test_a_catmull_clark_cube_is_read_round(tmp_path):
    stage, _ = new_stage(tmp_path)
    result, problems = read(usd_cube(stage), subdivision_level=3)
    assert result is not None and not problems.items
    data = result.data
    assert result.scheme == "catmullClark" and result.level == 3
    assert len(data.indices) == 6 * 64 * 2
    radius = np.linalg.norm(data.positions, axis=1)
    assert radius.max() == pytest.approx(math.sqrt(3) / 2, abs=1e-6)  # the corners' limit (1/2, 1/2, 1/2)
    assert radius.min() > 0.7  # rounded: face centres pulled in from 1
    # welded into one smooth surface: every vertex shared by its faces, normals outward
    assert len(data.positions) == 6 * 64 + 2
    assert (np.einsum("ij,ij->i", data.normals, data.positions) > 0).all()
    tri = data.positions[data.indices]
    face_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (np.einsum("ij,ij->i", face_normal, tri.mean(axis=1)) > 0).all()  # counter-clockwise outside


def test_left_handed_meshes_keep_outward_normals(tmp_path):
    stage, _ = new_stage(tmp_path)
    mesh = usd_cube(stage)
    mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    mesh.CreateFaceVertexIndicesAttr(CUBE_FACES[:, ::-1].ravel().tolist())
    result, _ = read(mesh, subdivision_level=2)
    assert result is not None
    data = result.data
    assert (np.einsum("ij,ij->i", data.normals, data.positions) > 0).all()
    tri = data.positions[data.indices]
    face_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (np.einsum("ij,ij->i", face_normal, tri.mean(axis=1)) > 0).all()


def test_holes_are_not_drawn_but_still_shape_their_neighbours(tmp_path):
    stage, _ = new_stage(tmp_path)
    whole, _ = read(usd_cube(stage, "/Whole"), subdivision_level=2)
    holed = usd_cube(stage, "/Holed")
    holed.CreateHoleIndicesAttr([1])
    open_, _ = read(holed, subdivision_level=2)
    assert whole is not None and open_ is not None
    assert len(open_.data.indices) == len(whole.data.indices) * 5 // 6
    # every drawn point of the holed cube is a point of the whole one (the hole face still shapes them)
    rounded = {tuple(p) for p in np.round(whole.data.positions, 5)}
    assert all(tuple(p) in rounded for p in np.round(open_.data.positions, 5))
    assert open_.data.positions[:, 2].max() < whole.data.positions[:, 2].max() - 0.05  # the +z middle is gone


def test_uniform_primvars_and_subsets_follow_the_cage_face(tmp_path):
    stage, _ = new_stage(tmp_path)
    mesh = usd_cube(stage)
    colors = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar(
        "displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.uniform)
    colors.Set([(i / 5.0, 0.0, 0.0) for i in range(6)])
    result, _ = read(mesh, subdivision_level=2, subsets=[np.array([5]), np.array([0, 1])],
                     colors=("displayColor", None))
    assert result is not None
    data = result.data
    assert data.groups == [(0, 32), (32, 64), (96, 96)]
    assert data.colors is not None
    red = data.colors[data.indices[:, 0], 0]
    np.testing.assert_allclose(red[:32], 1.0)  # the +x face's subset, coloured as face 5
    assert set(np.round(red[32:96] * 5).astype(int).tolist()) == {0, 1}


def test_face_varying_uvs_linear_with_all_and_smooth_otherwise(tmp_path):
    stage, _ = new_stage(tmp_path)
    points, counts, idx = grid(2)
    out: dict = {}
    for rule in ("all", "cornersPlus1"):
        mesh = add_mesh(stage, f"/G_{rule}", points.tolist(), counts.tolist(), idx.tolist())
        mesh.CreateSubdivisionSchemeAttr("catmullClark")
        mesh.CreateFaceVaryingLinearInterpolationAttr(rule)
        st = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        corner_points = points[idx]
        st.Set([(x**2 / 4.0, y / 2.0) for x, y, _ in corner_points])  # not affine in x
        result, _ = read(mesh, subdivision_level=2)
        assert result is not None and result.data.uvs is not None
        out[rule] = (result, result.data)
    for rule, (result, data) in out.items():
        # the face point of cage face 0 (refined vertex 9, after the 9 cage points; corners x in
        # {0, 1}): under "all" the mean of its corners' UVs
        assert result.refined is not None
        vertex = result.refined.refiner.indices[result.refined.corner_of_vertex]
        at = np.flatnonzero(vertex == 9)
        assert len(at)
        u = data.uvs[at[0], 0]
        if rule == "all":
            assert u == pytest.approx((0 + 0 + 0.25 + 0.25) / 4)
        else:
            assert abs(u - 0.125) > 1e-3  # smoothed across the faces
    # the grid's corners keep their UVs under both rules (cornersPlus1 pins face-varying corners)
    for _, data in out.values():
        at = np.flatnonzero(np.all(np.isclose(data.positions[:, :2], [2.0, 2.0]), axis=1))
        np.testing.assert_allclose(data.uvs[at[0]], [1.0, 1.0], atol=1e-6)


@pytest.mark.parametrize("rule", ["none", "cornersOnly", "cornersPlus1", "cornersPlus2", "boundaries", "all"])
def test_every_face_varying_rule_keeps_a_seam_and_pins_as_it_says(tmp_path, rule):
    # a 2 x 1 strip whose two quads have separate UV islands: a seam along the shared edge
    stage, _ = new_stage(tmp_path)
    points = [(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0), (1, 1, 0), (2, 1, 0)]
    mesh = add_mesh(stage, "/Strip", points, [4, 4], [0, 1, 4, 3, 1, 2, 5, 4])
    mesh.CreateSubdivisionSchemeAttr("catmullClark")
    mesh.CreateFaceVaryingLinearInterpolationAttr(rule)
    st = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
    st.Set([(0, 0), (1, 0), (1, 1), (0, 1), (2, 0), (3, 0), (3, 1), (2, 1)])  # island 2 shifted by 2 in u
    result, problems = read(mesh, subdivision_level=2)
    assert result is not None and result.data.uvs is not None and not problems.items
    uvs, positions = result.data.uvs, result.data.positions
    assert np.isfinite(uvs).all()
    # the seam: vertices on x = 1 carry two UVs, u near 1 on the left island and near 2 on the right
    on_seam = np.isclose(positions[:, 0], 1.0)
    assert {1, 2} <= set(np.round(uvs[on_seam, 0]).astype(int).tolist())
    corner = np.flatnonzero(np.all(np.isclose(positions[:, :2], [0.0, 0.0]), axis=1))
    if rule == "none":  # smooth everywhere: the island's corner value is pulled in
        assert np.abs(uvs[corner[0]]).max() > 1e-3
    else:  # corners (and more) pinned
        np.testing.assert_allclose(uvs[corner[0]], [0.0, 0.0], atol=1e-6)


def test_loop_on_a_quad_mesh_warns_and_uses_catmull_clark(tmp_path):
    stage, _ = new_stage(tmp_path)
    result, problems = read(usd_cube(stage, scheme="loop"), subdivision_level=1)
    assert result is not None and len(result.data.indices) == 48
    assert len(problems.warnings) == 1 and "/Cube" in problems.warnings[0] and "catmullClark" in problems.warnings[0]


def test_a_loop_icosahedron_is_read(tmp_path):
    stage, _ = new_stage(tmp_path)
    points, faces = icosahedron()
    mesh = add_mesh(stage, "/Ico", points.tolist(), [3] * 20, faces.ravel().tolist())
    mesh.CreateSubdivisionSchemeAttr("loop")
    result, problems = read(mesh, subdivision_level=2)
    assert result is not None and not problems.items
    assert len(result.data.indices) == 20 * 16
    radius = np.linalg.norm(result.data.positions, axis=1)
    assert radius.max() / radius.min() < 1.02


@pytest.mark.parametrize(
    ("indices", "lengths", "sharpness", "expected"),
    [([0, 99], [2], [1.0], "outside the 8 points"), ([0, 1, 3], [2], [1.0], "sum to 2")],
)
def test_bad_crease_data_warns_once_and_the_mesh_is_still_drawn(tmp_path, indices, lengths, sharpness, expected):
    stage, _ = new_stage(tmp_path)
    mesh = usd_cube(stage)
    mesh.CreateCreaseIndicesAttr(indices)
    mesh.CreateCreaseLengthsAttr(lengths)
    mesh.CreateCreaseSharpnessesAttr(sharpness)
    result, problems = read(mesh, subdivision_level=1)
    assert result is not None and len(result.data.indices) == 48
    assert len(problems.warnings) == 1
    assert problems.warnings[0].startswith("/Cube") and expected in problems.warnings[0]


def test_a_level_too_fine_for_memory_is_lowered_with_a_warning(tmp_path, monkeypatch):
    monkeypatch.setattr(subdiv, "FACE_LIMIT", 100_000)
    stage, _ = new_stage(tmp_path)
    result, problems = read(usd_cube(stage), subdivision_level=6)  # 24 * 4^5 = 24,576 faces: fine
    assert result is not None and result.level == 6 and not problems.items
    points, counts, idx = grid(100)  # 40,000 corners: 40,000 faces at level 1, 160,000 at 2
    mesh = add_mesh(stage, "/Big", points.tolist(), counts.tolist(), idx.tolist())
    mesh.CreateSubdivisionSchemeAttr("catmullClark")
    mesh.GetPrim().CreateAttribute("engine:subdivision:level", Sdf.ValueTypeNames.Int).Set(8)
    result, problems = read(mesh)
    assert result is not None and result.level == 1
    assert len(problems.warnings) == 1 and "/Big" in problems.warnings[0] and "level 1" in problems.warnings[0]


def test_refined_vertices_places_new_points_without_refining_again(tmp_path):
    stage, _ = new_stage(tmp_path)
    mesh = usd_cube(stage)
    refiners = RefinerCache()
    result, _ = read(mesh, subdivision_level=2, refiners=refiners)
    assert result is not None and result.refined is not None
    positions, normals = refined_vertices(result, CUBE_POINTS * 2.0 + 1.0)
    np.testing.assert_allclose(positions, result.data.positions * 2.0 + 1.0, atol=1e-5)
    np.testing.assert_allclose(normals, result.data.normals, atol=1e-6)
    # a second mesh of the same topology reuses the refiner
    read(usd_cube(stage, "/Other"), subdivision_level=2, refiners=refiners)
    assert refiners.built == 1 and refiners.hits == 1


def test_the_cache_keeps_refiners_by_topology_and_trims_to_its_budget():
    cache = RefinerCache(keep_bytes=1)
    first = cache.get(CUBE_COUNTS, CUBE_FACES.ravel(), 8, "catmullClark", 2)
    assert cache.get(CUBE_COUNTS, CUBE_FACES.ravel(), 8, "catmullClark", 2) is first
    second = cache.get(CUBE_COUNTS, CUBE_FACES.ravel(), 8, "catmullClark", 3)  # another level: another refiner
    assert second is not first and cache.built == 2 and cache.hits == 1
    assert cache.nbytes == first.nbytes + second.nbytes
    cache.trim()  # down to the most recent one
    assert cache.nbytes == second.nbytes
    assert cache.get(CUBE_COUNTS, CUBE_FACES.ravel(), 8, "catmullClark", 3) is second
    # the dropped refiner still works for whoever holds it
    np.testing.assert_allclose(first.refine_points(CUBE_POINTS)[0][:8], CUBE_POINTS / 2, atol=1e-12)


def test_level_per_prim_and_global_override(tmp_path, caplog):
    stage, path = new_stage(tmp_path)
    usd_cube(stage, "/Default")
    for name, level in (("/Two", 2), ("/Cage", 0)):
        usd_cube(stage, name).GetPrim().CreateAttribute("engine:subdivision:level", Sdf.ValueTypeNames.Int).Set(level)
    usd_cube(stage, "/Bad").GetPrim().CreateAttribute("engine:subdivision:level", Sdf.ValueTypeNames.Int).Set(-3)
    stage.GetRootLayer().Save()
    triangles = {0: 12, 1: 48, 2: 192, 4: 3072}

    world = World("subdiv-levels")
    try:
        with caplog.at_level(logging.WARNING):
            loaded = load_scene(path, world)
        assert loaded.subdivided == {"/Default": ("catmullClark", 4), "/Two": ("catmullClark", 2),
                                     "/Cage": ("catmullClark", 0), "/Bad": ("catmullClark", 4)}
        for key, (_, level) in loaded.subdivided.items():
            assert len(world.meshes[key].indices) == triangles[level]
        assert any("/Bad.engine:subdivision:level" in m and "using 4" in m for m in loaded.warnings)
        report = build_report(world, loaded).text()
        counts = "1 catmullClark level 0, 1 catmullClark level 2, 2 catmullClark level 4"
        assert f"subdivision: 4 meshes ({counts})" in report
    finally:
        world.close()

    world = World("subdiv-global")
    try:
        loaded = load_scene(path, world, subdivision_level=1)
        assert set(loaded.subdivided.values()) == {("catmullClark", 1)}
        assert {len(world.meshes[key].indices) for key in loaded.subdivided} == {48}
        assert loaded.refiners.built == 1  # four meshes, one topology
    finally:
        world.close()


# -- what it looks like ---------------------------------------------------------------------------------


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary):
    r = Renderer(gl_ctx, (64, 64), shaders)
    yield r
    r.release()


def test_a_subdivided_cube_renders_with_a_round_silhouette(tmp_path, renderer):
    stage, _ = new_stage(tmp_path)
    coverage = {}
    for level in (0, 4):
        result, _ = read(usd_cube(stage, f"/C{level}"), subdivision_level=level)
        assert result is not None
        w = camera_world((0.0, 0.0, 6.0), (0.0, 0.0, 0.0))
        w.meshes["cube"] = result.data
        w.spawn("/cube", MeshRenderer("cube"))
        render_world(renderer, w)
        g = renderer.read_gbuffer()
        coverage[level] = g["depth"] < 1.0
        if level == 4:
            normals = g["rt1"][..., :3][coverage[level]]
            assert (normals[:, 2] > 0.0).all()  # no flipped normal: everything seen faces the camera
            assert g["rt1"][32, 32, 2] > 0.99
            nz = g["rt1"][..., 2]
            row = nz[32][coverage[level][32]]
            # smooth shading across the row (away from the silhouette, where the normal turns
            # fastest): rising to the middle, then falling, in small steps; no crease, no crack
            steps = np.diff(row[2:-2])
            half = len(steps) // 2
            assert np.abs(steps).max() < 0.12
            assert (steps[: half - 1] >= 0).all() and (steps[half + 1 :] <= 0).all()
        w.close()
    cage, smooth = coverage[0], coverage[4]
    assert smooth.sum() < cage.sum()  # rounded: smaller than the cage's square
    assert (smooth <= cage).all()  # and inside it
    # the square's corner region is empty, its edge midpoints are still covered
    ys, xs = np.nonzero(cage)
    top, left = ys.min(), xs.min()
    assert cage[top + 1, left + 1] and not smooth[top + 1, left + 1]
    # its width on screen, seen from z = 6: the largest x / (6 - z) of the limit surface's points
    # against the cage's 1 / 5 (its front face)
    limit, _ = cube(4).refine_points(CUBE_POINTS)
    expected = (limit[:, 0] / (6.0 - limit[:, 2])).max() / (1.0 / 5.0)
    sy, sx = np.nonzero(smooth)
    ratio = (sx.max() - sx.min() + 1) / (xs.max() - xs.min() + 1)
    assert ratio == pytest.approx(expected, abs=0.05)


def test_many_small_subdivision_surfaces_share_a_scene_budget(tmp_path, monkeypatch) -> None:
    from pxr import Gf, Sdf, Usd, UsdGeom

    import engine.scene.load as load_module
    from engine.scene import subdiv as subdiv_module
    from engine.scene.load import load_scene
    from engine.world import World

    stage = Usd.Stage.CreateNew(str(tmp_path / "boxes.usda"))
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    corners = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    quads = [0, 1, 3, 2, 4, 6, 7, 5, 0, 4, 5, 1, 2, 3, 7, 6, 0, 2, 6, 4, 1, 5, 7, 3]
    for i in range(40):  # no subdivisionScheme: USD's default, catmullClark
        box = UsdGeom.Mesh.Define(stage, f"/B{i}")
        box.CreatePointsAttr([Gf.Vec3f(x + 2 * i, y, z) for x, y, z in corners])
        box.CreateFaceVertexCountsAttr([4] * 6)
        box.CreateFaceVertexIndicesAttr(quads)
    stage.GetPrimAtPath("/B0").CreateAttribute("engine:subdivision:level", Sdf.ValueTypeNames.Int).Set(3)
    stage.GetRootLayer().Save()
    budget = 40 * 6 * 4 * 4  # every box at level 2 fits, at level 3 they would not
    assert subdiv_module.scene_level_cap(stage, Usd.TimeCode.Default(), budget) == 2
    assert subdiv_module.scene_level_cap(stage, Usd.TimeCode.Default(), 10**9) is None  # no cap needed
    real = subdiv_module.scene_level_cap
    monkeypatch.setattr(load_module, "scene_level_cap", lambda s, t: real(s, t, budget))
    world = World("budget")
    loaded = load_scene(tmp_path / "boxes.usda", world)
    assert loaded.subdivided["/B1"] == ("catmullClark", 2)  # the rule asks a cube for 4: the budget keeps 2
    assert loaded.subdivided["/B0"] == ("catmullClark", 3)  # an authored level is the user's
    world.close()


def test_thousands_of_subdivision_surfaces_are_cages_read_like_polygons(tmp_path, monkeypatch) -> None:
    from pxr import Gf, Sdf, Usd, UsdGeom

    import engine.scene.subdiv as subdiv_module
    from engine.scene.load import load_scene
    from engine.scene.mesh import read_mesh
    from engine.scene.problems import Problems
    from engine.world import World

    monkeypatch.setattr(subdiv_module, "MANY_SURFACES", 30)
    stage = Usd.Stage.CreateNew(str(tmp_path / "many.usda"))
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    corners = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    quads = [0, 1, 3, 2, 4, 6, 7, 5, 0, 4, 5, 1, 2, 3, 7, 6, 0, 2, 6, 4, 1, 5, 7, 3]
    for i in range(40):  # no subdivisionScheme: catmullClark
        box = UsdGeom.Mesh.Define(stage, f"/B{i}")
        box.CreatePointsAttr([Gf.Vec3f(x + 2 * i, y * (1 + 0.1 * i), z) for x, y, z in corners])
        box.CreateFaceVertexCountsAttr([4] * 6)
        box.CreateFaceVertexIndicesAttr(quads)
    stage.GetPrimAtPath("/B5").CreateAttribute("engine:subdivision:level", Sdf.ValueTypeNames.Int).Set(2)
    stage.GetRootLayer().Save()
    assert subdiv_module.scene_level_cap(stage, Usd.TimeCode.Default()) == 0
    world = World("many")
    loaded = load_scene(tmp_path / "many.usda", world)
    assert loaded.subdivided["/B1"] == ("catmullClark", 0)
    assert loaded.subdivided["/B5"] == ("catmullClark", 2)  # it asks for its level
    cage = read_mesh(UsdGeom.Mesh(loaded.stage.GetPrimAtPath("/B1")), Usd.TimeCode.Default(), Problems(),
                     subdivision_level=0)
    assert cage is not None
    mesh = world.meshes["/B1"]
    for name in ("positions", "normals", "indices"):  # the batched read is read_mesh's, bit for bit
        np.testing.assert_array_equal(getattr(mesh, name), getattr(cage.data, name))
    world.close()
