"""Skinning: pose every Skin at the frame's time code (before TransformSystem and RenderSystem).

:func:`update_skins` is what the AnimationSystem calls each frame (engine/systems/animation.py).
For each Skin with a UsdSkel binding it evaluates the skeleton at the time code
(engine/scene/skel.py: ``ComputeSkinningTransforms``, the skeleton-to-mesh transform, blend
shapes), writes ``Skin.matrices``, ``skel_to_mesh`` and ``bounds`` and bumps ``Skin.version``
when they changed; blend shapes are applied on the CPU into the MeshData, whose version is bumped.
A skin whose pose cannot change with time (no animation, nothing time-varying above it) is evaluated
once; a call at the time code of the last one costs one comparison per skin. The GPU does the
skinning itself (shaders/common/skinning.glsl).
"""

from __future__ import annotations

from collections import defaultdict

from engine.components.render import Skin
from engine.scene import skel
from engine.world import World


def update_skins(world: World, time_code: float) -> int:
    """Pose every Skin of `world` at `time_code` (a USD time code, NaN for the default time);
    returns how many changed."""
    changed = 0
    time = float(time_code)
    for _entity, skin in world.get_component(Skin):
        if skel.pose(skin, time):
            changed += 1
    return changed


def describe_skeletons(world: World) -> list[str]:
    """One line per skeleton that deforms meshes of `world`, for ``speculum check``: its path, joint
    count, animation source (or rest pose), and its skinned meshes with their method, influences
    and blend shapes. Empty when the scene has none."""
    by_skeleton: dict[str, list[Skin]] = defaultdict(list)
    for _entity, skin in world.get_component(Skin):
        binding = skin.binding
        by_skeleton[binding.skeleton if binding is not None else "(made in code)"].append(skin)
    lines = []
    for path in sorted(by_skeleton):
        skins = by_skeleton[path]
        first = skins[0].binding
        joints = first.joint_count if first is not None else len(skins[0].matrices)
        if first is None:
            source = "no binding"
        elif first.animation:
            source = f"animation {first.animation}" + (" (time-varying)" if first.time_varying else " (static)")
        else:
            source = "no animation: rest pose"
        meshes = []
        for skin in sorted(skins, key=lambda s: s.key):
            method = "dual quaternion" if skin.dual_quaternion else "linear blend"
            if not skin.on_gpu:
                method += ", subdivision surface posed on the CPU"
            blend = skin.binding.blend if skin.binding is not None else None
            shapes = f", {blend.query.GetNumBlendShapes()} blend shapes" if blend is not None else ""
            meshes.append(f"{skin.key} ({len(skin.joints)} vertices, {method}{shapes})")
        counted = "no joints (blend shapes only)" if first is not None and first.blend_only else f"{joints} joints"
        lines.append(f"{path}: {counted}, {source}; skins {len(skins)} mesh(es): {', '.join(meshes)}")
    return lines
