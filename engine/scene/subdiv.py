"""Subdivision surfaces: uniform Catmull-Clark, Loop and bilinear refinement to the limit surface.

A :class:`Refiner` is built once per topology (face sizes, face-vertex indices, creases, corners,
boundary rule, level) and holds sparse stencils, so refining points again (another mesh with the
same topology, or the next frame of an animated one) is a few sparse products:
``Refiner.refine_points(points) -> (limit_points, corner_normals)``. :class:`RefinerCache` keeps the
refiners of one load by a hash of what they were built from. Everything is vectorised over the
whole mesh: numpy for the topology, and four small numba kernels (compiled loops, as in
engine/systems/transform.py) for the sparse products, the ring walks and the normals; the only
Python loops run over levels, over the blocks of a stencil, and over a ring's valence.

Rules (``V`` the vertex, ``e_j`` its edge neighbours, ``f_j`` the new face points around it):

- Catmull-Clark (E. Catmull and J. Clark, "Recursively generated B-spline surfaces on arbitrary
  topological meshes", CAD 10(6), 1978): face point = centroid; smooth edge point =
  (v0 + v1 + f0 + f1) / 4; smooth vertex point = (n-2)/n V + 1/n^2 sum e_j + 1/n^2 sum f_j.
  An n-gon becomes n quads at the first level, so every later level and the limit work on quads.
- Loop (C. Loop, "Smooth Subdivision Surfaces Based on Triangles", MS thesis, Utah, 1987): edge
  point = 3/8 (v0 + v1) + 1/8 (o0 + o1), vertex point = (1 - n b) V + b sum e_j with
  b = (5/8 - (3/8 + cos(2 pi / n) / 4)^2) / n. A mesh with any non-triangle face is refined with
  Catmull-Clark instead (the caller warns).
- bilinear: centroids and midpoints; positions never move off the cage's (bilinear) faces.
- Creases and corners (T. DeRose, M. Kass and T. Truong, "Subdivision Surfaces in Character
  Animation", SIGGRAPH 1998): an edge of sharpness s >= 1 takes the midpoint rule, 0 < s < 1 blends
  midpoint and smooth rule by s; children get s - 1 (the uniform rule; Chaikin's rule is not
  implemented). A vertex with two sharp edges takes the crease rule (a + 6 V + b) / 8, with more
  than two or a positive vertex sharpness the corner rule V; when the rule of a vertex changes
  between a level and the next (a semi-sharp feature running out), the two are blended by the
  mean sharpness of its sharp edges (or its own sharpness), clamped to [0, 1]. USD's sharpness
  10 (and above) is infinitely sharp.
- Boundaries (H. Biermann, A. Levin and D. Zorin, "Piecewise Smooth Subdivision Surfaces with
  Normal Control", SIGGRAPH 2000; OpenSubdiv's ``interpolateBoundary``): boundary and non-manifold
  edges are infinitely sharp, so boundaries are cubic B-spline curves; ``edgeAndCorner`` (USD's
  default) also makes a vertex in one face only an infinitely sharp corner; ``none`` shapes the
  surface as ``edgeOnly`` but does not draw the faces around boundary vertices (USD: "boundary
  faces are treated as holes").
- Holes: the faces of ``holeIndices`` are refined with the rest (they shape their neighbours) and
  their children are flagged in :attr:`Refiner.hole`, for the caller not to draw.
- Limit: after the last level, vertices are moved to their limit positions (M. Halstead, M. Kass
  and T. DeRose, "Efficient, Fair Interpolation using Catmull-Clark Surfaces", SIGGRAPH 1993):
  Catmull-Clark (n^2 V + 4 sum e_j + sum d_j) / (n (n + 5)) with d_j the diagonal of each quad;
  Loop (1 - n g) V + g sum e_j with g = 1 / (n + 3 / (8 b)) (H. Hoppe et al., "Piecewise Smooth
  Surface Reconstruction", SIGGRAPH 1994); crease and boundary vertices the cubic B-spline limit
  (a + 4 V + b) / 6; corners stay. A crease still semi-sharp at the last level takes the rule of its
  sharpness there (an approximation: the exact limit would need more levels).
- Normals: at smooth vertices, the cross product of the two limit tangents (Halstead et al.:
  sum A_n cos(2 pi j / n) e_j + (cos(2 pi j / n) + cos(2 pi (j+1) / n)) d_j and its sine twin, with
  A_n = 1 + cos(2 pi / n) + cos(pi / n) sqrt(2 (9 + cos(2 pi / n))); Loop: sum cos(2 pi j / n) e_j
  and sum sin(2 pi j / n) e_j). At crease, corner and boundary vertices, the area-weighted normal
  of the limit-positioned faces of the corner's sector (the faces between two sharp edges), so a
  sharp crease keeps two normals. Normals are per face corner of the refined mesh.
- Face-varying data (UVs), ``faceVaryingLinearInterpolation``: ``all`` refines each face's values
  bilinearly. The other rules refine the face-varying topology (corners of one vertex with
  bit-identical values share a value; UV seams are its boundaries) with the scheme's smooth rules,
  seams as B-spline boundaries, and take the limit: ``none`` and ``cornersOnly`` pin the corners of
  the face-varying topology (values in one face only), ``cornersPlus1`` and ``cornersPlus2`` (USD's
  default; plus2's darts and concave corners are treated as plus1) also pin values where three or
  more face-varying regions meet at a vertex, and ``boundaries`` pins every seam value. ``varying``
  primvars are refined bilinearly per face, ``vertex`` ones with the vertex stencils, ``uniform``
  ones follow :attr:`Refiner.parent` (the cage face of each refined face).

The default level (:func:`default_level`): let ``lap`` be the cage's largest |mean of a vertex's
edge neighbours - the vertex|, a second difference: for a curve of curvature k sampled every h it is
about k h^2 / 2, four times the chord error k h^2 / 8 of the polyline. A level halves h, so level L
is off the limit by about lap / 4^(L+1); the default is the smallest L with lap / 4^(L+1) under
1/1080 of the cage's largest bounding-box side -- the silhouette within about a pixel when the mesh
fills the height of a 1080p frame -- clamped to 1..DEFAULT_MAX_LEVEL (4), and lowered (not below 1)
while the refined mesh would have more than FACE_BUDGET faces (2^20: about 2M triangles). Bilinear
meshes default to 1.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

#: The schemes refined here (UsdGeom.Mesh subdivisionScheme values other than "none").
SCHEMES = ("catmullClark", "loop", "bilinear")
#: USD's (and OpenSubdiv's) sharpness meaning "infinitely sharp".
INFINITE = 10.0
#: Highest level accepted (a cage face becomes 4^8 = 65,536 faces).
MAX_LEVEL = 8
#: Default levels stay within 1..DEFAULT_MAX_LEVEL.
DEFAULT_MAX_LEVEL = 4
#: The default level is lowered while the refined mesh has more faces than this (each 2 triangles).
FACE_BUDGET = 1 << 20
#: The default levels of a whole scene are capped so that all its subdivision surfaces together make
#: at most about this many faces (2^21: 4M triangles): ten thousand small cages (a box each, whose own
#: rule asks for level 4) would otherwise be 15M faces. See scene_level_cap.
SCENE_FACE_BUDGET = 1 << 21
#: From this many subdivision surfaces in a scene on, their default is the cage (level 0): each one
#: refined costs about a millisecond of load, and thousands of them are small on screen (usdview,
#: at its default complexity, draws cages too). An authored level or --subdivision still refines.
MANY_SURFACES = 2_000
#: An asked-for level (engine:subdivision:level, the global setting) is lowered while the refined
#: mesh would have more faces than this (2^24: 32M triangles, about 1.5 GB of vertex data).
FACE_LIMIT = 1 << 24
#: Vertical resolution of the silhouette rule: within a pixel of 1080p for a mesh filling the frame.
PIXELS = 1080
#: faceVaryingLinearInterpolation values (UsdGeom.Tokens).
FVAR_RULES = ("none", "cornersOnly", "cornersPlus1", "cornersPlus2", "boundaries", "all")
#: interpolateBoundary values.
BOUNDARY_RULES = ("none", "edgeOnly", "edgeAndCorner")


@dataclass(frozen=True, slots=True)
class Sharpness:
    """Authored creases and corners, validated.

    edges: (K, 2) vertex pairs of creased edges; edge_sharpness: (K,) their sharpness.
    corners: (J,) vertex indices; corner_sharpness: (J,). Sharpness >= INFINITE is infinite.
    """

    edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    edge_sharpness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    corners: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    corner_sharpness: np.ndarray = field(default_factory=lambda: np.zeros(0))


def read_sharpness(
    n_points: int,
    crease_indices: np.ndarray | None,
    crease_lengths: np.ndarray | None,
    crease_sharpnesses: np.ndarray | None,
    corner_indices: np.ndarray | None,
    corner_sharpnesses: np.ndarray | None,
) -> tuple[Sharpness, list[str]]:
    """(validated Sharpness, problems): creases are chains of ``creaseLengths`` vertices each, with
    one sharpness per chain or one per edge; a crease or corner set that does not fit is dropped
    whole and described in `problems` (attribute: what is wrong)."""
    problems: list[str] = []
    edges = np.zeros((0, 2), dtype=np.int64)
    edge_sharpness = np.zeros(0)
    ci = np.asarray(crease_indices if crease_indices is not None else [], dtype=np.int64).ravel()
    cl = np.asarray(crease_lengths if crease_lengths is not None else [], dtype=np.int64).ravel()
    cs = np.asarray(crease_sharpnesses if crease_sharpnesses is not None else [], dtype=np.float64).ravel()
    if ci.size or cl.size or cs.size:
        n_edges = int(np.maximum(cl - 1, 0).sum())
        if (cl < 2).any() or int(cl.sum()) != ci.size:
            problems.append(f"creaseLengths: they sum to {int(cl.sum())} (each at least 2) but creaseIndices has "
                            f"{ci.size} entries")
        elif ci.size and (ci.min() < 0 or ci.max() >= n_points):
            problems.append(f"creaseIndices: indices reach outside the {n_points} points "
                            f"(range {int(ci.min())}..{int(ci.max())})")
        elif cs.size not in (cl.size, n_edges) or not np.isfinite(cs).all():
            problems.append(f"creaseSharpnesses: {cs.size} values, expected {cl.size} (one per crease) or "
                            f"{n_edges} (one per edge), all finite")
        else:
            chain = np.repeat(np.arange(cl.size), cl - 1)
            starts = np.cumsum(cl) - cl
            k = np.arange(n_edges) - np.repeat(np.cumsum(cl - 1) - (cl - 1), cl - 1)
            a = ci[starts[chain] + k]
            b = ci[starts[chain] + k + 1]
            edges = np.stack([a, b], axis=1)
            edge_sharpness = cs[chain] if cs.size == cl.size and cs.size != n_edges else cs
            if cs.size == cl.size == n_edges:  # ambiguous (every crease one edge long): same thing
                edge_sharpness = cs
    corners = np.zeros(0, dtype=np.int64)
    corner_sharpness = np.zeros(0)
    vi = np.asarray(corner_indices if corner_indices is not None else [], dtype=np.int64).ravel()
    vs = np.asarray(corner_sharpnesses if corner_sharpnesses is not None else [], dtype=np.float64).ravel()
    if vi.size or vs.size:
        if vi.size != vs.size or not np.isfinite(vs).all():
            problems.append(f"cornerSharpnesses: {vs.size} values for {vi.size} cornerIndices")
        elif vi.min() < 0 or vi.max() >= n_points:
            problems.append(f"cornerIndices: indices reach outside the {n_points} points "
                            f"(range {int(vi.min())}..{int(vi.max())})")
        else:
            corners, corner_sharpness = vi, vs
    return Sharpness(edges, _clamp_sharpness(edge_sharpness), corners, _clamp_sharpness(corner_sharpness)), problems


def _clamp_sharpness(s: np.ndarray) -> np.ndarray:
    s = np.maximum(np.asarray(s, dtype=np.float64), 0.0)
    return np.where(s >= INFINITE, np.inf, s)


def default_level(scheme: str, counts: np.ndarray, indices: np.ndarray, points: np.ndarray) -> int:
    """The level the module docstring's rule picks for this cage (1..DEFAULT_MAX_LEVEL; 1 for
    bilinear, whose cage already is its limit surface up to the faces' bilinear bulge)."""
    if scheme == "bilinear":
        return 1
    points = np.asarray(points, dtype=np.float64)
    extent = float((points.max(axis=0) - points.min(axis=0)).max()) if len(points) else 0.0
    level = 1
    if extent > 0.0:
        a, b = _edge_pairs(counts, indices)
        n = len(points)
        valence = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
        total = np.zeros((n, 3))
        for k in range(3):
            total[:, k] = np.bincount(a, points[b, k], n) + np.bincount(b, points[a, k], n)
        used = valence > 0
        lap = np.linalg.norm(total[used] / valence[used, None] - points[used], axis=1)
        worst = float(lap.max()) if lap.size else 0.0
        # chord error at level L ~ lap / 4^(L+1); want it under extent / PIXELS
        ratio = worst * PIXELS / extent
        level = math.ceil(math.log(ratio, 4) - 1.0) if ratio > 1.0 else 1
        level = min(max(level, 1), DEFAULT_MAX_LEVEL)
    first = int(counts.sum())  # faces after one level: an n-gon becomes n quads (a triangle 4 for Loop)
    while level > 1 and first * 4 ** (level - 1) > FACE_BUDGET:
        level -= 1
    return level


def _edge_pairs(counts: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a, b): the distinct undirected edges of the faces, a < b."""
    starts = np.cumsum(counts) - counts
    face = np.repeat(np.arange(counts.size), counts)
    k = np.arange(indices.size) - starts[face]
    nxt = indices[starts[face] + (k + 1) % counts[face]]
    lo, hi = np.minimum(indices, nxt), np.maximum(indices, nxt)
    n = int(indices.max()) + 1 if indices.size else 1
    key = np.unique(lo.astype(np.int64) * n + hi)
    a, b = key // n, key % n
    keep = a != b
    return a[keep], b[keep]


# -- sparse stencils -------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Stencil:
    """A sparse (n_rows x columns) matrix as coordinate triples, applied to (columns, W) arrays:
    row r of the result is the sum of weights[k] * values[cols[k]] over the k with rows[k] = r
    (one np.bincount per component: no sorting, neither to build nor to apply)."""

    rows: np.ndarray
    cols: np.ndarray
    weights: np.ndarray
    n_rows: int

    @staticmethod
    def gather(rows: Sequence[np.ndarray], cols: Sequence[np.ndarray], weights: Sequence[np.ndarray | float],
               n_rows: int) -> Stencil:
        """The stencil of several blocks of entries (a weight may be one number for its block),
        written once into the final arrays, zero weights left out."""
        total = sum(len(r) for r in rows)
        width = max([n_rows] + [int(c.max(initial=0)) + 1 for c in cols])
        index = np.int32 if width < 2**31 - 1 else np.int64
        r_out = np.empty(total, dtype=index)
        c_out = np.empty(total, dtype=index)
        w_out = np.empty(total)
        at = 0
        for r, c, w in zip(rows, cols, weights, strict=True):
            n = len(r)
            r_out[at : at + n] = r
            c_out[at : at + n] = c
            w_out[at : at + n] = w
            at += n
        keep = _nonzero_count(w_out)
        if keep < total:
            r_out, c_out, w_out = _compact(r_out, c_out, w_out, keep)
        return Stencil(r_out, c_out, w_out, n_rows)

    @staticmethod
    def build(rows: np.ndarray, cols: np.ndarray, weights: np.ndarray, n_rows: int) -> Stencil:
        keep = weights != 0.0
        index = np.int32 if max(n_rows, int(cols.max(initial=0)) + 1) < 2**31 - 1 else np.int64
        return Stencil(rows[keep].astype(index), cols[keep].astype(index), weights[keep], n_rows)

    def apply(self, values: np.ndarray) -> np.ndarray:
        v = np.asarray(values, dtype=np.float64)
        flat = np.ascontiguousarray(v.reshape(len(v), -1))
        out = np.zeros((self.n_rows, flat.shape[1]))
        _scatter(self.rows, self.cols, self.weights, flat, out)
        return out.reshape((self.n_rows, *v.shape[1:]))


@numba.njit(cache=True, nogil=True)
def _nonzero_count(weights: np.ndarray) -> int:  # pragma: no cover - compiled
    n = 0
    for w in weights:
        n += w != 0.0
    return n


@numba.njit(cache=True, nogil=True)
def _compact(rows: np.ndarray, cols: np.ndarray, weights: np.ndarray,
             keep: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """The entries of non-zero weight (`keep` of them), in order."""
    r = np.empty(keep, dtype=rows.dtype)
    c = np.empty(keep, dtype=cols.dtype)
    w = np.empty(keep)
    j = 0
    for k in range(weights.size):
        if weights[k] != 0.0:
            r[j], c[j], w[j] = rows[k], cols[k], weights[k]
            j += 1
    return r, c, w


@numba.njit(cache=True, nogil=True)
def _edge_corners(corner_edge: np.ndarray, n_edges: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """(first, last) corner using each edge (len(corner_edge) and -1 where none)."""
    first = np.full(n_edges, corner_edge.size, dtype=np.int64)
    last = np.full(n_edges, -1, dtype=np.int64)
    for c in range(corner_edge.size):
        e = corner_edge[c]
        if c < first[e]:
            first[e] = c
        if c > last[e]:
            last[e] = c
    return first, last


@numba.njit(cache=True, nogil=True)
def _scatter(rows: np.ndarray, cols: np.ndarray, weights: np.ndarray, values: np.ndarray,
             out: np.ndarray) -> None:  # pragma: no cover - compiled
    """out[rows[k]] += weights[k] * values[cols[k]] for every k (a sparse product, serially)."""
    width = values.shape[1]
    for k in range(rows.size):
        r, c, w = rows[k], cols[k], weights[k]
        for j in range(width):
            out[r, j] += w * values[c, j]


@numba.njit(cache=True, nogil=True)
def _ring_weights(start: np.ndarray, nxt: np.ndarray, faces_at: np.ndarray,
                  quads: bool) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """(exact (V,) bool, weights (C, 4)): for each vertex with a `start` corner (-1: none), walk
    its ring by `nxt`; where it closes after faces_at[v] steps, the limit tangent weights of each
    corner c at ring position j of n: (u on its edge neighbour, u on its diagonal, v on the edge
    neighbour, v on the diagonal); see the module docstring (Halstead et al. 1993; Loop)."""
    n_vertices = start.size
    weights = np.zeros((nxt.size, 4), dtype=np.float32)
    exact = np.zeros(n_vertices, dtype=np.bool_)
    for v in range(n_vertices):
        c = start[v]
        if c < 0:
            continue
        n = faces_at[v]
        ok = True
        for _ in range(n):
            c = nxt[c]
            if c < 0:
                ok = False
                break
        if not ok or c != start[v]:
            continue
        exact[v] = True
        two_pi_n = 2.0 * np.pi / n
        a_n = 1.0 + np.cos(two_pi_n) + np.cos(np.pi / n) * np.sqrt(2.0 * (9.0 + np.cos(two_pi_n)))
        for j in range(n):
            if quads:
                weights[c, 0] = a_n * np.cos(two_pi_n * j)
                weights[c, 1] = np.cos(two_pi_n * j) + np.cos(two_pi_n * (j + 1))
                weights[c, 2] = a_n * np.sin(two_pi_n * j)
                weights[c, 3] = np.sin(two_pi_n * j) + np.sin(two_pi_n * (j + 1))
            else:
                weights[c, 0] = np.cos(two_pi_n * j)
                weights[c, 2] = np.sin(two_pi_n * j)
            c = nxt[c]
    return exact, weights


@numba.njit(cache=True, nogil=True)
def _corner_normals(corners: np.ndarray, size: int, control: np.ndarray, limit: np.ndarray, sector: np.ndarray,
                    exact: np.ndarray, weights: np.ndarray, out_to: np.ndarray,
                    diagonal: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Unit normals per corner of a mesh of `size`-gons (3 or 4): the sum of the area vectors of
    the faces of the corner's sector, or where exact[vertex] the cross product of the limit
    tangents (`weights` of _ring_weights on the `control` points), turned to agree with the
    sector's normal."""
    n_corners = corners.size
    tu = np.zeros((exact.size, 3))
    tv = np.zeros((exact.size, 3))
    for c in range(n_corners):
        v = corners[c]
        if exact[v]:
            e, d = control[out_to[c]], control[diagonal[c]]
            for k in range(3):
                tu[v, k] += weights[c, 0] * e[k] + weights[c, 1] * d[k]
                tv[v, k] += weights[c, 2] * e[k] + weights[c, 3] * d[k]
    acc = np.zeros((n_corners, 3))
    for f in range(n_corners // size):
        b = f * size
        p0 = limit[corners[b]]
        if size == 4:
            d0 = limit[corners[b + 2]] - p0
            d1 = limit[corners[b + 3]] - limit[corners[b + 1]]
        else:
            d0 = limit[corners[b + 1]] - p0
            d1 = limit[corners[b + 2]] - p0
        nx = d0[1] * d1[2] - d0[2] * d1[1]
        ny = d0[2] * d1[0] - d0[0] * d1[2]
        nz = d0[0] * d1[1] - d0[1] * d1[0]
        for k in range(size):
            s = sector[b + k]
            acc[s, 0] += nx
            acc[s, 1] += ny
            acc[s, 2] += nz
    out = np.empty((n_corners, 3))
    for c in range(n_corners):
        s = sector[c]
        x, y, z = acc[s, 0], acc[s, 1], acc[s, 2]
        v = corners[c]
        if exact[v]:
            a, b_ = tu[v], tv[v]
            ex = a[1] * b_[2] - a[2] * b_[1]
            ey = a[2] * b_[0] - a[0] * b_[2]
            ez = a[0] * b_[1] - a[1] * b_[0]
            if ex * ex + ey * ey + ez * ez > 1e-300:
                if ex * x + ey * y + ez * z < 0.0:
                    ex, ey, ez = -ex, -ey, -ez
                x, y, z = ex, ey, ez
        length = np.sqrt(x * x + y * y + z * z)
        if length > 1e-300:
            out[c, 0], out[c, 1], out[c, 2] = x / length, y / length, z / length
        else:
            out[c, 0], out[c, 1], out[c, 2] = 0.0, 1.0, 0.0
    return out


# -- topology ----------------------------------------------------------------------------------------


class _Mesh:
    """One level's topology: faces (sizes, face-vertex indices), vertex count, and per face corner
    its face, the next and previous corners of the face and the edge to the next corner; per edge
    (undirected) its endpoints, how many faces use it and the corners using it (first, last)."""

    def __init__(self, counts: np.ndarray, corners: np.ndarray, n_vertices: int,
                 edges: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        """`edges`: (corner_edge, edge_a, edge_b) when the caller knows them (a refined level),
        else found by sorting the corners' vertex pairs."""
        self.counts, self.corners, self.n_vertices = counts, corners, n_vertices
        C = corners.size
        size = int(counts[0]) if counts.size and (counts == counts[0]).all() else 0
        if size:
            c = np.arange(C)
            self.face_of_corner = c // size
            k = c % size
            base = c - k
            self.next_corner = base + (k + 1) % size
            self.prev_corner = base + (k - 1) % size
        else:
            starts = np.cumsum(counts) - counts
            self.face_of_corner = np.repeat(np.arange(counts.size), counts)
            k = np.arange(C) - starts[self.face_of_corner]
            n = counts[self.face_of_corner]
            self.next_corner = starts[self.face_of_corner] + (k + 1) % n
            self.prev_corner = starts[self.face_of_corner] + (k - 1) % n
        if edges is None:
            nxt = corners[self.next_corner]
            lo, hi = np.minimum(corners, nxt), np.maximum(corners, nxt)
            width = max(n_vertices, 1)
            uniq, inverse = np.unique(lo.astype(np.int64) * width + hi, return_inverse=True)
            self.corner_edge = inverse.ravel()
            self.edge_a, self.edge_b = uniq // width, uniq % width
        else:
            self.corner_edge, self.edge_a, self.edge_b = edges
        E = len(self.edge_a)
        self.edge_faces = np.bincount(self.corner_edge, minlength=E)
        self.edge_first, self.edge_last = _edge_corners(self.corner_edge, E)
        self.valence = np.bincount(self.edge_a, minlength=n_vertices) + np.bincount(self.edge_b, minlength=n_vertices)

    @property
    def n_edges(self) -> int:
        return len(self.edge_a)

    def edge_ids(self, pairs: np.ndarray) -> np.ndarray:
        """Edge index of each (a, b) vertex pair, -1 where it is not an edge of the mesh (level 0
        only: its edges are sorted by (min, max) vertex)."""
        n = max(self.n_vertices, 1)
        keys = self.edge_a * n + self.edge_b
        if not len(keys):
            return np.full(len(pairs), -1)
        lo, hi = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
        want = lo * n + hi
        at = np.clip(np.searchsorted(keys, want), 0, len(keys) - 1)
        return np.where(keys[at] == want, at, -1)


def _vertex_rules(mesh: _Mesh, edge_s: np.ndarray, vertex_s: np.ndarray,
                  threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """(rule per vertex: 0 smooth, 1 crease, 2 corner; sharp-edge mask) with edges of sharpness >
    `threshold` counting as sharp and vertices of sharpness > `threshold` as corners."""
    sharp = edge_s > threshold
    n_sharp = (np.bincount(mesh.edge_a[sharp], minlength=mesh.n_vertices)
               + np.bincount(mesh.edge_b[sharp], minlength=mesh.n_vertices))
    rule = np.where(n_sharp == 2, 1, 0)
    rule = np.where((n_sharp > 2) | (vertex_s > threshold) | (mesh.valence == 0), 2, rule)
    return rule, sharp


def _transition_weight(mesh: _Mesh, edge_s: np.ndarray, vertex_s: np.ndarray, sharp: np.ndarray) -> np.ndarray:
    """Per vertex, how much of its sharper (parent) rule survives: its own sharpness where it has
    one, else the mean sharpness of its sharp edges, clamped to [0, 1]."""
    n = mesh.n_vertices
    s = np.where(sharp, edge_s, 0.0)
    s = np.where(np.isinf(s), 1.0, np.minimum(s, 1.0))
    total = np.bincount(mesh.edge_a, s, n) + np.bincount(mesh.edge_b, s, n)
    count = (np.bincount(mesh.edge_a[sharp], minlength=n) + np.bincount(mesh.edge_b[sharp], minlength=n))
    w = total / np.maximum(count, 1)
    return np.clip(np.where(vertex_s > 0.0, np.minimum(vertex_s, 1.0), w), 0.0, 1.0)


def _neighbour_entries(mesh: _Mesh, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(vertex, neighbour) along every edge (or the edges of `mask`), both directions."""
    a, b = (mesh.edge_a, mesh.edge_b) if mask is None else (mesh.edge_a[mask], mesh.edge_b[mask])
    return np.concatenate([a, b]), np.concatenate([b, a])


@dataclass(frozen=True, slots=True)
class _Level:
    """One refinement step: face points from the parent vertices (None for Loop), then every child
    vertex from [parent vertices | face points]."""

    faces: Stencil | None
    vertices: Stencil

    def apply(self, values: np.ndarray) -> np.ndarray:
        if self.faces is None:
            return self.vertices.apply(values)
        return self.vertices.apply(np.concatenate([values, self.faces.apply(values)]))


def _refine_level(mesh: _Mesh, edge_s: np.ndarray, vertex_s: np.ndarray, quads: bool,
                  linear: bool) -> tuple[_Level, _Mesh, np.ndarray, np.ndarray, np.ndarray]:
    """(stencils, child mesh, parent face of each child face, child edge sharpness, child vertex
    sharpness). Child vertices: the vertex points first
    (so a vertex keeps its index through the levels), then face points (quads only), then edge
    points."""
    V, F, E = mesh.n_vertices, mesh.counts.size, mesh.n_edges
    C = mesh.corners.size
    corner_face = mesh.face_of_corner
    fp_base = V
    ep_base = V + F if quads else V
    n_child = ep_base + E
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    wts: list[np.ndarray | float] = []

    def add(r: np.ndarray, c: np.ndarray, w: np.ndarray | float) -> None:
        rows.append(r)
        cols.append(c)
        wts.append(w)

    faces: Stencil | None = None
    if quads:
        faces = Stencil.build(corner_face, mesh.corners, 1.0 / mesh.counts[corner_face], F)
        add(fp_base + np.arange(F), V + np.arange(F), 1.0)  # face points pass through

    # Edge points: midpoint, blended toward the smooth rule where the edge is smooth (two faces).
    smooth_ok = (mesh.edge_faces == 2) & ~linear
    sharpness = np.where(smooth_ok, np.clip(edge_s, 0.0, 1.0), 1.0)
    e = np.arange(E)
    if linear:
        add(ep_base + e, mesh.edge_a, 0.5)
        add(ep_base + e, mesh.edge_b, 0.5)
    else:
        # the two faces (or the two opposite vertices for Loop) of each edge, by the corners using it
        c0 = np.minimum(mesh.edge_first, C - 1)
        c1 = np.maximum(mesh.edge_last, 0)
        s = sharpness
        if quads:
            w_mid = s * 0.5 + (1.0 - s) * 0.25
            add(ep_base + e, mesh.edge_a, w_mid)
            add(ep_base + e, mesh.edge_b, w_mid)
            add(ep_base + e, V + corner_face[c0], (1.0 - s) * 0.25)
            add(ep_base + e, V + corner_face[c1], (1.0 - s) * 0.25)
        else:
            w_mid = s * 0.5 + (1.0 - s) * 0.375
            add(ep_base + e, mesh.edge_a, w_mid)
            add(ep_base + e, mesh.edge_b, w_mid)
            add(ep_base + e, mesh.corners[mesh.prev_corner[c0]], (1.0 - s) * 0.125)
            add(ep_base + e, mesh.corners[mesh.prev_corner[c1]], (1.0 - s) * 0.125)

    # Vertex points.
    v = np.arange(V)
    if linear:
        add(v, v, 1.0)
    else:
        rule_p, sharp_p = _vertex_rules(mesh, edge_s, vertex_s, 0.0)
        rule_c, sharp_c = _vertex_rules(mesh, edge_s, vertex_s, 1.0)
        w = _transition_weight(mesh, edge_s, vertex_s, sharp_p)
        # weight of each rule per vertex: parent rule w, child rule 1 - w (the same rule: all of it)
        weight = np.zeros((V, 3))
        same = rule_p == rule_c
        weight[v, rule_p] += np.where(same, 1.0, w)
        weight[v, rule_c] += np.where(same, 0.0, 1.0 - w)
        n = np.maximum(mesh.valence, 1).astype(np.float64)
        ws = weight[:, 0]
        vi, nb = _neighbour_entries(mesh)
        if quads:
            add(v, v, ws * (n - 2.0) / n)
            add(vi, nb, (ws / n**2)[vi])
            add(mesh.corners, V + corner_face, (ws / n**2)[mesh.corners])
        else:
            beta = (0.625 - (0.375 + 0.25 * np.cos(2.0 * np.pi / n)) ** 2) / n
            add(v, v, ws * (1.0 - n * beta))
            add(vi, nb, (ws * beta)[vi])
        wc = weight[:, 1]
        for rule, sharp in ((rule_p, sharp_p), (rule_c, sharp_c)):
            # the crease rule uses the two sharp edges of the level the rule belongs to
            pick = rule == 1
            if not pick.any():
                continue
            vi, nb = _neighbour_entries(mesh, sharp)
            share = np.where(pick, wc, 0.0) * np.where((rule_p == 1) & (rule_c == 1), 0.5, 1.0)
            add(v, v, share * 0.75)
            add(vi, nb, share[vi] * 0.125)
        add(v, v, weight[:, 2])
    vertices = Stencil.gather(rows, cols, wts, n_child)

    # Child faces: per parent corner k, [vertex k, edge point k, (face point,) edge point k-1].
    # Child edges, known without sorting: the halves of parent edge e are 2e (at edge_a) and 2e+1
    # (at edge_b); then one inner edge per parent corner c, 2E + c: from edge point k to the face
    # point (Catmull-Clark) or to edge point k-1 (Loop).
    ce = mesh.corner_edge
    cp = mesh.prev_corner
    edge_k = ep_base + ce
    edge_prev = ep_base + ce[cp]
    half_out = 2 * ce + (mesh.edge_a[ce] != mesh.corners)
    half_in = 2 * ce[cp] + (mesh.edge_a[ce[cp]] != mesh.corners)
    inner = 2 * E + np.arange(C)
    ep = ep_base + np.arange(E)
    half_a = np.stack([mesh.edge_a, ep], axis=1).ravel()
    half_b = np.stack([ep, mesh.edge_b], axis=1).ravel()
    if quads:
        corners = np.stack([mesh.corners, edge_k, fp_base + corner_face, edge_prev], axis=1).ravel()
        counts = np.full(C, 4, dtype=np.int64)
        parent = corner_face
        corner_edge = np.stack([half_out, inner, inner[cp], half_in], axis=1).ravel()
        inner_b = fp_base + corner_face
    else:
        corner_tris = np.stack([mesh.corners, edge_k, edge_prev], axis=1)
        centre = edge_k.reshape(-1, 3)  # triangles only: corners 3f, 3f+1, 3f+2
        corners = np.concatenate([corner_tris.ravel(), centre.ravel()])
        counts = np.full(C + F, 3, dtype=np.int64)
        parent = np.concatenate([corner_face, np.arange(F)])
        corner_edge = np.concatenate([np.stack([half_out, inner, half_in], axis=1).ravel(),
                                      inner[mesh.next_corner]])
        inner_b = edge_prev
    edges = (corner_edge, np.concatenate([half_a, edge_k]), np.concatenate([half_b, inner_b]))
    child_edge_s = np.concatenate([np.repeat(np.maximum(edge_s - 1.0, 0.0), 2), np.zeros(C)])
    child_vertex_s = np.concatenate([np.maximum(vertex_s - 1.0, 0.0), np.zeros(n_child - V)])
    child = _Mesh(counts, corners, n_child, edges)
    return _Level(faces, vertices), child, parent, child_edge_s, child_vertex_s


# -- the refiner ---------------------------------------------------------------------------------------


class Refiner:
    """Uniform refinement of one topology to `level`, with the stencils to refine points again.

    counts (F,), indices (C,): the cage's faces (every face >= 3 vertices) over `n_points` points.
    scheme: ``catmullClark``, ``loop`` (triangles only: else ValueError) or ``bilinear``; `linear`
    forces bilinear weights on the scheme's split (face-varying ``all`` data). `sharpness`: creases
    and corners. `boundary`: interpolateBoundary. `hole`: (F,) bool, the cage's hole faces.
    `pinned`: (n_points,) bool, extra infinitely sharp corners (the face-varying rules use it).

    After construction: ``counts``/``indices`` of the refined faces (all quads, or all triangles for
    Loop), ``parent`` (the cage face of each refined face), ``hole`` (refined faces not to draw),
    ``n_vertices`` (refined vertex count; the first `n_points` are the cage vertices' descendants).
    """

    def __init__(
        self,
        counts: np.ndarray,
        indices: np.ndarray,
        n_points: int,
        scheme: str,
        level: int,
        sharpness: Sharpness | None = None,
        boundary: str = "edgeAndCorner",
        hole: np.ndarray | None = None,
        pinned: np.ndarray | None = None,
        linear: bool = False,
        normals: bool = True,
    ) -> None:
        counts = np.asarray(counts, dtype=np.int64)
        indices = np.asarray(indices, dtype=np.int64)
        if scheme not in SCHEMES:
            raise ValueError(f"unknown subdivision scheme {scheme!r}")
        if scheme == "loop" and (counts != 3).any():
            raise ValueError("the Loop scheme needs a triangle mesh")
        self.scheme = scheme
        self.level = int(level)
        quads = scheme != "loop"
        linear = linear or scheme == "bilinear"
        mesh = _Mesh(counts, indices, n_points)
        sharp = sharpness or Sharpness()
        edge_s = np.zeros(mesh.n_edges)
        if len(sharp.edges):
            ids = mesh.edge_ids(sharp.edges)
            ok = ids >= 0
            np.maximum.at(edge_s, ids[ok], sharp.edge_sharpness[ok])
        edge_s[mesh.edge_faces != 2] = np.inf  # boundary and non-manifold edges
        vertex_s = np.zeros(n_points)
        if len(sharp.corners):
            np.maximum.at(vertex_s, sharp.corners, sharp.corner_sharpness)
        faces_at = np.bincount(indices, minlength=n_points)
        on_boundary = np.zeros(n_points, dtype=bool)
        on_boundary[mesh.edge_a[mesh.edge_faces == 1]] = True
        on_boundary[mesh.edge_b[mesh.edge_faces == 1]] = True
        if boundary == "edgeAndCorner":
            vertex_s[on_boundary & (faces_at == 1)] = np.inf
        elif boundary == "pinBoundary":  # face-varying ``boundaries``: every boundary value stays
            vertex_s[on_boundary] = np.inf
        if pinned is not None:
            vertex_s[np.asarray(pinned, dtype=bool)] = np.inf
        hidden = np.zeros(counts.size, dtype=bool) if hole is None else np.asarray(hole, dtype=bool).copy()
        if boundary == "none":
            touches = np.zeros(counts.size, dtype=bool)
            np.logical_or.at(touches, mesh.face_of_corner, on_boundary[indices])
            hidden |= touches

        self.levels: list[_Level] = []
        parent = np.arange(counts.size)
        for _ in range(self.level):
            step, mesh, child_parent, edge_s, vertex_s = _refine_level(mesh, edge_s, vertex_s, quads, linear)
            self.levels.append(step)
            parent = parent[child_parent]
            edge_s[mesh.edge_faces != 2] = np.inf
        self.counts = mesh.counts
        self.indices = mesh.corners
        self.parent = parent
        self.hole = hidden[parent]
        self.n_vertices = mesh.n_vertices
        self.n_points = n_points
        self._limit_and_normals(mesh, edge_s, vertex_s, quads, linear, normals)

    # -- limit -------------------------------------------------------------------------------------

    def _limit_and_normals(self, mesh: _Mesh, edge_s: np.ndarray, vertex_s: np.ndarray, quads: bool,
                           linear: bool, normals: bool) -> None:
        V = mesh.n_vertices
        v = np.arange(V)
        size = int(mesh.counts[0]) if mesh.counts.size and (mesh.counts == mesh.counts[0]).all() else 0
        self._size = size
        self._mesh: _Mesh | None = mesh if size not in (3, 4) else None  # level 0 only
        index = np.int32 if max(V, mesh.corners.size) < 2**31 - 1 else np.int64
        self.indices = self.indices.astype(index)
        rule, sharp = _vertex_rules(mesh, edge_s, vertex_s, 0.0)
        if linear or self.level == 0:
            rule = np.full(V, 2)
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        wts: list[np.ndarray] = []
        valence = mesh.valence
        n = np.maximum(valence, 1).astype(np.float64)
        smooth = rule == 0
        vi, nb = _neighbour_entries(mesh)
        if quads:
            den = n * (n + 5.0)
            rows += [v, vi, mesh.corners]
            cols += [v, nb, mesh.corners[(mesh.next_corner[mesh.next_corner])]]
            wts += [np.where(smooth, n * n / den, 0.0), np.where(smooth, 4.0 / den, 0.0)[vi],
                    np.where(smooth, 1.0 / den, 0.0)[mesh.corners]]
        else:
            beta = (0.625 - (0.375 + 0.25 * np.cos(2.0 * np.pi / n)) ** 2) / n
            gamma = 1.0 / (n + 3.0 / (8.0 * beta))
            rows += [v, vi]
            cols += [v, nb]
            wts += [np.where(smooth, 1.0 - n * gamma, 0.0), np.where(smooth, gamma, 0.0)[vi]]
        crease = rule == 1
        ci, cn = _neighbour_entries(mesh, sharp)
        rows += [v, ci]
        cols += [v, cn]
        wts += [np.where(crease, 4.0 / 6.0, 0.0) + (rule == 2), np.where(crease, 1.0 / 6.0, 0.0)[ci]]
        self.limit = Stencil.gather(rows, cols, wts, V)
        self._exact = np.zeros(V, dtype=bool)
        self._tangent_weights = np.zeros((0, 4), dtype=np.float32)
        self._out_to = self._diagonal = self._sector = np.zeros(0, dtype=index)
        if not normals:  # face-varying refiners: values only
            return

        # Rings around each vertex: corner c at vertex V in face (V, e, d, p) (or (V, e, p));
        # the next corner around V is the one whose outgoing edge goes to p.
        C = mesh.corners.size
        out_to = mesh.corners[mesh.next_corner]
        crosses = mesh.corner_edge[mesh.prev_corner]  # the edge (p, V)
        # the other corner on that edge, at V in the neighbouring face (when two faces share it
        # with opposite windings)
        other = mesh.edge_first[crosses] + mesh.edge_last[crosses] - mesh.prev_corner
        other = np.clip(other, 0, max(C - 1, 0))
        found = (mesh.edge_faces[crosses] == 2) & (mesh.corners[other] == mesh.corners)
        nxt = np.where(found, other, -1)
        # a link between corner c and nxt[c] crosses edge (V, p): it joins the two faces' sectors
        # unless that edge is sharp
        link = found & ~sharp[crosses] if not linear else found & np.zeros(C, dtype=bool)
        # Sector labels: one per vertex without sharp edges (its first corner); around the others,
        # by repeated minimum along the links (at most the largest valence rounds).
        n_sharp = (np.bincount(mesh.edge_a[sharp], minlength=V) + np.bincount(mesh.edge_b[sharp], minlength=V))
        first_corner = np.full(V, C)
        np.minimum.at(first_corner, mesh.corners, np.arange(C))
        split = n_sharp[mesh.corners] > 0
        label = np.where(split, np.arange(C), first_corner[mesh.corners])
        src = np.flatnonzero(link & split)
        dst = nxt[src]
        for _ in range(int(valence.max(initial=0)) + 1):
            new = label.copy()
            np.minimum.at(new, dst, label[src])
            np.minimum.at(new, src, label[dst])
            if np.array_equal(new, label):
                break
            label = new
        self._sector = label.astype(index)

        # Limit tangents at smooth vertices whose ring closes (ring positions by walking nxt).
        faces_at = np.bincount(mesh.corners, minlength=V)
        closed = smooth & (faces_at == valence) & (faces_at >= 3) & (first_corner < C)
        self._out_to = out_to.astype(index)
        self._diagonal = (mesh.corners[mesh.next_corner[mesh.next_corner]] if quads else out_to).astype(index)
        self._exact, self._tangent_weights = _ring_weights(np.where(closed, first_corner, -1), nxt, faces_at, quads)

    # -- applying ----------------------------------------------------------------------------------

    def refine_vertex(self, values: np.ndarray) -> np.ndarray:
        """(n_vertices, ...) limit values of per-cage-vertex `values` (n_points, ...)."""
        out = np.asarray(values, dtype=np.float64)
        for step in self.levels:
            out = step.apply(out)
        return self.limit.apply(out)

    def refine_points(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(limit positions (n_vertices, 3), unit normals per refined face corner (len(indices), 3))
        of cage `points` (n_points, 3): the cheap call for new points of the same topology."""
        control = np.asarray(points, dtype=np.float64)
        for step in self.levels:
            control = step.apply(control)
        limit = self.limit.apply(control)
        return limit, self._normals(control, limit)

    def _normals(self, control: np.ndarray, limit: np.ndarray) -> np.ndarray:
        size = self._size
        if size not in (3, 4):  # level 0 of a polygon mesh: the faces' Newell normals, per vertex
            mesh = self._mesh
            assert mesh is not None
            p = limit[mesh.corners]
            terms = np.cross(p, limit[mesh.corners[mesh.next_corner]])
            face = np.stack([np.bincount(mesh.face_of_corner, terms[:, k], mesh.counts.size) for k in range(3)], 1)
            at = np.stack([np.bincount(mesh.corners, face[mesh.face_of_corner, k], mesh.n_vertices)
                           for k in range(3)], 1)[mesh.corners]
            length = np.linalg.norm(at, axis=1, keepdims=True)
            return np.where(length > 1e-300, at / np.maximum(length, 1e-300), np.array([0.0, 1.0, 0.0]))
        return _corner_normals(self.indices, size, np.ascontiguousarray(control), np.ascontiguousarray(limit),
                               self._sector, self._exact, self._tangent_weights, self._out_to, self._diagonal)

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays this refiner keeps (what a RefinerCache counts)."""
        arrays = [self.counts, self.indices, self.parent, self.hole, self._sector, self._exact,
                  self._tangent_weights, self._out_to, self._diagonal]
        for stencil in [self.limit] + [s for step in self.levels for s in (step.faces, step.vertices) if s]:
            arrays += [stencil.rows, stencil.cols, stencil.weights]
        return sum(a.nbytes for a in arrays)


def scene_level_cap(stage: Any, time: Any, budget: int = SCENE_FACE_BUDGET) -> int | None:
    """The highest default level at which every subdivision surface of `stage` at that level
    together has at most `budget` faces (their cage faces times 4^level), or None when no cap is
    needed (at DEFAULT_MAX_LEVEL they fit); 0 (the cages) from MANY_SURFACES surfaces on. One cheap
    read of each Mesh's scheme and face count before the meshes are converted, so the cap does not
    depend on the order they come in."""
    from pxr import Usd, UsdGeom

    faces = 0
    surfaces = 0
    predicate = Usd.TraverseInstanceProxies(Usd.PrimIsDefined & Usd.PrimIsActive & ~Usd.PrimIsAbstract)
    seen: set[str] = set()
    for prim in Usd.PrimRange.Stage(stage, predicate):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        if str(mesh.GetSubdivisionSchemeAttr().Get(time)) in ("none", "None", ""):
            continue
        source = prim.GetPrimInPrototype() if prim.IsInstanceProxy() else prim
        key = str(source.GetPath())
        if key in seen:  # an instance's mesh is refined once
            continue
        seen.add(key)
        surfaces += 1
        counts = mesh.GetFaceVertexCountsAttr().Get(time)
        faces += 4 * len(counts) if counts is not None else 0  # the first level makes quads of n-gons
    if surfaces >= MANY_SURFACES:
        return 0
    if faces == 0 or faces * 4 ** (DEFAULT_MAX_LEVEL - 1) <= budget:
        return None
    level = DEFAULT_MAX_LEVEL
    while level > 0 and faces * 4 ** (level - 1) > budget:
        level -= 1
    return level


class RefinerCache:
    """Refiners of one load (or one animation), by a hash of what they were built from (face sizes,
    indices, scheme, level, creases, boundary rule, holes). While in use (a load) the least
    recently used are dropped only past `limit_bytes` (default 2 GiB); :meth:`trim` then drops them
    down to `keep_bytes` (default 256 MiB: what a loaded scene keeps for re-placing animated
    points; the chess set's 16 refiners hold about 420 MB). A Refiner a caller holds stays valid
    when the cache drops it."""

    def __init__(self, keep_bytes: int = 256 << 20, limit_bytes: int = 2 << 30) -> None:
        self.keep_bytes = keep_bytes
        self.limit_bytes = limit_bytes
        self._items: OrderedDict[bytes, Refiner] = OrderedDict()
        self._bytes = 0
        #: The highest level the default rule may pick for this scene (scene_level_cap; None: none).
        self.level_cap: int | None = None
        #: how many refiners were built and how many found (for tests and benchmarks)
        self.built = 0
        self.hits = 0

    def get(self, counts: np.ndarray, indices: np.ndarray, n_points: int, scheme: str, level: int,
            sharpness: Sharpness | None = None, boundary: str = "edgeAndCorner", hole: np.ndarray | None = None,
            pinned: np.ndarray | None = None, linear: bool = False, normals: bool = True) -> Refiner:
        """The Refiner of these arguments (see Refiner), built the first time."""
        digest = hashlib.blake2b(digest_size=20)
        for array in (counts, indices):
            digest.update(np.ascontiguousarray(array, dtype=np.int64).tobytes())
            digest.update(b"|")
        digest.update(f"{n_points}|{scheme}|{level}|{boundary}|{linear}|{normals}|".encode())
        s = sharpness or Sharpness()
        for arr in (s.edges, s.edge_sharpness, s.corners, s.corner_sharpness, hole, pinned):
            digest.update(b"-" if arr is None else np.ascontiguousarray(arr).tobytes())
            digest.update(b"|")
        key = digest.digest()
        found = self._items.get(key)
        if found is not None:
            self._items.move_to_end(key)
            self.hits += 1
            return found
        refiner = Refiner(counts, indices, n_points, scheme, level, sharpness, boundary, hole, pinned, linear, normals)
        self.built += 1
        self._items[key] = refiner
        self._bytes += refiner.nbytes
        self._drop(self.limit_bytes)
        return refiner

    def trim(self) -> RefinerCache:
        """Drop the least recently used refiners down to `keep_bytes`; returns the cache."""
        self._drop(self.keep_bytes)
        return self

    def _drop(self, limit: int) -> None:
        while self._bytes > limit and len(self._items) > 1:
            _, dropped = self._items.popitem(last=False)
            self._bytes -= dropped.nbytes

    @property
    def nbytes(self) -> int:
        """Bytes the kept refiners hold."""
        return self._bytes
