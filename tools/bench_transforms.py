"""Benchmark TransformSystem against a naive per-entity pyglm loop (issue: the engine's spine).

10,000 entities in hierarchies of depth 1-4. Three frames are timed, each many times, medians kept:
all entities changed, 1 % changed, nothing changed; the naive loop (what a per-object engine does:
for each entity in parent-first order, world = parent_world * T * R * S with pyglm) runs in the
same process on the same data.

    python tools/bench_transforms.py [--entities 10000] [--repeat 50] [--markdown]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable

import numba
import numpy as np
from pyglm import glm

from engine.components import Transform
from engine.systems.transform import flush
from engine.world import World


def build_world(entities: int, seed: int = 1) -> tuple[World, list[int]]:
    """A forest of `entities` entities whose depths run from 1 to 4 (a quarter at each depth)."""
    rng = np.random.default_rng(seed)
    world = World("bench")
    by_depth: list[list[int]] = [[], [], [], []]
    order: list[int] = []
    for i in range(entities):
        depth = i % 4 if i >= 4 else i  # depths 1..4 stored as 0..3
        parent = None
        if depth > 0:
            candidates = by_depth[depth - 1]
            parent = candidates[int(rng.integers(len(candidates)))]
        q = glm.angleAxis(float(rng.uniform(0, 6.28)), glm.normalize(glm.vec3(*rng.normal(size=3))))
        e = world.spawn(
            f"/e{i}",
            parent=parent,
            translation=rng.uniform(-10, 10, 3),
            rotation=q,
            scale=rng.uniform(0.5, 2.0, 3),
        )
        by_depth[depth].append(e)
        order.append(e)
    flush(world.transforms)
    return world, order


def naive_frame(rows: list[tuple[glm.vec3, glm.quat, glm.vec3, int]], out: list[glm.mat4]) -> None:
    """The per-entity loop: parents come before children in `rows`."""
    for i, (t, r, s, parent) in enumerate(rows):
        local = glm.translate(t) * glm.mat4_cast(r) * glm.scale(s)
        out[i] = local if parent < 0 else out[parent] * local


def timed_ms(fn: Callable[[], None]) -> float:
    t0 = time.perf_counter()
    fn()
    return (time.perf_counter() - t0) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--entities", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=200, help="interleaved rounds")
    parser.add_argument("--markdown", action="store_true", help="print a markdown table row set")
    args = parser.parse_args()

    world, order = build_world(args.entities)
    store = world.transforms
    n = store.count
    rng = np.random.default_rng(2)

    def change_all() -> None:
        store.dirty[: store.count] = True
        store.any_dirty = True
        flush(store)

    few = rng.choice(n, size=max(1, n // 100), replace=False)

    def change_one_percent() -> None:
        store.dirty[few] = True
        store.any_dirty = True
        flush(store)

    def change_none() -> None:
        flush(store)

    # The naive loop over the same data, parents first (rows are allocated parent-first here).
    index = {e: i for i, e in enumerate(order)}
    rows = []
    for e in order:
        tr = world.component(e, Transform)
        p = tr.parent
        rows.append((tr.translation, tr.rotation, tr.scale, -1 if p is None else index[p]))
    out = [glm.mat4() for _ in rows]

    # Check both give the same matrices before timing anything.
    change_all()
    naive_frame(rows, out)
    ref = np.array([np.array(m) for m in out])  # pyglm converts to the mathematical layout
    got = store.world_matrices(np.array([store.row_of(e) for e in order]))
    err = float(np.abs(ref - got).max())
    assert err < 1e-3, f"TransformSystem and the naive loop disagree by {err}"

    # Interleaved rounds, so that the machine's ups and downs hit every case alike; the speed-up
    # is the median of the per-round ratios.
    cases: dict[str, Callable[[], None]] = {
        "all changed": change_all,
        "1 % changed": change_one_percent,
        "nothing changed": change_none,
        "naive loop": lambda: naive_frame(rows, out),
    }
    samples: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.repeat):
        for name, fn in cases.items():
            samples[name].append(timed_ms(fn))
    results = {name: statistics.median(v) for name, v in samples.items()}
    ratio = statistics.median(n / a for n, a in zip(samples["naive loop"], samples["all changed"], strict=True))
    naive = results.pop("naive loop")
    machine = (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}"
    )
    if args.markdown:
        print(f"Machine: {machine}; {args.entities} entities, depth 1-4, medians of {args.repeat} interleaved rounds\n")
        print("| frame | TransformSystem (ms) | naive pyglm loop (ms) | speed-up |")
        print("|---|---|---|---|")
        for name, ms in results.items():
            if name == "all changed":
                print(f"| {name} | {ms:.3f} | {naive:.2f} | {ratio:.1f}x |")
            else:
                print(f"| {name} | {ms:.4f} | - | - |")
    else:
        print(machine)
        for name, ms in results.items():
            print(f"{name:>16}: {ms:8.3f} ms")
        print(f"{'naive loop':>16}: {naive:8.3f} ms  (all changed is {ratio:.1f}x faster, median of ratios)")


if __name__ == "__main__":
    main()
