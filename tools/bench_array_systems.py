"""Benchmark an array system against scripts doing the same work (issue 18: 100,000 entities spun by
an array system, update <= 5 ms).

N entities (100,000 by default) with a Transform and a Spin, spun by the built-in Spinner array
system (engine/systems/spin.py) in real App frames. Timed per frame, from ``App.timings``: the
``arrays`` stage (Spinner's update and its write-back, dirty marking included) and the ``flush``
after it (TransformSystem recomposing the N rotated world matrices). Three layouts:

- ``views``: the entities were made in one go, so every column is one run of rows and the system
  gets views of the stores;
- ``gathered``: every other entity of 2N has a Spin, so rows are gathered into copies and the
  written rotations scattered back;
- ``scripts``: the same spin done by one Rotator script per entity (the per-entity Python path),
  with fewer frames (``--script-frames``) since each is slow.

Also the one-off cost of finding the matching rows after entities came or went. Figures are
medians over the frames; the two Spinner layouts are stepped in turn, frame by frame.

    python tools/bench_array_systems.py [--entities 100000] [--frames 200] [--script-frames 10] [--markdown]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

from pyglm import glm

from engine.app import App
from engine.components.columns import columns
from engine.scripts import attach
from engine.scripts.builtins import Rotator
from engine.systems import arrays
from engine.systems.spin import Spin

DT = 1.0 / 60.0


def spun_app(entities: int, every: int) -> App:
    """An App whose world has `entities` * `every` entities, every `every`-th with a Spin."""
    app = App()
    world, store = app.world, columns(app.world)
    for i in range(entities * every):
        e = world.spawn(f"/e{i}")
        if i % every == 0:
            store.add(e, Spin(speed=float(i % 360), axis=glm.vec3(0.0, 1.0, 0.0)))
    app.run(2, dt=DT)  # the first frame finds the rows and composes every matrix
    return app


def scripted_app(entities: int) -> App:
    app = App()
    world = app.world
    for i in range(entities):
        attach(world, world.spawn(f"/e{i}"), Rotator(speed=float(i % 360)))
    app.run(2, dt=DT)
    return app


def frames(apps: list[App], count: int, stages: tuple[str, ...]) -> list[dict[str, float]]:
    """Median ms of `stages` per App over `count` rounds; each round steps every App once, so the
    machine's ups and downs hit them alike."""
    samples: list[dict[str, list[float]]] = [{name: [] for name in stages} for _ in apps]
    for _ in range(count):
        for app, sample in zip(apps, samples, strict=True):
            app.step(DT)
            for name in stages:
                sample[name].append(app.timings[name] * 1e3)
    return [{name: statistics.median(v) for name, v in sample.items()} for sample in samples]


def rebuild_ms(app: App) -> float:
    """The time to find the matching rows again (what a frame after a spawn or destroy adds)."""
    system = next(s for s in arrays.systems_of(app.world) if s.name == "Spinner")
    store = columns(app.world)
    table = store.table(Spin)
    t0 = time.perf_counter()
    arrays._build_match(app.world, type(system), {Spin: table}, (table.version,))
    return (time.perf_counter() - t0) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--entities", type=int, default=100_000)
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--script-frames", type=int, default=10)
    parser.add_argument("--script-entities", type=int, default=None, help="default: --entities")
    parser.add_argument("--markdown", action="store_true", help="print a markdown table")
    args = parser.parse_args()
    n = args.entities
    rows: list[tuple[str, float, float]] = []

    contiguous, scattered = spun_app(n, 1), spun_app(n, 2)
    views, gathered = frames([contiguous, scattered], args.frames, ("arrays", "flush"))
    rebuild = rebuild_ms(contiguous)
    contiguous.close()
    scattered.close()
    rows.append((f"Spinner, {n:,} entities, columns as views", views["arrays"], views["flush"]))
    rows.append((f"Spinner, {n:,} of {2 * n:,} entities, gathered and scattered", gathered["arrays"],
                 gathered["flush"]))

    m = args.script_entities or n
    app = scripted_app(m)
    (scripted,) = frames([app], args.script_frames, ("scripts", "flush"))
    app.close()
    rows.append((f"{m:,} Rotator scripts ({args.script_frames} frames)", scripted["scripts"], scripted["flush"]))

    cpu = platform.processor() or platform.machine()
    machine = f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"
    if args.markdown:
        print(f"Machine: {machine}. Median ms per frame ({args.frames} frames; scripts {args.script_frames}).\n")
        print("| case | update (ms) | flush (ms) | total (ms) |")
        print("|---|---:|---:|---:|")
        for name, update, flush in rows:
            print(f"| {name} | {update:.2f} | {flush:.2f} | {update + flush:.2f} |")
        ratio = rows[2][1] / rows[0][1] * (n / m)
        print(f"\nFinding the matching rows again after entities came or went: {rebuild:.1f} ms ({n:,} rows). "
              f"Per entity, the array system's update is {ratio:.0f}x faster than the scripts'.")
    else:
        print(machine)
        for name, update, flush in rows:
            print(f"{name:60s} update {update:8.2f} ms   flush {flush:6.2f} ms")
        print(f"row rebuild {rebuild:.1f} ms")


if __name__ == "__main__":
    main()
