"""UsdSkel -> Skin: the skinned meshes of a stage, and their pose at a time code.

At load, :class:`SkelScene` (one per Converter) finds each Mesh's skeleton with UsdSkel's own
queries: the SkelRoot above the mesh (``UsdSkel.Root.Find``) is populated into a ``UsdSkel.Cache``
once, ``ComputeSkelBindings`` gives each Skeleton's ``SkeletonQuery`` and the ``SkinningQuery`` of
every mesh it deforms. :meth:`SkelScene.skin` then builds the entity's
:class:`~engine.components.render.Skin` and a :class:`SkelBinding`, the handle that poses it
(:func:`evaluate`, called by engine/systems/skinning.py each frame).

What is read, and how (UsdSkel's rules; "Schemas" and "Skinning" in the UsdSkel docs,
https://openusd.org/release/api/_usd_skel__schemas.html):

- Joint influences: ``SkinningQuery.ComputeVaryingJointInfluences`` (constant interpolation is
  expanded to every point, ``elementSize`` influences a point), indices remapped from the mesh's
  own ``skel:joints`` order to the skeleton's with its joint mapper (``GetJointMapper().Remap`` of
  the skeleton's joint numbers). The GPU takes 4 influences a vertex: more are cut to the 4
  heaviest; then every row is renormalised to sum 1 (negative weights clamped to 0). UsdSkel itself
  does not renormalise, so an asset whose weights do not sum to 1 is drawn as if they did.
- ``primvars:skel:geomBindTransform``, ``skel:skinningMethod`` (classicLinear / dualQuaternion).
- The pose: ``SkeletonQuery.ComputeSkinningTransforms(time)``, converted to numpy in one call; with
  no animation source UsdSkel gives the rest pose (``restTransforms``); a skeleton without rest
  transforms either is drawn in its bind pose (identity skinning transforms).
- Where the skinned points land: UsdSkel skins into skeleton space and ignores the mesh's own
  transform (``p_world = skelLocalToWorld * sum_j w_j * skinning_j * geomBind * p``), so
  ``Skin.skel_to_mesh`` is ``inverse(mesh localToWorld) * skel localToWorld`` at the time code:
  drawn with the mesh entity's world matrix, the character stands where usdview shows it.
- Blend shapes (``skel:blendShapes`` / ``skel:blendShapeTargets``): weights from the animation
  (``AnimQuery.ComputeBlendShapeWeights``, remapped by the skinning query's blend shape mapper),
  turned into sub-shape weights by ``BlendShapeQuery.ComputeSubShapeWeights`` (UsdSkel's inbetween
  rule: the weight is interpolated between the two nearest of rest (0), the inbetweens and the
  primary shape (1), extrapolated beyond), then applied on the CPU with numpy to the rest points
  (``offsets`` at ``pointIndices``, or at every point) and to the normals (``normalOffsets``,
  renormalised); MeshData is replaced in place and its version bumped, so the GPU re-uploads it.
  Tangents and computed (unauthored) normals are not updated by blend shapes.

MeshData vertices are not USD points: engine/scene/mesh.py triangulates per face corner and welds
bit-identical corners. Which point each vertex came from is recovered here
(:func:`vertex_points`) by running the same corner rules on faceVertexCounts / faceVertexIndices /
holeIndices / orientation (fans from each face's first corner) and matching the triangles so made
against MeshData's triangles by the exact float32 bits of their three corner positions (positions are
copied from the points, so they are bit-equal): triangles carry each corner's identity, so two
coincident points (a UV seam split by an exporter) are told apart by the faces they belong to, and
the GeomSubset reordering of triangles does not matter. Where the weld merged corners of two
coincident points (same position, normal, UV) the vertex is one and takes one point's influences:
a warning counts the vertices whose points' influences differ. When the triangles do not match,
vertices are matched by position alone (the same rule for coincident points), and a vertex matching
no point leaves the mesh unskinned (one warning).

Subdivision surfaces (MeshRead.refined, engine/scene/subdiv.py) are posed on the CPU instead
(``Skin.on_gpu`` False): their cage, blend shapes applied, is skinned by UsdSkel's own
``ComputeSkinnedPoints`` and refined again by the surface's stencils (mesh.refined_vertices) into the
MeshData each time the pose changes, as Hydra skins the points and then refines them; skinning the
refined vertices with refined weights would differ by a quarter of the limb's length on a coarse cage.

Broken bindings (a joint index outside the joints, influences that do not fit the points, no
skeleton joints) give one warning naming the prim, and the mesh is drawn unskinned, as authored.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from pxr import Tf, Usd, UsdGeom, UsdSkel, Vt

from engine.components.render import MeshData, Skin
from engine.scene.mesh import MeshRead, refined_vertices
from engine.scene.problems import Problems
from engine.scene.usd_text import safe_text

log = logging.getLogger(__name__)

#: Joint influences per vertex on the GPU (one ivec4 and one vec4 attribute).
INFLUENCES = 4


@dataclass(slots=True, eq=False)
class BlendShapes:
    """A mesh's blend shapes, read once. query: UsdSkel.BlendShapeQuery. point_indices: per blend
    shape, (P_b,) int64 points it moves (None: every point). offsets, normal_offsets: per sub-shape
    (UsdSkel's numbering), (P_b, 3) float64 or None. mapper: the skinning query's blend shape mapper
    (animation order -> the mesh's order), or None for the same order."""

    query: Any
    point_indices: list[np.ndarray | None]
    offsets: list[np.ndarray | None]
    normal_offsets: list[np.ndarray | None]
    mapper: Any = None


@dataclass(slots=True, eq=False)
class SkelBinding:
    """What poses one Skin: UsdSkel's queries and the rest data the pose starts from.

    vertex_point: (N,) int64 the USD point of each MeshData vertex (None for a subdivision surface,
    whose vertices are refined from the points: MeshRead.refined). rest_points: (P, 3) float64 the
    mesh's authored points. rest_normals: (N, 3) float32 MeshData's normals as read. mesh: the
    MeshData this skin deforms (blend shapes write into it). time_varying: whether the pose may
    change with time (animated joints, blend shape weights or transforms). last_time: the time code
    last evaluated (None: never). stage: the Usd.Stage, held so that the queries stay valid (UsdSkel's
    queries do not keep their stage alive).
    """

    path: str
    skeleton: str
    skel_query: Any
    skinning_query: Any
    mesh_prim: Any
    skel_prim: Any
    vertex_point: np.ndarray | None
    rest_points: np.ndarray
    rest_normals: np.ndarray
    mesh: MeshData
    joint_count: int
    #: what engine/scene/mesh.py read (its ``refined`` places a subdivision surface's vertices)
    read: Any = None
    animation: str | None = None
    #: blend shapes without joint influences: no skinning transform, the points stay in mesh space
    blend_only: bool = False
    blend: BlendShapes | None = None
    time_varying: bool = False
    last_time: float | None = None
    stage: Any = None
    #: (sorted joint of each influence (L,), its vertex (L,), start of each joint's run (R,), joints (R,))
    by_joint: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
    #: (the positions array they were made from, (R, 3) lows, (R, 3) highs): per-joint bind boxes
    joint_boxes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    #: the blend shape weights last applied ((B,) float32), None: none yet
    last_weights: np.ndarray | None = field(default=None)


@dataclass(slots=True)
class Pose:
    """A skeleton's pose at one time code: matrices (J, 4, 4) float64 skinning transforms (column
    vectors), skel_to_mesh (4, 4), blend shape weights (B,) float32 in the mesh's order or None."""

    matrices: np.ndarray
    skel_to_mesh: np.ndarray
    weights: np.ndarray | None = None


class SkelScene:
    """The UsdSkel bindings of one stage, found lazily per SkelRoot (see the module docstring)."""

    def __init__(self, stage: Any, time: Any, problems: Problems) -> None:
        self.stage = stage
        self.time = time
        self.problems = problems
        self._cache: Any = None
        #: SkelRoot path -> {mesh prim path: (skeleton query, skinning query)}
        self._roots: dict[str, dict[str, tuple[Any, Any]]] = {}

    def skin(self, prim: Any, read: MeshRead) -> Skin | None:
        """The Skin of Mesh `prim` read as `read` (engine/scene/mesh.py), or None when no skeleton
        deforms it (or its binding is broken: one warning)."""
        if not prim.IsA(UsdGeom.Mesh) or not prim.HasAPI(UsdSkel.BindingAPI):
            return None
        path = str(prim.GetPath())
        root = UsdSkel.Root.Find(prim)
        if not root:
            if UsdSkel.BindingAPI(prim).GetJointIndicesPrimvar().HasAuthoredValue():
                self.problems.warn(f"{path}: has joint influences but no SkelRoot above it; drawn unskinned", path)
            return None
        targets = self._bindings(root)
        found = targets.get(path)
        if found is None:
            binding = UsdSkel.BindingAPI(prim)
            if binding.GetJointIndicesPrimvar().HasAuthoredValue() or binding.GetSkeletonRel().HasAuthoredTargets():
                self.problems.warn(
                    f"{path}: UsdSkel found no valid skeleton binding for it (see USD's message; a missing "
                    "skel:skeleton, or influences that do not fit its points); drawn unskinned", path)
            return None
        skel_query, skinning_query = found
        try:
            skin = _make_skin(path, prim, read, skel_query, skinning_query, self.time, self.problems, self.stage)
        except _Broken as error:
            self.problems.warn(f"{path}: {error}; drawn unskinned", path)
            return None
        except Tf.ErrorException as error:  # UsdSkel refused a value: the mesh is still drawn
            self.problems.warn(f"{path}: UsdSkel could not read its skinning ({safe_text(error)}); drawn unskinned",
                               path)
            return None
        return skin

    def _bindings(self, root: Any) -> dict[str, tuple[Any, Any]]:
        key = str(root.GetPath())
        if key not in self._roots:
            if self._cache is None:
                self._cache = UsdSkel.Cache()
            predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
            self._cache.Populate(root, predicate)
            out: dict[str, tuple[Any, Any]] = {}
            for binding in self._cache.ComputeSkelBindings(root, predicate):
                skel_query = self._cache.GetSkelQuery(binding.GetSkeleton())
                if not skel_query:
                    continue
                for target in binding.GetSkinningTargets():
                    out[str(target.GetPrim().GetPath())] = (skel_query, target)
            self._roots[key] = out
        return self._roots[key]


class _Broken(Exception):
    """A skinning binding that cannot be drawn (the message says why)."""


def _make_skin(path: str, prim: Any, read: MeshRead, skel_query: Any, skinning_query: Any, time: Any,
               problems: Problems, stage: Any) -> Skin:
    data = read.data
    source = prim.GetPrimInPrototype() if prim.IsInstanceProxy() else prim
    mesh = UsdGeom.Mesh(source)
    raw_points = mesh.GetPointsAttr().Get(time)
    points = np.asarray(raw_points if raw_points is not None else [], dtype=np.float64).reshape(-1, 3)
    joint_count = len(skel_query.GetJointOrder())
    blend_only = not skinning_query.HasJointInfluences() and skinning_query.HasBlendShapes()
    if blend_only:  # blend shapes without joints: the points stay in the mesh's space (UsdSkel)
        joints4 = np.zeros((len(points), INFLUENCES), dtype=np.int32)
        weights4 = np.zeros((len(points), INFLUENCES), dtype=np.float32)
        weights4[:, 0] = 1.0
        joint_count = 1
    else:
        joints4, weights4 = _influences(path, skel_query, skinning_query, len(points), time, problems)

    refined = getattr(read, "refined", None)
    vertex_point: np.ndarray | None = None
    if refined is not None:  # a subdivision surface: posed on the CPU (pose), no GPU influences
        vertex_joints = np.zeros((len(data.positions), INFLUENCES), dtype=np.int32)
        vertex_weights = np.zeros((len(data.positions), INFLUENCES), dtype=np.float32)
        vertex_weights[:, 0] = 1.0
    else:
        vertex_point, ambiguous = vertex_points(mesh, time, data, points, influence_key(joints4, weights4))
        if vertex_point is None:
            raise _Broken("its drawn vertices could not be matched to its points")
        if ambiguous:
            problems.warn(f"{path}: {ambiguous} vertices sit where several points with different joint "
                          "influences do; each takes the first one's", path)
        vertex_joints, vertex_weights = joints4[vertex_point], weights4[vertex_point]
    skel_prim = skel_query.GetSkeleton().GetPrim()
    anim = skel_query.GetAnimQuery()
    binding = SkelBinding(
        path=path, skeleton=str(skel_prim.GetPath()), skel_query=skel_query, skinning_query=skinning_query,
        mesh_prim=prim, skel_prim=skel_prim, vertex_point=vertex_point, rest_points=points, read=read,
        rest_normals=np.array(data.normals, dtype=np.float32), mesh=data, joint_count=joint_count,
        animation=str(anim.GetPrim().GetPath()) if anim else None, stage=stage, blend_only=blend_only,
    )
    binding.blend = _blend_shapes(path, prim, skinning_query, len(points), time, problems)
    binding.time_varying = _time_varying(binding)
    binding.by_joint = _by_joint(vertex_joints, vertex_weights)
    method = str(skinning_query.GetSkinningMethod())
    skin = Skin(
        joints=np.ascontiguousarray(vertex_joints, dtype=np.int32),
        weights=np.ascontiguousarray(vertex_weights, dtype=np.float32),
        matrices=np.tile(np.eye(4, dtype=np.float32), (joint_count, 1, 1)),
        geom_bind=np.eye(4) if blend_only else np.array(skinning_query.GetGeomBindTransform(time), dtype=np.float64).T,
        dual_quaternion=method == str(UsdSkel.Tokens.dualQuaternion),
        on_gpu=refined is None,
        key=path,
        binding=binding,
    )
    if method not in (str(UsdSkel.Tokens.classicLinear), str(UsdSkel.Tokens.dualQuaternion)):
        problems.warn(f"{path}.skel:skinningMethod = {method!r} is not a skinning method; using classicLinear", path)
    pose(skin, _time_value(time))
    return skin


def _influences(path: str, skel_query: Any, skinning_query: Any, n_points: int, time: Any,
                problems: Problems) -> tuple[np.ndarray, np.ndarray]:
    """((P, 4) int32 skeleton joints, (P, 4) float32 weights) of the mesh's points (see the module
    docstring); _Broken when they cannot be drawn."""
    joint_count = len(skel_query.GetJointOrder())
    if joint_count == 0:
        raise _Broken(f"its skeleton {skel_query.GetSkeleton().GetPrim().GetPath()} has no joints")
    if not skinning_query.HasJointInfluences():
        raise _Broken("it is bound to a skeleton but has no joint influences (skel:jointIndices, skel:jointWeights)")
    influences = skinning_query.ComputeVaryingJointInfluences(n_points, time)
    if not influences or influences[0] is None:
        raise _Broken(f"its skel:jointIndices / skel:jointWeights do not fit its {n_points} points "
                      f"({skinning_query.GetNumInfluencesPerComponent()} influences each, "
                      f"{skinning_query.GetInterpolation()} interpolation)")
    indices = np.asarray(influences[0], dtype=np.int64)
    weights = np.asarray(influences[1], dtype=np.float64)
    per_point = skinning_query.GetNumInfluencesPerComponent()
    if per_point < 1 or indices.size != n_points * per_point or weights.size != indices.size:
        raise _Broken(f"its {indices.size} joint indices and {weights.size} weights do not make "
                      f"{per_point} per point for its {n_points} points")
    indices = indices.reshape(n_points, per_point)
    weights = weights.reshape(n_points, per_point)
    mesh_joints = skinning_query.GetJointOrder()
    local_count = len(mesh_joints) if mesh_joints else joint_count
    used = weights != 0.0
    bad = (indices < 0) | (indices >= local_count)  # UsdSkel refuses these whatever their weight
    if bad.any():
        first = int(indices[bad][0])
        raise _Broken(f"skel:jointIndices: {int(bad.sum())} influences name joints outside its {local_count} "
                      f"joints (e.g. {first})")
    mapper = skinning_query.GetJointMapper()
    if mapper is not None and not mapper.IsNull() and not mapper.IsIdentity():
        skel_of_local = np.asarray(
            mapper.Remap(Vt.IntArray(list(range(joint_count))), Vt.IntArray(), 1, -1), dtype=np.int64
        )
        indices = np.where(used, skel_of_local[np.clip(indices, 0, local_count - 1)], 0)
        unknown = used & (indices < 0)
        if unknown.any():
            problems.warn(f"{path}: skel:joints names {int((skel_of_local < 0).sum())} joints its skeleton lacks; "
                          "their influences are dropped", path)
            weights = np.where(unknown, 0.0, weights)
            indices = np.maximum(indices, 0)
    else:
        indices = np.where(used, indices, 0)
    return reduce_influences(indices, weights, INFLUENCES)


def _time_value(time: Any) -> float:
    """Usd.TimeCode `time` as a float (NaN for the default time)."""
    if time.IsDefault():
        return float("nan")
    value = float(time.GetValue())
    return value if np.isfinite(value) else float("nan")


def _usd_time(time: float) -> Any:
    return Usd.TimeCode.Default() if time != time else Usd.TimeCode(time)  # NaN: the default time


def reduce_influences(indices: np.ndarray, weights: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """((P, k) int32 joints, (P, k) float32 weights): the k heaviest influences of each row (padded
    with joint 0 at weight 0), heaviest first, negative weights clamped to 0, renormalised to sum 1
    (a row of zero weights stays zero: the point does not move with any joint)."""
    n, m = indices.shape
    w = np.maximum(weights, 0.0)
    order = np.argsort(-w, axis=1, kind="stable")[:, :k]
    rows = np.arange(n)[:, None]
    top_w, top_j = w[rows, order], indices[rows, order]
    if m < k:
        top_w = np.concatenate([top_w, np.zeros((n, k - m))], axis=1)
        top_j = np.concatenate([top_j, np.zeros((n, k - m), dtype=top_j.dtype)], axis=1)
    total = top_w.sum(axis=1, keepdims=True)
    top_w = np.where(total > 0.0, top_w / np.where(total > 0.0, total, 1.0), 0.0)
    top_j = np.where(top_w > 0.0, top_j, 0)
    return top_j.astype(np.int32), top_w.astype(np.float32)


def influence_key(joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(P,) uint64 hash of each point's influences (equal influences, equal keys)."""
    words = np.concatenate([joints.astype(np.uint32), weights.astype(np.float32).view(np.uint32)], axis=1)
    key = np.zeros(len(words), dtype=np.uint64)
    for column in words.T:
        key = (key ^ column.astype(np.uint64)) * np.uint64(0x100000001B3)
    return key


def _row_keys(rows: np.ndarray) -> np.ndarray:
    """(R,) uint64 hash of the float32 bits of each row of (R, C) `rows`."""
    words = np.ascontiguousarray(rows, dtype=np.float32).view(np.uint32).reshape(len(rows), -1)
    key = np.full(len(words), 0xCBF29CE484222325, dtype=np.uint64)
    for column in words.T:
        key = (key ^ column.astype(np.uint64)) * np.uint64(0x100000001B3)
    return key


def corner_triangles(mesh: Any, time: Any, n_points: int) -> np.ndarray | None:
    """(M, 3) int64 the USD point at each corner of each triangle engine/scene/mesh.py makes of
    `mesh` (fans from each kept face's first corner, wound by its orientation), before any GeomSubset
    reordering; None when its topology is broken (mesh.py then does not draw it either)."""
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    corners = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if not counts.size or int(counts.sum()) != corners.size or (counts < 0).any():
        return None
    if corners.min() < 0 or corners.max() >= n_points:
        return None
    keep = counts >= 3
    holes = mesh.GetHoleIndicesAttr().Get(time)
    if holes:
        hole_ids = np.asarray(holes, dtype=np.int64)
        keep[hole_ids[(hole_ids >= 0) & (hole_ids < counts.size)]] = False
    starts = np.cumsum(counts) - counts
    fan = counts[keep] - 2
    tri_start = np.repeat(starts[keep], fan)
    k = np.arange(int(fan.sum())) - np.repeat(np.cumsum(fan) - fan, fan)
    triangles = np.stack([tri_start, tri_start + k + 1, tri_start + k + 2], axis=1)
    if mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded:
        triangles = triangles[:, [0, 2, 1]]
    return np.asarray(corners[triangles], dtype=np.int64)


def vertex_points(mesh: Any, time: Any, data: MeshData, points: np.ndarray,
                  influence: np.ndarray) -> tuple[np.ndarray | None, int]:
    """((N,) int64 the USD point each MeshData vertex came from, or None when some vertex matches
    none; how many vertices were ambiguous: coincident points with different `influence` keys (P,)
    that the match could not tell apart). See the module docstring for the method."""
    positions = np.asarray(data.positions, dtype=np.float32)
    triangles = np.asarray(data.indices, dtype=np.int64).reshape(-1, 3)
    p32 = points.astype(np.float32)
    n = len(positions)
    found = corner_triangles(mesh, time, len(points))
    if found is not None and len(found) == len(triangles):
        ours = p32[found].reshape(len(found), 9)
        theirs = positions[triangles].reshape(len(triangles), 9)
        if np.array_equal(ours, theirs):
            order_ours = order_theirs = np.arange(len(found))
        else:  # reordered (GeomSubsets): pair triangles by their corners' bits
            key_ours, key_theirs = _row_keys(ours), _row_keys(theirs)
            order_ours, order_theirs = np.argsort(key_ours, kind="stable"), np.argsort(key_theirs, kind="stable")
            if not np.array_equal(ours[order_ours], theirs[order_theirs]):
                order_ours = order_theirs = None  # type: ignore[assignment]
        if order_ours is not None:
            out = np.full(n, -1, dtype=np.int64)
            corner_vertex = triangles[order_theirs].reshape(-1)
            corner_point = found[order_ours].reshape(-1)
            out[corner_vertex] = corner_point
            if (out >= 0).all():
                ambiguous = influence[out[corner_vertex]] != influence[corner_point]
                return out, int(np.unique(corner_vertex[ambiguous]).size)
    # By position alone (the triangles differ from the authored faces).
    key_points, key_vertices = _row_keys(p32), _row_keys(positions)
    order = np.argsort(key_points, kind="stable")
    at = np.clip(np.searchsorted(key_points[order], key_vertices), 0, len(order) - 1)
    candidate = order[at]
    if not np.array_equal(p32[candidate], positions):
        return None, 0
    # Coincident points sharing a key: ambiguous when their influences differ.
    same = key_points[order]
    run_start = np.flatnonzero(np.concatenate([[True], same[1:] != same[:-1]]))
    run_of = np.cumsum(np.concatenate([[True], same[1:] != same[:-1]])) - 1
    first_influence = influence[order[run_start]][run_of]
    differs = np.zeros(len(points), dtype=bool)
    differs[order] = influence[order] != first_influence
    runs_differing = np.zeros(len(run_start), dtype=bool)
    np.logical_or.at(runs_differing, run_of, differs[order])
    ambiguous = int(runs_differing[run_of[at]].sum())
    return candidate.astype(np.int64), ambiguous


def _by_joint(joints: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The influences with weight > 0 sorted by joint, for per-joint boxes (see posed_bounds)."""
    vertex = np.repeat(np.arange(len(joints)), joints.shape[1])
    joint = joints.reshape(-1).astype(np.int64)
    keep = weights.reshape(-1) > 0.0
    vertex, joint = vertex[keep], joint[keep]
    order = np.argsort(joint, kind="stable")
    joint, vertex = joint[order], vertex[order]
    starts = np.flatnonzero(np.concatenate([[True], joint[1:] != joint[:-1]])) if len(joint) else np.zeros(0, int)
    return joint, vertex, starts, joint[starts] if len(joint) else np.zeros(0, int)


def _blend_shapes(path: str, prim: Any, skinning_query: Any, n_points: int, time: Any,
                  problems: Problems) -> BlendShapes | None:
    if not skinning_query.HasBlendShapes():
        return None
    if prim.IsInstanceProxy():
        problems.warn(f"{path}: blend shapes of a mesh inside an instance are not applied (its mesh is shared)",
                      path)
        return None
    query = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(prim))
    point_indices: list[np.ndarray | None] = []
    for i, found in enumerate(query.ComputeBlendShapePointIndices()):
        array = np.asarray(found, dtype=np.int64)
        if array.size and (array.min() < 0 or array.max() >= n_points):
            problems.warn(f"{query.GetBlendShape(i).GetPrim().GetPath()}.pointIndices: reach outside the "
                          f"{n_points} points of {path}; the blend shape is ignored", path)
            array = np.zeros(0, dtype=np.int64)
            point_indices.append(array)
            continue
        point_indices.append(array if array.size else None)
    offsets: list[np.ndarray | None] = []
    normals: list[np.ndarray | None] = []
    for s, found in enumerate(query.ComputeSubShapePointOffsets()):
        shape_index = query.GetBlendShapeIndex(s)
        indices = point_indices[shape_index] if shape_index < len(point_indices) else None
        size = n_points if indices is None else len(indices)
        offset = np.asarray(found, dtype=np.float64).reshape(-1, 3)
        offsets.append(offset if len(offset) == size and size else None)
        inbetween = query.GetInbetween(s)
        if inbetween:
            value = inbetween.GetNormalOffsets()
        else:
            shape = query.GetBlendShape(shape_index)
            value = shape.GetNormalOffsetsAttr().Get(time) if shape else None
        normal = np.asarray(value if value is not None else [], dtype=np.float64).reshape(-1, 3)
        normals.append(normal if len(normal) == size and size else None)
    mapper = skinning_query.GetBlendShapeMapper()
    return BlendShapes(query, point_indices, offsets, normals,
                       mapper if mapper is not None and not mapper.IsNull() else None)


def _time_varying(binding: SkelBinding) -> bool:
    """Whether the pose of `binding` may change with time."""
    anim = binding.skel_query.GetAnimQuery()
    if anim and (anim.JointTransformsMightBeTimeVarying() or anim.BlendShapeWeightsMightBeTimeVarying()):
        return True
    for prim in (binding.skel_prim, binding.mesh_prim):
        while prim and not prim.IsPseudoRoot():
            if prim.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(prim).TransformMightBeTimeVarying():
                return True
            prim = prim.GetParent()
    return False


def evaluate(binding: SkelBinding, time: float) -> Pose:
    """The pose of `binding` at time code `time` (NaN: the default time)."""
    usd_time = _usd_time(time)
    matrices: np.ndarray
    skel_to_mesh: np.ndarray
    if binding.blend_only:
        matrices, skel_to_mesh = np.eye(4)[None], np.eye(4)
    else:
        found = binding.skel_query.ComputeSkinningTransforms(usd_time)
        matrices = np.array(found, dtype=np.float64) if found is not None else np.zeros((0, 4, 4))
        if matrices.shape != (binding.joint_count, 4, 4) or not np.isfinite(matrices).all():
            matrices = np.tile(np.eye(4), (binding.joint_count, 1, 1))  # no rest pose: the bind pose
        else:
            matrices = matrices.transpose(0, 2, 1)  # USD's row vectors -> column vectors
        cache = UsdGeom.XformCache(usd_time)
        skel_world = np.array(cache.GetLocalToWorldTransform(binding.skel_prim), dtype=np.float64).T
        mesh_world = np.array(cache.GetLocalToWorldTransform(binding.mesh_prim), dtype=np.float64).T
        try:
            skel_to_mesh = np.linalg.solve(mesh_world, skel_world)
        except np.linalg.LinAlgError:
            skel_to_mesh = np.eye(4)
    weights = None
    blend = binding.blend
    anim = binding.skel_query.GetAnimQuery()
    if blend is not None:
        count = blend.query.GetNumBlendShapes()
        weights = np.zeros(count, dtype=np.float32)
        if anim:
            raw = anim.ComputeBlendShapeWeights(usd_time)
            if raw is not None and len(raw):
                if blend.mapper is not None:
                    raw = blend.mapper.Remap(raw, Vt.FloatArray(count), 1, None)  # unmapped: weight 0
                array = np.asarray(raw, dtype=np.float32)
                weights[: min(count, len(array))] = array[:count]
    return Pose(matrices, skel_to_mesh, weights)


def apply_blend_shapes(binding: SkelBinding, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((P, 3) float64 points, (N, 3) float32 vertex normals) of the rest mesh deformed by blend
    shape `weights` (B,) in the mesh's order, by UsdSkel's sub-shape rule (module docstring)."""
    points = binding.rest_points.copy()
    blend = binding.blend
    if blend is None or not len(weights) or not weights.any():
        return points, binding.rest_normals
    sub_weights, shape_indices, sub_indices = blend.query.ComputeSubShapeWeights(Vt.FloatArray(weights.tolist()))
    normal_delta: np.ndarray | None = None
    for w, b, s in zip(sub_weights, shape_indices, sub_indices, strict=True):
        if w == 0.0:
            continue
        where = blend.point_indices[b]
        offsets = blend.offsets[s]
        if offsets is not None:
            if where is None:
                points += w * offsets
            else:
                points[where] += w * offsets
        normal = blend.normal_offsets[s]
        if normal is not None:
            if normal_delta is None:
                normal_delta = np.zeros_like(binding.rest_points)
            if where is None:
                normal_delta += w * normal
            else:
                normal_delta[where] += w * normal
    if normal_delta is None or binding.vertex_point is None:
        return points, binding.rest_normals
    normals = binding.rest_normals + normal_delta[binding.vertex_point]
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 1e-12, normals / np.where(length > 1e-12, length, 1.0), binding.rest_normals)
    return points, normals.astype(np.float32)


def posed_bounds(skin: Skin, positions: np.ndarray) -> np.ndarray:
    """(2, 3) skeleton-space box holding every vertex of `positions` (N, 3) (the rest or blended
    mesh) skinned by `skin`'s current matrices.

    Linear blend: each joint's bind-space box of the vertices it moves (geomBind applied), its 8
    corners through that joint's matrix, and the union over joints: a linearly blended point is a
    convex combination (weights >= 0, summing to 1) of its joints' images, each inside its joint's
    box, so the union holds it (costs J boxes, not N points). Dual quaternions blend rotations, not
    points, and may leave that hull (they keep the volume the linear blend loses), so those skins
    are skinned on the CPU here (a numba loop, the same formula as the shader) and bounded exactly:
    about 2 ms for 50,000 vertices (tools/bench_skin.py)."""
    def bind_space() -> np.ndarray:
        return positions.astype(np.float64) @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]

    if skin.dual_quaternion:
        bind = bind_space()
        real, dual, scale = dual_quaternions(np.asarray(skin.matrices, dtype=np.float64))
        out = np.empty((2, 3))
        _dual_quaternion_bounds(bind, np.asarray(skin.joints, dtype=np.int64), np.asarray(skin.weights, np.float64),
                                real, dual, scale, out)
        return out
    binding = skin.binding
    by_joint = binding.by_joint if binding is not None else _by_joint(skin.joints, skin.weights)
    joint, vertex, starts, joints = by_joint
    if not len(joint):
        bind = bind_space()
        return np.stack([bind.min(axis=0), bind.max(axis=0)])
    cached = binding.joint_boxes if binding is not None else None
    if cached is not None and cached[0] is positions:  # the bind-space boxes change with blend shapes only
        lo, hi = cached[1], cached[2]
    else:
        p = bind_space()[vertex]
        lo = np.minimum.reduceat(p, starts, axis=0)
        hi = np.maximum.reduceat(p, starts, axis=0)
        if binding is not None:
            binding.joint_boxes = (positions, lo, hi)
    corners = np.stack([np.stack([np.where(c & 1, hi[:, 0], lo[:, 0]), np.where(c & 2, hi[:, 1], lo[:, 1]),
                                  np.where(c & 4, hi[:, 2], lo[:, 2])], axis=1) for c in range(8)], axis=1)
    m = np.asarray(skin.matrices, dtype=np.float64)[joints]  # (R, 4, 4)
    moved = np.einsum("rij,rcj->rci", m[:, :3, :3], corners) + m[:, None, :3, 3]
    flat = moved.reshape(-1, 3)
    return np.stack([flat.min(axis=0), flat.max(axis=0)])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _dual_quaternion_bounds(bind: np.ndarray, joints: np.ndarray, weights: np.ndarray, real: np.ndarray,
                            dual: np.ndarray, scale: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """out (2, 3): the box of `bind` (N, 3) skinned by dual quaternions, as skin_points does (one
    compiled loop: numpy's version of the same formula cost 50 ms for 50,000 vertices, this 2 ms)."""
    for a in range(3):
        out[0, a] = np.inf
        out[1, a] = -np.inf
    for n in range(bind.shape[0]):
        px, py, pz = bind[n, 0], bind[n, 1], bind[n, 2]
        sx = sy = sz = 0.0
        rx = ry = rz = rw = 0.0
        dx = dy = dz = dw = 0.0
        pivot = joints[n, 0]
        for k in range(joints.shape[1]):
            w = weights[n, k]
            j = joints[n, k]
            sx += w * (scale[j, 0, 0] * px + scale[j, 0, 1] * py + scale[j, 0, 2] * pz)
            sy += w * (scale[j, 1, 0] * px + scale[j, 1, 1] * py + scale[j, 1, 2] * pz)
            sz += w * (scale[j, 2, 0] * px + scale[j, 2, 1] * py + scale[j, 2, 2] * pz)
            d = real[j, 0] * real[pivot, 0] + real[j, 1] * real[pivot, 1] + real[j, 2] * real[pivot, 2] \
                + real[j, 3] * real[pivot, 3]
            s = -w if d < 0.0 else w
            rx += s * real[j, 0]
            ry += s * real[j, 1]
            rz += s * real[j, 2]
            rw += s * real[j, 3]
            dx += s * dual[j, 0]
            dy += s * dual[j, 1]
            dz += s * dual[j, 2]
            dw += s * dual[j, 3]
        length = np.sqrt(rx * rx + ry * ry + rz * rz + rw * rw)
        if length > 0.0:
            rx, ry, rz, rw = rx / length, ry / length, rz / length, rw / length
            dx, dy, dz, dw = dx / length, dy / length, dz / length, dw / length
        # v + 2 cross(q, cross(q, v) + w v), then the translation 2 (w d - dw q + cross(q, d))
        cx = ry * sz - rz * sy + rw * sx
        cy = rz * sx - rx * sz + rw * sy
        cz = rx * sy - ry * sx + rw * sz
        qx = sx + 2.0 * (ry * cz - rz * cy) + 2.0 * (rw * dx - dw * rx + ry * dz - rz * dy)
        qy = sy + 2.0 * (rz * cx - rx * cz) + 2.0 * (rw * dy - dw * ry + rz * dx - rx * dz)
        qz = sz + 2.0 * (rx * cy - ry * cx) + 2.0 * (rw * dz - dw * rz + rx * dy - ry * dx)
        out[0, 0] = min(out[0, 0], qx)
        out[0, 1] = min(out[0, 1], qy)
        out[0, 2] = min(out[0, 2], qz)
        out[1, 0] = max(out[1, 0], qx)
        out[1, 1] = max(out[1, 1], qy)
        out[1, 2] = max(out[1, 2], qz)


def dual_quaternions(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """((J, 4) real, (J, 4) dual, (J, 3, 3) scale) of skinning `matrices` (J, 4, 4), column vectors:
    each matrix is R * S plus a translation, R the rotation of its polar decomposition (the rigid
    part UsdSkel's dual-quaternion skinning blends, GfMatrix4d::Factor then Orthonormalize) and S
    what remains (blended linearly, before the rotation, as UsdSkel does). Quaternions (x, y, z, w)."""
    a = np.asarray(matrices, dtype=np.float64)[:, :3, :3]
    u, _s, vt = np.linalg.svd(a)
    r = u @ vt
    flip = np.linalg.det(r) < 0.0
    if flip.any():  # a mirroring joint: keep a rotation, leave the reflection in S
        u[flip, :, 2] *= -1.0
        r = u @ vt
    scale = r.transpose(0, 2, 1) @ a
    real = _quaternions(r)
    t = np.asarray(matrices, dtype=np.float64)[:, :3, 3]
    # dual = 0.5 * (t, 0) * real  (Kavan et al. 2007, "Skinning with Dual Quaternions", section 2)
    x, y, z, w = real[:, 0], real[:, 1], real[:, 2], real[:, 3]
    tx, ty, tz = t[:, 0], t[:, 1], t[:, 2]
    dual = 0.5 * np.stack([
        tx * w + ty * z - tz * y,
        -tx * z + ty * w + tz * x,
        tx * y - ty * x + tz * w,
        -tx * x - ty * y - tz * z,
    ], axis=1)
    return real, dual, scale


def _quaternions(r: np.ndarray) -> np.ndarray:
    """(J, 4) unit quaternions (x, y, z, w), w >= 0, of rotation matrices (J, 3, 3) (Shepperd's method)."""
    m = r
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    candidates = np.stack([trace, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    pick = np.argmax(candidates, axis=1)
    q = np.zeros((len(m), 4))
    for case in range(4):
        sel = pick == case
        if not sel.any():
            continue
        s = m[sel]
        if case == 0:
            k = np.sqrt(1.0 + trace[sel]) * 2.0
            q[sel] = np.stack([(s[:, 2, 1] - s[:, 1, 2]) / k, (s[:, 0, 2] - s[:, 2, 0]) / k,
                               (s[:, 1, 0] - s[:, 0, 1]) / k, 0.25 * k], axis=1)
        elif case == 1:
            k = np.sqrt(1.0 + s[:, 0, 0] - s[:, 1, 1] - s[:, 2, 2]) * 2.0
            q[sel] = np.stack([0.25 * k, (s[:, 0, 1] + s[:, 1, 0]) / k, (s[:, 0, 2] + s[:, 2, 0]) / k,
                               (s[:, 2, 1] - s[:, 1, 2]) / k], axis=1)
        elif case == 2:
            k = np.sqrt(1.0 + s[:, 1, 1] - s[:, 0, 0] - s[:, 2, 2]) * 2.0
            q[sel] = np.stack([(s[:, 0, 1] + s[:, 1, 0]) / k, 0.25 * k, (s[:, 1, 2] + s[:, 2, 1]) / k,
                               (s[:, 0, 2] - s[:, 2, 0]) / k], axis=1)
        else:
            k = np.sqrt(1.0 + s[:, 2, 2] - s[:, 0, 0] - s[:, 1, 1]) * 2.0
            q[sel] = np.stack([(s[:, 0, 2] + s[:, 2, 0]) / k, (s[:, 1, 2] + s[:, 2, 1]) / k, 0.25 * k,
                               (s[:, 1, 0] - s[:, 0, 1]) / k], axis=1)
    q *= np.where(q[:, 3:4] < 0.0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def skin_points(skin: Skin, bind: np.ndarray) -> np.ndarray:
    """(N, 3) float64 skeleton-space points of bind-space points `bind` (N, 3) (geomBind applied),
    skinned on the CPU as the shader does (shaders/common/skinning.glsl): linear blend, or
    dual-quaternion blend with the pivot's hemisphere (the first, heaviest influence)."""
    m = np.asarray(skin.matrices, dtype=np.float64)
    j = np.asarray(skin.joints, dtype=np.int64)
    w = np.asarray(skin.weights, dtype=np.float64)
    if not skin.dual_quaternion:
        blended = np.einsum("nk,nkij->nij", w, m[j])
        return np.einsum("nij,nj->ni", blended[:, :3, :3], bind) + blended[:, :3, 3]
    real, dual, scale = dual_quaternions(m)
    scaled = np.einsum("nk,nkij,nj->ni", w, scale[j], bind)
    r, d = real[j], dual[j]  # (N, K, 4)
    sign = np.where(np.einsum("nki,ni->nk", r, r[:, 0]) < 0.0, -1.0, 1.0)
    br = np.einsum("nk,nki->ni", w * sign, r)
    bd = np.einsum("nk,nki->ni", w * sign, d)
    length = np.linalg.norm(br, axis=1, keepdims=True)
    length = np.where(length > 0.0, length, 1.0)
    br, bd = br / length, bd / length
    v, s = br[:, :3], br[:, 3:4]
    rotated = scaled + 2.0 * np.cross(v, np.cross(v, scaled) + s * scaled)
    translation = 2.0 * (s * bd[:, :3] - bd[:, 3:4] * v + np.cross(v, bd[:, :3]))
    return rotated + translation


def pose(skin: Skin, time: float) -> bool:
    """Pose `skin` at time code `time` (NaN: the default time) from its binding: matrices,
    skel_to_mesh, blend shapes (into its MeshData, version bumped) and bounds; the version is bumped
    when anything changed. Returns whether it did."""
    binding = skin.binding
    if binding is None:
        return False
    last = binding.last_time
    if last is not None and (last == time or (last != last and time != time) or not binding.time_varying):
        return False
    first = binding.last_time is None
    binding.last_time = time
    found = evaluate(binding, time)
    matrices = found.matrices.astype(np.float32)
    changed = first or not np.array_equal(matrices, skin.matrices) or not np.array_equal(
        found.skel_to_mesh, skin.skel_to_mesh)
    mesh = binding.mesh
    if found.weights is not None and (binding.last_weights is None
                                      or not np.array_equal(found.weights, binding.last_weights)):
        binding.last_weights = found.weights
        if binding.vertex_point is not None:  # (a subdivision surface's: in _pose_on_cpu)
            points, normals = apply_blend_shapes(binding, found.weights)
            mesh.positions = np.ascontiguousarray(points[binding.vertex_point], dtype=np.float32)
            mesh.normals = np.ascontiguousarray(normals, dtype=np.float32)
            mesh.version += 1
        changed = True
    if not changed:
        return False
    skin.matrices = matrices
    skin.skel_to_mesh = found.skel_to_mesh
    if not skin.on_gpu:
        _pose_on_cpu(binding, found)
        positions = np.asarray(mesh.positions)
        skin.bounds = np.stack([positions.min(axis=0), positions.max(axis=0)]).astype(np.float64)
    else:
        skin.bounds = posed_bounds(skin, np.asarray(mesh.positions))
    skin.version += 1
    return True


def _pose_on_cpu(binding: SkelBinding, found: Pose) -> None:
    """Pose a subdivision surface: its cage (blend shapes applied) skinned by UsdSkel itself
    (``SkinningQuery.ComputeSkinnedPoints``: every authored influence, the skinning method), then
    refined by its own stencils (mesh.refined_vertices), into its MeshData, version bumped. Skinning
    the refined vertices instead (refining the weights) differs where weights change across a cage
    face: by a quarter of the arm's length on OpenUSD's coarse ``arm.usda`` test asset."""
    mesh = binding.mesh
    weights = binding.last_weights
    points = apply_blend_shapes(binding, weights)[0] if weights is not None else binding.rest_points
    if not binding.blend_only:
        xforms = Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(found.matrices.transpose(0, 2, 1)))
        cage = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(points, dtype=np.float32))
        time = _usd_time(binding.last_time if binding.last_time is not None else float("nan"))
        if binding.skinning_query.ComputeSkinnedPoints(xforms, cage, time):
            points = np.asarray(cage, dtype=np.float64)
    mesh.positions, mesh.normals = refined_vertices(binding.read, points)
    mesh.version += 1
