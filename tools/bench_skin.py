"""Benchmark UsdSkel skinning: what posing a skinned mesh costs a frame, and the SKINNED G-buffer draw.

The scene (written to a temporary folder): a tube of RINGS x SIDES points (50,000 by default) along
+Y, bound to a chain of JOINTS joints with 4 influences a point, every joint bending over 96 time
codes; linear blend or dual quaternions; and a Catmull-Clark tube of SUBDIVISION_POINTS cage points,
whose skinned cage is refined on the CPU each frame. Measured:

* ``update_skins``: one frame's pose (UsdSkel's ComputeSkinningTransforms, the skeleton-to-mesh
  transform, the posed bounds), at a new time code each frame; median over the frames;
* the G-buffer pass's GPU time (``Renderer.profile``) with the mesh skinned, and with the same mesh
  drawn unskinned (its Skin removed), medians over the frames.

    python tools/bench_skin.py [--points 50000] [--joints 20] [--frames 48] [--size 1280x720]
                               [--subdivision-points 3200] [--markdown]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdSkel


def write_scene(path: Path, points: int, joints: int, method: str, scheme: str = "none") -> Path:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(96)
    camera = UsdGeom.Camera.Define(stage, "/Camera")
    camera.AddTranslateOp().Set(Gf.Vec3d(0.0, 2.0, 7.0))
    sides = 64
    rings = max(points // sides, 2)
    angle = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ys = np.linspace(0.0, 4.0, rings)
    p = np.stack([np.tile(0.3 * np.cos(angle), rings), np.repeat(ys, sides), np.tile(0.3 * np.sin(angle), rings)], 1)
    ring, side = np.meshgrid(np.arange(rings - 1), np.arange(sides), indexing="ij")
    a = (ring * sides + side).ravel()
    b = (ring * sides + (side + 1) % sides).ravel()
    quads = np.stack([a, a + sides, b + sides, b], axis=1)
    UsdSkel.Root.Define(stage, "/Tube")
    skel = UsdSkel.Skeleton.Define(stage, "/Tube/Skel")
    names = ["j0"]
    for i in range(1, joints):
        names.append(f"{names[-1]}/j{i}")
    step = 4.0 / joints
    skel.CreateJointsAttr(names)
    skel.CreateBindTransformsAttr([Gf.Matrix4d().SetTranslate(Gf.Vec3d(0, i * step, 0)) for i in range(joints)])
    skel.CreateRestTransformsAttr([Gf.Matrix4d().SetTranslate(Gf.Vec3d(0, step if i else 0, 0))
                                   for i in range(joints)])
    anim = UsdSkel.Animation.Define(stage, "/Tube/Skel/Anim")
    anim.CreateJointsAttr(names)
    anim.CreateTranslationsAttr([Gf.Vec3f(0, step if i else 0, 0) for i in range(joints)])
    anim.CreateScalesAttr([Gf.Vec3h(1, 1, 1)] * joints)
    rotations = anim.CreateRotationsAttr()
    for t in range(0, 97, 4):
        bend = 30.0 * np.sin(t / 96.0 * 2.0 * np.pi) / joints * 4
        rotations.Set([Gf.Quatf(Gf.Rotation(Gf.Vec3d(0, 0, 1), bend).GetQuat())] * joints, t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    mesh = UsdGeom.Mesh.Define(stage, "/Tube/Mesh")
    mesh.CreatePointsAttr(p.astype(np.float32))
    mesh.CreateFaceVertexCountsAttr(np.full(len(quads), 4, dtype=np.int32))
    mesh.CreateFaceVertexIndicesAttr(quads.astype(np.int32).ravel())
    mesh.CreateSubdivisionSchemeAttr(scheme)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    # 4 influences: the two nearest joints below and above, by distance along the tube.
    at = p[:, 1] / step
    base = np.clip(np.floor(at).astype(int) - 1, 0, joints - 4)
    index = base[:, None] + np.arange(4)[None, :]
    weight = np.maximum(0.0, 1.5 - np.abs(at[:, None] - index - 0.5))
    weight /= np.maximum(weight.sum(axis=1, keepdims=True), 1e-9)
    binding.CreateJointIndicesPrimvar(False, 4).Set(index.astype(np.int32).ravel())
    binding.CreateJointWeightsPrimvar(False, 4).Set(weight.astype(np.float32).ravel())
    if method != "classicLinear":
        binding.CreateSkinningMethodAttr(method)
    stage.GetRootLayer().Save()
    return path


def measure(points: int, joints: int, frames: int, size: tuple[int, int], method: str,
            scheme: str = "none") -> dict[str, float]:
    from engine.components.render import Skin
    from engine.render.gpu import create_context
    from engine.render.renderer import Renderer
    from engine.render.shaders import ShaderLibrary
    from engine.scene.load import load_scene
    from engine.systems.render import RenderSystem
    from engine.systems.skinning import update_skins
    from engine.systems.transform import flush
    from engine.world import World

    with tempfile.TemporaryDirectory() as folder:
        file = write_scene(Path(folder) / "tube.usda", points, joints, method, scheme)
        world = World()
        loaded = load_scene(file, world)
        ctx = create_context()
        shaders = ShaderLibrary(ctx)
        renderer = Renderer(ctx, size, shaders)
        renderer.profile = True
        system = RenderSystem(renderer)
        poses, skinned, plain = [], [], []
        (entity, skin), = world.get_component(Skin)
        vertices = len(skin.joints)
        for frame in range(frames + 2):
            start = time.perf_counter()
            update_skins(world, 1.0 + frame * 96.0 / (frames + 2))
            poses.append((time.perf_counter() - start) * 1e3)
            flush(world.transforms)
            system.process(world, 0.0)
            skinned.append(renderer.timings["gbuffer"])
        world.remove_component(entity, Skin)
        for _frame in range(frames + 2):
            system.process(world, 0.0)
            plain.append(renderer.timings["gbuffer"])
        renderer.release()
        shaders.release()
        ctx.release()
        del loaded
    return {
        "vertices": float(vertices),
        "update_skins_ms": statistics.median(poses[2:]),
        "gbuffer_skinned_ms": statistics.median(skinned[2:]),
        "gbuffer_plain_ms": statistics.median(plain[2:]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=50_000)
    parser.add_argument("--joints", type=int, default=20)
    parser.add_argument("--frames", type=int, default=48)
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--subdivision-points", type=int, default=3_200,
                        help="cage points of the Catmull-Clark tube (posed on the CPU); 0: skip it")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    rows = []
    for method in ("classicLinear", "dualQuaternion"):
        found = measure(args.points, args.joints, args.frames, (width, height), method)
        rows.append((method, found))
    if args.subdivision_points:
        found = measure(args.subdivision_points, args.joints, args.frames, (width, height), "classicLinear",
                        "catmullClark")
        rows.append(("catmullClark cage, CPU", found))
    if args.markdown:
        print("| method | vertices | joints | update_skins / frame | G-buffer skinned | G-buffer unskinned |")
        print("|---|---:|---:|---:|---:|---:|")
    for method, f in rows:
        if args.markdown:
            print(f"| {method} | {int(f['vertices']):,} | {args.joints} | {f['update_skins_ms']:.2f} ms | "
                  f"{f['gbuffer_skinned_ms']:.2f} ms | {f['gbuffer_plain_ms']:.2f} ms |")
        else:
            print(f"{method}: {int(f['vertices'])} vertices, {args.joints} joints: update_skins "
                  f"{f['update_skins_ms']:.2f} ms, G-buffer skinned {f['gbuffer_skinned_ms']:.2f} ms, "
                  f"unskinned {f['gbuffer_plain_ms']:.2f} ms")


if __name__ == "__main__":
    main()
