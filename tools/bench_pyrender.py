"""Speculum against pyrender on the same scene, same resolution, interleaved in one process.

pyrender (github.com/mmatl/pyrender) is the well-known Python PBR renderer: forward shading of the
glTF metallic-roughness model with PyOpenGL, headless through EGL, 4x MSAA, no image-based light.
It is NOT a dependency of Speculum: install it into the venv for this benchmark only
(``pip install pyrender``; it pins PyOpenGL 3.1.0), and run with ``PYOPENGL_PLATFORM=egl``
(set here when unset).

The scene is the one Speculum loads (default: scenes/shaderballs.usda, else the demo scene),
handed to pyrender as the FrameData Speculum draws from: every draw's mesh (positions, normals,
uvs, each GeomSubset group its own primitive), world matrix, material (base colour, metallic and
roughness factors; their textures, packed as glTF wants: metallic in blue, roughness in green;
normal and emissive maps), the directional lights, the camera; pyrender's ambient light is the
environment's mean radiance (it has no image-based light). Speculum is timed doing what it does by
default (shadows, SSAO, SSR, IBL, sky), then with SSAO and SSR off, then with shadows, SSAO and SSR
off (IBL and sky only), the settings switched on the camera between frames.

A frame, for both: draw and read the 8-bit image back to the host (pyrender's render() also
reads depth; Speculum's frame is RenderSystem.process + read_ldr, with ctx.finish()). Each Speculum
way is timed with its shadow atlas redrawn (ShadowPass.cache off: what every frame costs while the
camera or the scene moves); the default also with the atlas kept (a still scene). Rounds alternate
the renderers and the ways; the figures are medians, the ratios medians of per-round ratios.

    PYOPENGL_PLATFORM=egl python tools/bench_pyrender.py [SCENE] [--size 1280x720] [--rounds 15] [--settle 5]
        [--markdown] [--images DIR]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402

from engine import resources  # noqa: E402
from engine.components.render import Material, TextureData  # noqa: E402
from engine.render.frame import FrameData  # noqa: E402
from engine.render.ibl import environment_of  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def default_scene() -> Path:
    shaderballs = REPO / "scenes" / "shaderballs.usda"
    return shaderballs if shaderballs.exists() else resources.demo_scene()


def _rgb8(texture: TextureData, srgb_to_linear: bool = False) -> np.ndarray:
    """(H, W, 3) uint8 of a TextureData (grey expanded)."""
    p = np.asarray(texture.pixels)
    if p.ndim == 2:
        p = p[..., None]
    if p.dtype != np.uint8:
        p = np.clip(p.astype(np.float32) * 255.0, 0, 255).astype(np.uint8)
    if p.shape[2] == 1:
        p = np.repeat(p, 3, axis=2)
    return np.ascontiguousarray(p[..., :3])


def pyrender_material(material: Material, textures: dict[str, TextureData]) -> Any:
    import pyrender

    def tex(name: str) -> TextureData | None:
        ref = material.textures.get(name)
        return textures.get(ref.texture) if ref is not None else None

    kwargs: dict[str, Any] = {
        "baseColorFactor": [*material.diffuse_color, 1.0],
        "metallicFactor": float(material.metallic),
        "roughnessFactor": float(material.roughness),
        "emissiveFactor": list(material.emissive_color),
    }
    albedo = tex("diffuseColor")
    if albedo is not None:
        kwargs["baseColorTexture"] = pyrender.Texture(source=_rgb8(albedo), source_channels="RGB")
        kwargs["baseColorFactor"] = [1.0, 1.0, 1.0, 1.0]
    metallic, roughness = tex("metallic"), tex("roughness")
    if metallic is not None or roughness is not None:
        ref = next(t for t in (metallic, roughness) if t is not None)
        h, w = np.asarray(ref.pixels).shape[:2]
        packed = np.zeros((h, w, 3), np.uint8)
        if roughness is not None and np.asarray(roughness.pixels).shape[:2] == (h, w):
            packed[..., 1] = _rgb8(roughness)[..., 0]
            kwargs["roughnessFactor"] = 1.0
        if metallic is not None and np.asarray(metallic.pixels).shape[:2] == (h, w):
            packed[..., 2] = _rgb8(metallic)[..., 0]
            kwargs["metallicFactor"] = 1.0
        kwargs["metallicRoughnessTexture"] = pyrender.Texture(source=packed, source_channels="RGB")
    normal = tex("normal")
    if normal is not None:
        kwargs["normalTexture"] = pyrender.Texture(source=_rgb8(normal), source_channels="RGB")
    return pyrender.MetallicRoughnessMaterial(**kwargs)


def pyrender_scene(frame: FrameData, size: tuple[int, int]) -> Any:
    """The pyrender scene of Speculum's frame (see the module docstring)."""
    import pyrender

    env = environment_of(frame)
    if env.texture is not None:
        mean = np.asarray(env.texture.pixels, dtype=np.float64).reshape(-1, np.asarray(env.texture.pixels).shape[-1])
        ambient = mean[:, :3].mean(axis=0) * env.radiance
    else:
        ambient = env.radiance
    scene = pyrender.Scene(ambient_light=[float(c) for c in ambient], bg_color=[0.0, 0.0, 0.0, 1.0])
    materials: dict[int, Any] = {}
    meshes: dict[tuple[str, int], Any] = {}
    for draw in frame.draws:
        mesh = draw.mesh
        groups = mesh.groups if (mesh.groups is not None and draw.materials is not None) else [(0, len(mesh.indices))]
        group_materials = draw.materials if draw.materials is not None else [draw.material]
        key = (draw.mesh_key, id(draw.materials[0]) if draw.materials else id(draw.material))
        pm = meshes.get(key)
        if pm is None:
            primitives = []
            for i, (first, count) in enumerate(groups):
                material = group_materials[i] if i < len(group_materials) else draw.material
                pmat = materials.get(id(material))
                if pmat is None:
                    pmat = materials[id(material)] = pyrender_material(material, frame.textures)
                primitives.append(
                    pyrender.Primitive(
                        positions=mesh.positions,
                        normals=mesh.normals,
                        texcoord_0=mesh.uvs,
                        indices=mesh.indices[first : first + count],
                        material=pmat,
                    )
                )
            pm = meshes[key] = pyrender.Mesh(primitives=primitives)
        if draw.instances is None:
            scene.add(pm, pose=draw.world)
        else:
            for m in draw.instances:
                scene.add(pm, pose=draw.world @ m)
    for light in frame.lights:
        radiance = np.asarray(light.radiance, dtype=float)
        intensity = float(radiance.max()) if radiance.max() > 0 else 0.0
        color = radiance / intensity if intensity > 0 else np.ones(3)
        z = np.asarray(light.direction, dtype=float)
        pose = np.eye(4)
        pose[:3, 2] = z  # pyrender lights shine along their -Z, like ours
        x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        pose[:3, 0] = x
        pose[:3, 1] = np.cross(z, x)
        scene.add(pyrender.DirectionalLight(color=color, intensity=intensity), pose=pose)
    tan_y = 1.0 / frame.projection[1, 1]
    camera = pyrender.PerspectiveCamera(
        yfov=2 * float(np.arctan(tan_y)), aspectRatio=size[0] / size[1], znear=frame.near, zfar=frame.far
    )
    scene.add(camera, pose=np.linalg.inv(frame.view))
    return scene


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=None)
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--settle", type=int, default=5,
                        help="frames drawn after each switch of effects before the timed one (SSR's history "
                             "and its reuse of the previous frames' rays: 5)")
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--images", type=Path, help="write both frames as PNGs into this folder")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    scene_path = args.scene or default_scene()

    try:
        import pyrender
    except ImportError as error:
        print(f"pyrender is not installed ({error}); `pip install pyrender` into the venv to compare", file=sys.stderr)
        return 2
    from PIL import Image

    from engine.app import App
    from engine.render.gpu import create_context
    from engine.render.renderer import Renderer
    from engine.render.shadows import ShadowPass
    from engine.scene.load import load_scene
    from engine.systems.render import RenderSystem
    from engine.world import World

    os.environ.setdefault("SPECULUM_CACHE_DIR", tempfile.mkdtemp(prefix="speculum-bench-"))
    world = World("bench")
    load_scene(scene_path, world)
    ctx = create_context()
    renderer = Renderer(ctx, (width, height))
    system = RenderSystem(renderer)
    app = App(world, render=system)
    with ctx:
        app.run(2)  # compiles shaders, uploads, computes the IBL maps
        ctx.finish()
    frame = system.last_frame
    assert frame is not None
    offscreen = pyrender.OffscreenRenderer(width, height)
    scene = pyrender_scene(frame, (width, height))
    color, _depth = offscreen.render(scene)  # warm-up: uploads
    offscreen.render(scene)

    from engine.components.effects import SSAO, SSR, TAA, Bloom, Shadows

    camera = world.active_camera
    assert camera is not None
    on = {Shadows: True, SSAO: True, SSR: True, TAA: True, Bloom: True}
    ways: dict[str, tuple[dict[type, bool], bool]] = {
        "Speculum, every default effect: shadows (atlas redrawn), SSAO, SSR, TAA, auto exposure, bloom, IBL, sky":
            (on, False),
        "Speculum, the same, shadow atlas kept (a still scene)": (on, True),
        "Speculum, SSAO and SSR off: shadows (atlas redrawn), TAA, auto exposure, bloom, IBL, sky":
            ({**on, SSAO: False, SSR: False}, False),
        "Speculum, SSAO, SSR, TAA and bloom off: shadows (atlas redrawn), auto exposure, IBL, sky":
            ({**on, SSAO: False, SSR: False, TAA: False, Bloom: False}, False),
        "Speculum, shadows, SSAO, SSR, TAA and bloom off: auto exposure, IBL, sky":
            ({Shadows: False, SSAO: False, SSR: False, TAA: False, Bloom: False}, False),
    }

    def use(enabled: dict[type, bool], cached: bool) -> None:
        for kind, on in enabled.items():
            component = world.try_component(camera, kind)
            if component is not None:
                component.enabled = on
        renderer.find(ShadowPass).cache = cached

    times: dict[str, list[float]] = {name: [] for name in ways}
    pyrender_ms: list[float] = []
    images: dict[str, np.ndarray] = {}
    for _ in range(args.rounds):
        for name, (enabled, cached) in ways.items():
            with ctx:
                use(enabled, cached)
                for _ in range(args.settle):  # the switch's frames: its history, its atlas, SSR's reuse
                    system.process(world, 0.0)
                ctx.finish()
                t0 = time.perf_counter()
                system.process(world, 0.0)
                images[name] = renderer.read_ldr()
                ctx.finish()
                times[name].append((time.perf_counter() - t0) * 1e3)
        t0 = time.perf_counter()
        color, _depth = offscreen.render(scene)
        pyrender_ms.append((time.perf_counter() - t0) * 1e3)
    ratios = {name: statistics.median([s / p for s, p in zip(v, pyrender_ms, strict=True)])
              for name, v in times.items()}
    if args.images is not None:
        args.images.mkdir(parents=True, exist_ok=True)
        for i, name in enumerate(ways):
            Image.fromarray(images[name]).save(args.images / f"speculum-{i}.png")
        Image.fromarray(color).save(args.images / "pyrender.png")
    offscreen.delete()
    with ctx:
        renderer.release()
    p = statistics.median(pyrender_ms)
    triangles = sum(len(d.mesh.indices) * (1 if d.instances is None else len(d.instances)) for d in frame.draws)
    if args.markdown:
        print(f"Scene {scene_path.name}, {width}x{height}, {triangles:,} triangles, {args.rounds} interleaved rounds; "
              f"{platform.machine()}, {os.cpu_count()} cores, {ctx.info['GL_RENDERER']}.\n")
        print("| renderer | frame + readback (ms, median) | ratio to pyrender |")
        print("|---|---|---|")
        for name, v in times.items():
            print(f"| {name} | {statistics.median(v):.1f} | {ratios[name]:.2f} |")
        print(f"| pyrender {pyrender.__version__}: forward, 4x MSAA, no IBL, no shadows | {p:.1f} | 1.00 |")
    else:
        for name, v in times.items():
            print(f"{name}: {statistics.median(v):.1f} ms (ratio {ratios[name]:.2f})")
        print(f"pyrender: {p:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
