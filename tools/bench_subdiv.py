"""Subdivision surface benchmark: the chess set's load with and without refinement, and the cost of
refining a 10,000-quad mesh per level.

    .venv/bin/python tools/bench_subdiv.py [--runs 3] [--out /tmp/subdiv_bench.md] [SCENE]

1. Load: ``load_scene(SCENE, World())`` in a fresh Python process per run (nothing USD parsed
   before is reused), with the default level rule (``subdivision_level=None``) and with
   ``subdivision_level=0`` (the cages); median seconds over the runs, the triangles of the World's
   meshes, the levels the rule chose, and the peak resident memory of the process (largest run).
   SCENE defaults to the OpenChessSet of ../shared/usd-wg (21 Catmull-Clark meshes, 400k faces).
2. Refinement: a 100 x 100 grid of quads (10,000 faces, a sine bump so every vertex moves), for
   levels 1..4: the time to build the Refiner (topology and stencils, what a first load pays) and
   the time of ``Refiner.refine_points`` (what a new frame of the same topology pays), median over
   the runs, and the refined face count.

Prints a markdown table and writes it, with the command line, to --out.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CHESS = ROOT.parent / "shared" / "usd-wg" / "full_assets" / "OpenChessSet" / "chess_set.usda"


def worker(path: str, level: str) -> None:
    """One load in this (fresh) process; prints a JSON line."""
    import logging
    import resource

    logging.basicConfig(level=logging.CRITICAL)
    sys.path.insert(0, str(ROOT))
    from engine.scene import load_scene
    from engine.world import World

    world = World("bench-subdiv")
    start = time.perf_counter()
    loaded = load_scene(path, world, subdivision_level=None if level == "default" else int(level))
    seconds = time.perf_counter() - start
    triangles = sum(len(m.indices) for m in world.meshes.values())
    levels = sorted({lv for _, lv in loaded.subdivided.values()})
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps({"seconds": seconds, "triangles": triangles, "levels": levels, "rss_mb": rss,
                      "meshes": len(loaded.subdivided)}))


def load_runs(path: Path, level: str, runs: int) -> dict:
    results = []
    for _ in range(runs):
        out = subprocess.run([sys.executable, __file__, "--worker", str(path), level], check=True,
                             capture_output=True, text=True).stdout
        results.append(json.loads(out.strip().splitlines()[-1]))
    return {
        "seconds": statistics.median(r["seconds"] for r in results),
        "triangles": results[0]["triangles"],
        "levels": results[0]["levels"],
        "meshes": results[0]["meshes"],
        "rss_mb": max(r["rss_mb"] for r in results),
    }


def refine_runs(runs: int) -> list[tuple[int, int, float, float]]:
    """(level, refined faces, build seconds, refine_points seconds) per level, medians."""
    import numpy as np

    sys.path.insert(0, str(ROOT))
    from engine.scene.subdiv import Refiner

    n = 100
    ij = np.stack(np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij"), -1).reshape(-1, 2).astype(float)
    points = np.concatenate([ij, 3.0 * np.sin(ij[:, :1] * 0.1) * np.cos(ij[:, 1:] * 0.1)], axis=1)
    base = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    quads = np.stack([base, base + n + 1, base + n + 2, base + 1], axis=1).ravel()
    counts = np.full(n * n, 4)
    Refiner(counts, quads, len(points), "catmullClark", 1).refine_points(points)  # compile the kernels
    rows = []
    for level in (1, 2, 3, 4):
        build, apply = [], []
        faces = 0
        for _ in range(runs):
            t0 = time.perf_counter()
            refiner = Refiner(counts, quads, len(points), "catmullClark", level)
            t1 = time.perf_counter()
            refiner.refine_points(points)
            t2 = time.perf_counter()
            build.append(t1 - t0)
            apply.append(t2 - t1)
            faces = refiner.counts.size
        rows.append((level, faces, statistics.median(build), statistics.median(apply)))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", default=str(CHESS))
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--out", default="/tmp/subdiv_bench.md")
    parser.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(*args.worker)
        return 0
    scene = Path(args.scene)
    lines = [
        f"Subdivision (`{' '.join(['python', 'tools/bench_subdiv.py', *(argv or sys.argv[1:])])}`; "
        f"{platform.processor() or platform.machine()}, {args.runs} runs, medians):",
        "",
        f"| {scene.name} load | levels | meshes | triangles | seconds | peak RSS (MB) |",
        "|---|---|---|---|---|---|",
    ]
    for label, level in (("default rule", "default"), ("cages (level 0)", "0")):
        r = load_runs(scene, level, args.runs)
        lines.append(f"| {label} | {', '.join(map(str, r['levels']))} | {r['meshes']} | {r['triangles']:,} | "
                     f"{r['seconds']:.2f} | {r['rss_mb']:.0f} |")
    lines += [
        "",
        "| 10k-quad grid, level | refined faces | build Refiner (s) | refine_points (s) |",
        "|---|---|---|---|",
    ]
    for level, faces, build, apply in refine_runs(args.runs):
        lines.append(f"| {level} | {faces:,} | {build:.3f} | {apply:.3f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
