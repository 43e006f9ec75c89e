"""UsdSkel skinned meshes: the pose against UsdSkel's own CPU skinning, the GPU's skinned G-buffer
against a static mesh of UsdSkel's skinned points, dual quaternions against the candy wrapper, blend
shapes with inbetweens, the rest and bind poses, shadows that follow, broken bindings.

The scene: a two-joint limb (a square tube of 8 segments along +Y, 2 m long) bound to ``root`` at
the origin and ``elbow`` at y = 1, the elbow bending 90 degrees about Z between time codes 0 and 10
(or twisting about Y, for the dual-quaternion test)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdSkel

from engine.components.render import Material, MeshRenderer, Skin
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.render.shadows import ShadowPass
from engine.scene import skel
from engine.scene.load import LoadedScene, load_scene
from engine.systems.render import RenderSystem
from engine.systems.skinning import describe_skeletons, update_skins
from engine.systems.transform import flush
from engine.world import World

SIZE = (64, 64)
SEGMENTS = 8


def limb_stage(path: Path, *, method: str = "classicLinear", axis: tuple[float, float, float] = (0, 0, 1),
               angle: float = 90.0, animated: bool = True, rest_angle: float | None = 0.0,
               blend: bool = False, floor: bool = False, bad: str | None = None, offset_skel: bool = False,
               points: np.ndarray | None = None, scheme: str = "none") -> Path:
    """Write the limb scene to `path` (see the module docstring); `points`: a static mesh of these
    points instead of the skinned one (the reference)."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(10)
    camera = UsdGeom.Camera.Define(stage, "/Camera")
    camera.AddTranslateOp().Set(Gf.Vec3d(0.3, 1.0, 6.0))
    camera.CreateFocalLengthAttr(30.0)
    camera.CreateHorizontalApertureAttr(20.955)
    camera.CreateVerticalApertureAttr(20.955)
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-60.0, 20.0, 0.0))
    sun.CreateIntensityAttr(3.0)
    if floor:
        plane = UsdGeom.Mesh.Define(stage, "/Floor")
        plane.CreatePointsAttr([(-4, -0.5, -4), (4, -0.5, -4), (4, -0.5, 4), (-4, -0.5, 4)])
        plane.CreateFaceVertexCountsAttr([4])
        plane.CreateFaceVertexIndicesAttr([0, 3, 2, 1])
        plane.CreateSubdivisionSchemeAttr("none")
    ring = np.array([(-0.2, -0.2), (0.2, -0.2), (0.2, 0.2), (-0.2, 0.2)])
    ys = np.repeat(np.linspace(0.0, 2.0, SEGMENTS + 1), 4)
    rest = np.stack([np.tile(ring[:, 0], SEGMENTS + 1), ys, np.tile(ring[:, 1], SEGMENTS + 1)], axis=1)
    counts, indices = [], []
    for i in range(SEGMENTS):
        b = 4 * i
        for k in range(4):
            a, c = b + k, b + (k + 1) % 4
            indices += [a, a + 4, c + 4, c]
            counts.append(4)
    root_path = "/Limb"
    if points is not None:
        UsdGeom.Xform.Define(stage, root_path)
        mesh = UsdGeom.Mesh.Define(stage, f"{root_path}/Mesh")
        mesh.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in points])
        mesh.CreateFaceVertexCountsAttr(counts)
        mesh.CreateFaceVertexIndicesAttr(indices)
        mesh.CreateSubdivisionSchemeAttr("none")
        stage.GetRootLayer().Save()
        return path
    root = UsdSkel.Root.Define(stage, root_path)
    if offset_skel:  # a transform above the skeleton and one on the mesh (which UsdSkel ignores)
        UsdGeom.Xformable(root.GetPrim()).AddTranslateOp().Set(Gf.Vec3d(0.5, 0.0, 0.0))
    skeleton = UsdSkel.Skeleton.Define(stage, f"{root_path}/Skel")
    if offset_skel:
        UsdGeom.Xformable(skeleton.GetPrim()).AddTranslateOp().Set(Gf.Vec3d(-0.25, 0.25, 0.0))
    skeleton.CreateJointsAttr(["root", "root/elbow"])
    skeleton.CreateBindTransformsAttr([Gf.Matrix4d(1), Gf.Matrix4d().SetTranslate(Gf.Vec3d(0, 1, 0))])
    if rest_angle is not None:
        turn = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(*axis), rest_angle))
        skeleton.CreateRestTransformsAttr([Gf.Matrix4d(1), turn * Gf.Matrix4d().SetTranslate(Gf.Vec3d(0, 1, 0))])
    binding = UsdSkel.BindingAPI.Apply(skeleton.GetPrim())
    if animated:
        anim = UsdSkel.Animation.Define(stage, f"{root_path}/Skel/Anim")
        anim.CreateJointsAttr(["root", "root/elbow"])
        anim.CreateTranslationsAttr([Gf.Vec3f(0, 0, 0), Gf.Vec3f(0, 1, 0)])
        anim.CreateScalesAttr([Gf.Vec3h(1, 1, 1), Gf.Vec3h(1, 1, 1)])
        rotations = anim.CreateRotationsAttr()
        rotations.Set([Gf.Quatf(1), Gf.Quatf(1)], 0)
        bent = Gf.Rotation(Gf.Vec3d(*axis), angle).GetQuat()
        rotations.Set([Gf.Quatf(1), Gf.Quatf(bent)], 10)
        if blend:
            anim.CreateBlendShapesAttr(["bulge"])
            weights = anim.CreateBlendShapeWeightsAttr()
            weights.Set([0.5], 0)
            weights.Set([1.0], 10)
        binding.CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    mesh = UsdGeom.Mesh.Define(stage, f"{root_path}/Mesh")
    if offset_skel:
        mesh.AddTranslateOp().Set(Gf.Vec3d(3.0, 0.0, 0.0))
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in rest])
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateSubdivisionSchemeAttr(scheme)
    mesh_binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    mesh_binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    elbow = np.clip((ys - 0.75) / 0.5, 0.0, 1.0)
    joint_indices = np.stack([np.zeros(len(ys)), np.ones(len(ys))], axis=1).astype(int)
    joint_weights = np.stack([1.0 - elbow, elbow], axis=1)
    if bad == "index":
        joint_indices[5, 1] = 7
    elif bad == "count":
        joint_weights = joint_weights[:-1]
    mesh_binding.CreateJointIndicesPrimvar(False, 2).Set(joint_indices.ravel().tolist())
    mesh_binding.CreateJointWeightsPrimvar(False, 2).Set(joint_weights.ravel().tolist())
    mesh_binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    if method != "classicLinear":
        mesh_binding.CreateSkinningMethodAttr(method)
    if blend:
        shape = UsdSkel.BlendShape.Define(stage, f"{root_path}/Mesh/bulge")
        top = np.arange(len(rest) - 8, len(rest))  # the last two rings
        shape.CreatePointIndicesAttr(top.tolist())
        shape.CreateOffsetsAttr([Gf.Vec3f(0.4, 0.0, 0.0)] * len(top))
        half = shape.CreateInbetween("half")
        half.SetWeight(0.5)
        half.SetOffsets([Gf.Vec3f(0.0, 0.0, 0.3)] * len(top))
        mesh_binding.CreateBlendShapesAttr(["bulge"])
        mesh_binding.CreateBlendShapeTargetsRel().SetTargets([shape.GetPath()])
    stage.GetRootLayer().Save()
    return path


def load(path: Path) -> tuple[World, LoadedScene]:
    world = World()
    return world, load_scene(path, world)


def the_skin(world: World) -> Skin:
    (_entity, skin), = world.get_component(Skin)
    return skin


def usd_skinned(loaded: LoadedScene, time: float, mesh: str = "/Limb/Mesh") -> np.ndarray:
    """(P, 3) world-space points of the mesh as UsdSkel skins them on the CPU at `time`."""
    stage = loaded.stage
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Limb"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    skel_query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Limb/Skel")))
    query = cache.GetSkinningQuery(stage.GetPrimAtPath(mesh))
    points = UsdGeom.Mesh(stage.GetPrimAtPath(mesh)).GetPointsAttr().Get()
    if query.HasBlendShapes():
        blend = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(stage.GetPrimAtPath(mesh)))
        weights = skel_query.GetAnimQuery().ComputeBlendShapeWeights(time)
        sub = blend.ComputeSubShapeWeights(weights)
        blend.ComputeDeformedPoints(sub[0], sub[1], sub[2], list(blend.ComputeBlendShapePointIndices()),
                                    list(blend.ComputeSubShapePointOffsets()), points)
    assert query.ComputeSkinnedPoints(skel_query.ComputeSkinningTransforms(time), points, time)
    skel_world = np.array(UsdGeom.XformCache(time).GetLocalToWorldTransform(skel_query.GetPrim()))
    p = np.asarray(points, dtype=np.float64)
    return p @ skel_world[:3, :3] + skel_world[3, :3]


def engine_skinned(world: World, skin: Skin) -> np.ndarray:
    """(N, 3) world-space MeshData vertices as the engine poses them (the shader's formula on the CPU)."""
    binding = skin.binding
    positions = np.asarray(binding.mesh.positions, dtype=np.float64)
    bind = positions @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    in_skel = skel.skin_points(skin, bind) if skin.on_gpu else positions  # on the CPU: posed in MeshData
    flush(world.transforms)
    entity = world.entity(binding.path)
    assert entity is not None
    m = world.transforms.world_matrix(world.transforms.row_of(entity)) @ skin.skel_to_mesh
    return in_skel @ m[:3, :3].T + m[:3, 3]


# -- (a) the pose against UsdSkel's CPU skinning ----------------------------------------------------


@pytest.mark.parametrize("method", ["classicLinear", "dualQuaternion"])
@pytest.mark.parametrize("offset", [False, True])
def test_posed_vertices_match_usdskel_cpu_skinning_at_several_times(tmp_path: Path, method: str,
                                                                    offset: bool) -> None:
    world, loaded = load(limb_stage(tmp_path / "limb.usda", method=method, offset_skel=offset))
    skin = the_skin(world)
    assert skin.dual_quaternion == (method == "dualQuaternion")
    for time in (0.0, 2.5, 5.0, 10.0):
        update_skins(world, time)
        expected = usd_skinned(loaded, time)[skin.binding.vertex_point]
        np.testing.assert_allclose(engine_skinned(world, skin), expected, atol=1e-5)
        bounds = skin.bounds
        box = np.stack([expected.min(axis=0), expected.max(axis=0)])
        if not offset:  # skeleton space is world space here: the bounds hold the posed mesh
            assert (bounds[0] <= box[0] + 1e-6).all() and (bounds[1] >= box[1] - 1e-6).all()


def test_update_skins_counts_changes_and_is_cheap_at_the_same_time(tmp_path: Path) -> None:
    world, _loaded = load(limb_stage(tmp_path / "limb.usda"))
    skin = the_skin(world)
    version = skin.version
    assert update_skins(world, 0.0) == 0 and skin.version == version  # loaded at time 0 already
    assert update_skins(world, 10.0) == 1 and skin.version == version + 1
    assert update_skins(world, 10.0) == 0 and skin.version == version + 1
    lines = describe_skeletons(world)
    assert lines == ["/Limb/Skel: 2 joints, animation /Limb/Skel/Anim (time-varying); skins 1 mesh(es): "
                     "/Limb/Mesh (36 vertices, linear blend)"]


# -- (b) the GPU pose ---------------------------------------------------------------------------


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, SIZE, shaders)
    yield r
    r.release()


def flat(world: World) -> None:
    """Every mesh of `world` drawn with one unlit material (a silhouette)."""
    world.materials["flat"] = Material(diffuse_color=(0.0, 0.0, 0.0), emissive_color=(1.0, 1.0, 1.0))
    for _entity, renderer in world.get_component(MeshRenderer):
        renderer.material = "flat"


def gbuffer_of(r: Renderer, world: World, system: RenderSystem | None = None) -> dict[str, np.ndarray]:
    flush(world.transforms)
    (system or RenderSystem(r)).process(world, 0.0)
    return r.read_gbuffer()


@pytest.mark.parametrize("method", ["classicLinear", "dualQuaternion"])
def test_gpu_skinned_gbuffer_matches_a_static_mesh_of_usdskel_points(tmp_path: Path, renderer: Renderer,
                                                                      method: str) -> None:
    world, loaded = load(limb_stage(tmp_path / "limb.usda", method=method, offset_skel=True))
    flat(world)
    masks = []
    for time in (0.0, 10.0):
        update_skins(world, time)
        ours = gbuffer_of(renderer, world)
        ref_world, _ = load(limb_stage(tmp_path / f"ref{time}.usda", points=usd_skinned(loaded, time)))
        flat(ref_world)
        theirs = gbuffer_of(renderer, ref_world)
        a, b = ours["depth"] < 1.0, theirs["depth"] < 1.0
        iou = (a & b).sum() / (a | b).sum()
        assert iou > 0.98, (time, iou)
        both = a & b
        assert np.abs(ours["depth"][both] - theirs["depth"][both]).max() < 1e-3
        # Normals: the skinned normals against the static mesh's own (smooth) normals.
        dot = (ours["rt1"][..., :3] * theirs["rt1"][..., :3]).sum(axis=-1)[both]
        assert np.median(dot) > 0.99
        masks.append(a)
    assert (masks[0] ^ masks[1]).sum() > 100  # the limb did move


# -- (c) dual quaternions keep the volume a twist takes away from the linear blend -------------------


def test_dual_quaternions_keep_the_twisted_limb_round(tmp_path: Path) -> None:
    radii = {}
    for method in ("classicLinear", "dualQuaternion"):
        world, loaded = load(limb_stage(tmp_path / f"{method}.usda", method=method, axis=(0, 1, 0), angle=150.0))
        skin = the_skin(world)
        update_skins(world, 10.0)
        posed = engine_skinned(world, skin)
        np.testing.assert_allclose(posed, usd_skinned(loaded, 10.0)[skin.binding.vertex_point], atol=1e-5)
        middle = np.abs(posed[:, 1] - 1.0) < 1e-3  # the ring at the elbow, half-way between the joints
        radii[method] = float(np.linalg.norm(posed[middle][:, [0, 2]], axis=1).mean())
    rest = math.hypot(0.2, 0.2)
    assert radii["dualQuaternion"] == pytest.approx(rest, rel=1e-4)
    assert radii["classicLinear"] < 0.3 * rest  # the candy wrapper: cos(75 degrees) of the radius


# -- (d) blend shapes ---------------------------------------------------------------------------------


def test_blend_shape_with_an_inbetween_follows_usdskel(tmp_path: Path) -> None:
    world, loaded = load(limb_stage(tmp_path / "limb.usda", blend=True, angle=0.0))
    skin = the_skin(world)
    binding = skin.binding
    rest = binding.rest_points
    top = np.arange(len(rest) - 8, len(rest))
    mesh = binding.mesh
    version = mesh.version
    for time, weight in ((0.0, 0.5), (5.0, 0.75), (10.0, 1.0)):
        update_skins(world, time)
        points, _ = skel.apply_blend_shapes(binding, np.array([weight], dtype=np.float32))
        # UsdSkel's rule: between the inbetween at 0.5 (+0.3 z) and the primary shape at 1 (+0.4 x).
        alpha = (weight - 0.5) / 0.5
        expected = rest.copy()
        expected[top] += (1.0 - alpha) * np.array([0.0, 0.0, 0.3]) + alpha * np.array([0.4, 0.0, 0.0])
        np.testing.assert_allclose(points, expected, atol=1e-6)
        np.testing.assert_allclose(mesh.positions, expected[binding.vertex_point], atol=1e-6)
        np.testing.assert_allclose(engine_skinned(world, skin), usd_skinned(loaded, time)[binding.vertex_point],
                                   atol=1e-5)
    assert mesh.version > version


# -- (e) rest and bind poses ----------------------------------------------------------------------


def test_without_animation_the_rest_pose_else_the_bind_pose(tmp_path: Path) -> None:
    world, loaded = load(limb_stage(tmp_path / "rest.usda", animated=False, rest_angle=45.0))
    skin = the_skin(world)
    assert not skin.binding.time_varying
    posed = engine_skinned(world, skin)
    np.testing.assert_allclose(posed, usd_skinned(loaded, 0.0)[skin.binding.vertex_point], atol=1e-5)
    assert posed[:, 0].min() < -0.5  # bent by 45 degrees
    assert update_skins(world, 10.0) == 0  # nothing time-varying: evaluated once
    world, _loaded = load(limb_stage(tmp_path / "bind.usda", animated=False, rest_angle=None))
    skin = the_skin(world)
    np.testing.assert_allclose(engine_skinned(world, skin), skin.binding.mesh.positions, atol=1e-6)


# -- (f) shadows follow -------------------------------------------------------------------------------


def test_the_shadow_follows_the_limb(tmp_path: Path, renderer: Renderer) -> None:
    world, _loaded = load(limb_stage(tmp_path / "limb.usda", floor=True))
    system = RenderSystem(renderer)
    shadows = renderer.find(ShadowPass)
    frames = []
    for time in (0.0, 0.0, 10.0):
        update_skins(world, time)
        flush(world.transforms)
        system.process(world, 0.0)
        frames.append((renderer.read_hdr(), shadows.reused))
    assert frames[1][1] and not frames[2][1]  # kept while still, redrawn once the limb moved
    floor_only = renderer.read_gbuffer()["rt1"][..., 1] > 0.99  # floor pixels (normal +Y)
    changed = np.abs(frames[2][0] - frames[1][0]).max(axis=-1) > 0.05
    assert (changed & floor_only).sum() > 10


# -- (g) broken bindings ----------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", ["index", "count"])
def test_a_broken_binding_warns_once_and_draws_the_mesh_unskinned(tmp_path: Path, bad: str) -> None:
    world, loaded = load(limb_stage(tmp_path / "limb.usda", bad=bad))
    assert world.get_component(Skin) == []
    mine = [w for w in loaded.warnings if w.startswith("/Limb/Mesh") and "unskinned" in w]
    assert len(mine) == 1, loaded.warnings
    entity = world.entity("/Limb/Mesh")
    assert entity is not None and world.has_component(entity, MeshRenderer)


# -- the vertex -> point mapping ----------------------------------------------------------------------


def test_vertices_map_to_their_points_through_subsets_and_coincident_points() -> None:
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    # Two quads sharing an edge through duplicated (coincident) points 4, 5 = 1, 2.
    points = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (1, 0, 0), (1, 1, 0), (2, 0, 0), (2, 1, 0)],
                      dtype=np.float32)
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in points])
    mesh.CreateFaceVertexCountsAttr([4, 4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 4, 6, 7, 5])
    mesh.CreateSubdivisionSchemeAttr("none")
    st = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                           UsdGeom.Tokens.faceVarying)
    # A UV seam along the shared edge: the coincident corners differ in UV, so they stay apart.
    st.Set([(0, 0), (0.5, 0), (0.5, 1), (0, 1), (0.6, 0), (1, 0), (1, 1), (0.6, 1)])
    from engine.scene.mesh import read_mesh
    from engine.scene.problems import Problems

    time = Usd.TimeCode.Default()
    subsets = [np.array([1]), np.array([0])]  # reorders the triangles: face 1's first
    read = read_mesh(mesh, time, Problems(), subsets=subsets)
    assert read is not None
    influence = np.arange(8, dtype=np.uint64)  # every point its own influences
    found, ambiguous = skel.vertex_points(mesh, time, read.data, points.astype(np.float64), influence)
    assert found is not None and ambiguous == 0
    np.testing.assert_array_equal(points[found], read.data.positions)
    # The right quad's vertices come from points 4..7, the left one's from 0..3.
    right = read.data.indices[: 2].reshape(-1)
    assert set(found[right].tolist()) == {4, 5, 6, 7}
    # Without the seam the weld merges the coincident corners: those vertices are ambiguous (counted).
    st.GetAttr().Clear()
    read = read_mesh(mesh, time, Problems(), subsets=subsets)
    assert read is not None
    found, ambiguous = skel.vertex_points(mesh, time, read.data, points.astype(np.float64), influence)
    assert found is not None and ambiguous == 2


# -- subdivision surfaces ----------------------------------------------------------------------------


def test_a_skinned_subdivision_surface_is_its_skinned_cage_refined(tmp_path: Path, renderer: Renderer) -> None:
    from engine.scene.mesh import refined_vertices

    world, loaded = load(limb_stage(tmp_path / "limb.usda", scheme="catmullClark"))
    skin = the_skin(world)
    assert not skin.on_gpu and skin.binding.read.refined is not None
    mesh = skin.binding.mesh
    for time in (0.0, 10.0):
        version = mesh.version
        update_skins(world, time)
        cage = usd_skinned(loaded, time)
        expected, _normals = refined_vertices(skin.binding.read, cage)
        np.testing.assert_allclose(mesh.positions, expected, atol=1e-5)
        assert (mesh.version > version) == (time == 10.0)
        box = np.stack([expected.min(axis=0), expected.max(axis=0)])
        np.testing.assert_allclose(skin.bounds, box, atol=1e-6)
    flat(world)
    depth = gbuffer_of(renderer, world)["depth"]
    assert (depth < 1.0).sum() > 100  # drawn (unskinned program, posed vertices)


def test_a_transparent_skinned_mesh_is_posed_by_the_transparent_pass(tmp_path: Path, renderer: Renderer) -> None:
    from engine.render.transparent import TransparentPass

    world, _loaded = load(limb_stage(tmp_path / "limb.usda"))
    world.materials["glass"] = Material(diffuse_color=(0.0, 0.0, 0.0), emissive_color=(4.0, 0.0, 0.0), opacity=0.5)
    for _entity, mesh_renderer in world.get_component(MeshRenderer):
        mesh_renderer.material = "glass"
    system = RenderSystem(renderer)
    reds = []
    for time in (0.0, 10.0):
        update_skins(world, time)
        flush(world.transforms)
        system.process(world, 0.0)
        assert len(renderer.find(TransparentPass).drawn) == 1
        reds.append(renderer.read_hdr()[..., 0] > 1.0)
    assert reds[0].sum() > 20 and (reds[0] ^ reds[1]).sum() > 20  # drawn, and moved with the elbow


def test_a_local_lights_shadow_tiles_are_redrawn_when_the_limb_moves(tmp_path: Path, renderer: Renderer) -> None:
    from engine.render.local_shadows import LocalShadowPass

    path = limb_stage(tmp_path / "limb.usda", floor=True)
    stage = Usd.Stage.Open(str(path))
    light = UsdLux.SphereLight.Define(stage, "/Lamp")
    light.AddTranslateOp().Set(Gf.Vec3d(0.5, 3.0, 0.5))
    light.CreateRadiusAttr(0.1)
    light.CreateIntensityAttr(50.0)
    stage.GetRootLayer().Save()
    world, _loaded = load(path)
    system = RenderSystem(renderer)
    pass_ = renderer.find(LocalShadowPass)
    redrawn = []
    for time in (0.0, 0.0, 10.0):
        update_skins(world, time)
        flush(world.transforms)
        system.process(world, 0.0)
        redrawn.append(list(pass_.redrawn))
    assert redrawn[0] == ["/Lamp"] and redrawn[1] == [] and redrawn[2] == ["/Lamp"]


def test_a_reload_of_the_skinned_layer_keeps_the_play_head_and_the_pose(tmp_path: Path) -> None:
    from engine.app import App
    from engine.scene.reconcile import SceneReloader
    from engine.session import start_animation

    path = limb_stage(tmp_path / "limb.usda", floor=True)
    world, loaded = load(path)
    app = App(world, animator=start_animation(world, loaded, 10.0))
    reloader = SceneReloader(world, loaded)
    app.step(1 / 24)
    skin = the_skin(world)
    posed = engine_skinned(world, skin)
    expected = usd_skinned(loaded, 10.0)[skin.binding.vertex_point]
    np.testing.assert_allclose(posed, expected, atol=1e-5)
    text = path.read_text()
    head = text.index("{", text.index('def Mesh "Mesh"')) + 1
    edited = text[:head] + "\n        uniform bool doubleSided = 1" + text[head:]  # the skinned mesh itself changes
    edited = edited.replace("(-4, -0.5, -4)", "(-5, -0.5, -4)")  # and the floor
    assert edited.count("doubleSided = 1") == 1 and "(-5, -0.5, -4)" in edited
    path.write_text(edited)
    assert reloader.reload({path}).error is None
    world.timeline.playing = False
    app.step(1 / 24)
    skin = the_skin(world)
    assert world.timeline.time == 10.0
    from engine.components.render import MeshRenderer

    assert world.component(world.entity("/Limb/Mesh"), MeshRenderer).double_sided  # the edit is in
    np.testing.assert_allclose(engine_skinned(world, skin), expected, atol=1e-5)  # still the pose at 10
