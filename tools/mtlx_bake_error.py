"""Measure the MaterialX bake (engine/scene/materialx.py): its time, and its error against the graph
evaluated per pixel at 4x the resolution (what a generated shader would compute).

    python tools/mtlx_bake_error.py [--size 512]

Each graph is written as a .mtlx document with its images (smooth synthetic patterns, 8-bit), read
through the engine's own graph builder, baked at the resolution of its largest image (256^2 when
procedural), then the bake is sampled bilinearly (repeat) at the texel centres of a grid 4x finer
and compared with the graph evaluated directly on that grid. Prints one row per graph: bake time
(best of 3, images already decoded), RMS and max absolute error (values in [0, 1]).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from engine.scene.materialx import Graphs, _SurfaceReader, read_document
from engine.scene.mtlx_nodes import Evaluator, Grid, images, sample
from engine.scene.problems import Problems
from engine.scene.textures import Textures
from engine.world import World


def write_image(path: Path, pixels: np.ndarray) -> None:
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], "uint8")
    out = oiio.ImageOutput.create(str(path))
    assert out is not None and out.open(str(path), spec)
    out.write_image(np.ascontiguousarray(pixels))
    out.close()


def pattern(size: int, seed: int, channels: int = 3) -> np.ndarray:
    """A periodic image: four random sinusoids per channel (1 to 31 cycles across), 8-bit."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / size
    out = np.zeros((size, size, channels))
    for c in range(channels):
        for _ in range(4):
            fx, fy = rng.integers(1, 32, 2)
            out[..., c] += np.sin(2 * np.pi * (fx * x + fy * y) + rng.uniform(0, 6.3))
    out = (out - out.min()) / (out.max() - out.min())
    return np.rint(out * 255).astype(np.uint8)


GRAPHS = {
    "two images mixed by a ramp, tinted": '''
    <image name="a" type="color3"><input name="file" type="filename" value="a.png" colorspace="srgb_texture" /></image>
    <image name="b" type="color3"><input name="file" type="filename" value="b.png" colorspace="srgb_texture" /></image>
    <multiply name="tinted" type="color3"><input name="in1" type="color3" nodename="a" />
      <input name="in2" type="color3" value="0.9, 0.7, 0.5" /></multiply>
    <ramplr name="ramp" type="float"><input name="valuel" type="float" value="0" />
      <input name="valuer" type="float" value="1" /></ramplr>
    <mix name="out_node" type="color3"><input name="fg" type="color3" nodename="tinted" />
      <input name="bg" type="color3" nodename="b" /><input name="mix" type="float" nodename="ramp" /></mix>''',
    "image x image (different resolutions)": '''
    <image name="a" type="color3"><input name="file" type="filename" value="a.png" /></image>
    <image name="c" type="color3"><input name="file" type="filename" value="c.png" /></image>
    <multiply name="out_node" type="color3"><input name="in1" type="color3" nodename="a" />
      <input name="in2" type="color3" nodename="c" /></multiply>''',
    "procedural checkerboard 8 x 8 (256^2)": '''
    <checkerboard name="out_node" type="color3"><input name="uvtiling" type="vector2" value="8, 8" /></checkerboard>''',
    "image tiled 4 x 4 (tiledimage) *": '''
    <tiledimage name="out_node" type="color3"><input name="file" type="filename" value="a.png" />
      <input name="uvtiling" type="vector2" value="4, 4" /></tiledimage>''',
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=512, help="side of the input images, pixels")
    size = parser.parse_args().size
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        write_image(root / "a.png", pattern(size, 1))
        write_image(root / "b.png", pattern(size, 2))
        write_image(root / "c.png", pattern(size // 2, 3))
        print(f"{'graph':44s} {'bake (ms)':>10s} {'RMS error':>10s} {'max error':>10s}")
        for title, body in GRAPHS.items():
            file = root / "graph.mtlx"
            file.write_text(f'<?xml version="1.0"?>\n<materialx version="1.39" colorspace="lin_rec709">\n'
                            f'  <nodegraph name="G">{body}\n    <output name="out" type="color3" nodename="out_node" />'
                            '\n  </nodegraph>\n  <standard_surface name="S" type="surfaceshader">\n'
                            '    <input name="base_color" type="color3" nodegraph="G" output="out" />\n'
                            '  </standard_surface>\n</materialx>\n')
            problems = Problems()
            world = World("bake-error")
            doc = read_document(file)
            surface = Graphs(problems, "/M").surface(doc.getNode("S"), file)
            reader = _SurfaceReader(surface, "/M", "bake", Textures(world, problems), problems)
            graph = surface.inputs["base_color"]
            sizes = [p.shape[:2] for p in (reader._image(i) for i in images(graph)) if p is not None]
            height, width = max(sizes, key=lambda s: s[0] * s[1]) if sizes else (256, 256)
            best = float("inf")
            for _ in range(3):
                start = time.perf_counter()
                baked = Evaluator(Grid.square(height, width), reader._image).value(graph, "color3")
                best = min(best, time.perf_counter() - start)
            baked = np.broadcast_to(baked, (height, width, 3)).astype(np.float32).astype(np.float64)
            fine = Grid.square(4 * height, 4 * width)
            exact = Evaluator(fine, reader._image).value(graph, "color3")
            wrap_s, wrap_t = reader._wraps(graph, "color3", height, width)  # as the bake's TextureRef
            modes = {"repeat": "periodic", "clamp": "clamp"}
            looked_up = sample(baked, fine.uv, modes[wrap_s], modes[wrap_t], np.zeros(3))
            error = np.abs(looked_up - exact)
            print(f"{title:44s} {best * 1e3:10.0f} {np.sqrt((error ** 2).mean()):10.4f} {error.max():10.3f}")
            assert not problems.items, [p.message for p in problems.items]
            world.close()


if __name__ == "__main__":
    main()
