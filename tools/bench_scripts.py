"""Benchmark ScriptSystem's per-frame cost against a bare Python loop calling the same methods (issue 8).

N entities (1,000 and 10,000 by default), each with one trivial script (``update`` adds one to a
counter). Per round, timed in turn: ScriptSystem.process on a steady frame; the bare loop
``for s in scripts: s.update(dt)`` over the same instances; the ScriptSystem of the spine issue
(lists rebuilt from esper every frame, kept here for comparison); and a frame right after the set
of components changed (ScriptSystem's rebuild). Rounds are interleaved so the machine's ups and
downs hit every case alike; figures are medians, the ratio is the median of per-round ratios.

    python tools/bench_scripts.py [--entities 1000 10000] [--repeat 200] [--markdown]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable

from engine.scripts import Script, Scripts, attach
from engine.systems.script import ScriptSystem
from engine.world import World

DT = 1.0 / 60.0


class Tick(Script):
    """The trivial script: one attribute increment per update."""

    def on_start(self) -> None:
        self.ticks = 0

    def update(self, dt: float) -> None:
        self.ticks += 1


def previous_process(world: World, dt: float) -> None:
    """ScriptSystem.process as the spine issue wrote it: lists rebuilt from esper each frame. (Its
    flags were plain attributes; the private ones read here are today's equivalents.)"""
    scripts = [s for _, holder in world.get_component(Scripts) for s in holder.instances]
    fresh = [s for s in scripts if s._enabled and not s._started and not s._destroyed]
    for script in fresh:
        script.on_start()
    for script in scripts:
        if script._enabled and script._started and not script._destroyed:
            script.update(dt)


def build(entities: int) -> tuple[World, ScriptSystem, list[Tick], int]:
    world = World("bench")
    system = ScriptSystem()
    system.install(world)
    scripts = []
    first = -1
    for i in range(entities):
        e = world.spawn(f"/e{i}")
        first = e if first < 0 else first
        script = Tick()
        attach(world, e, script)
        scripts.append(script)
    system.process(world, DT)  # starts them all
    return world, system, scripts, first


def timed_ms(fn: Callable[[], None]) -> float:
    t0 = time.perf_counter()
    fn()
    return (time.perf_counter() - t0) * 1e3


def bench(entities: int, repeat: int) -> dict[str, float]:
    world, system, scripts, first = build(entities)

    def script_system() -> None:
        system.process(world, DT)

    def bare_loop() -> None:
        for s in scripts:
            s.update(DT)

    def previous() -> None:
        previous_process(world, DT)

    holder = world.component(first, Scripts)

    def after_change() -> None:
        system.process(world, DT)

    # Both loops call every script's update once per run.
    before = [s.ticks for s in scripts]
    script_system()
    bare_loop()
    assert all(s.ticks == b + 2 for s, b in zip(scripts, before, strict=True)), "the loops disagree"

    samples: dict[str, list[float]] = {"ScriptSystem": [], "bare loop": [], "previous": [], "after change": []}
    for _ in range(repeat):
        samples["ScriptSystem"].append(timed_ms(script_system))
        samples["bare loop"].append(timed_ms(bare_loop))
        samples["previous"].append(timed_ms(previous))
        world.add_component(first, holder)  # what attach() does: the set of scripts changed
        samples["after change"].append(timed_ms(after_change))
    out = {name: statistics.median(v) for name, v in samples.items()}
    out["ratio"] = statistics.median(a / b for a, b in zip(samples["ScriptSystem"], samples["bare loop"], strict=True))
    out["previous ratio"] = statistics.median(
        a / b for a, b in zip(samples["previous"], samples["bare loop"], strict=True)
    )
    world.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--entities", type=int, nargs="+", default=[1_000, 10_000])
    parser.add_argument("--repeat", type=int, default=200, help="interleaved rounds")
    parser.add_argument("--markdown", action="store_true", help="print a markdown table")
    args = parser.parse_args()
    cpu = platform.processor() or platform.machine()
    machine = f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"
    results = {n: bench(n, args.repeat) for n in args.entities}
    if args.markdown:
        print(f"Machine: {machine}; medians of {args.repeat} interleaved rounds\n")
        print("| entities | ScriptSystem (ms) | bare loop (ms) | ratio | spine's ScriptSystem (ms, ratio) "
              "| frame after a change (ms) |")
        print("|---|---|---|---|---|---|")
        for n, r in results.items():
            print(f"| {n:,} | {r['ScriptSystem']:.3f} | {r['bare loop']:.3f} | {r['ratio']:.2f}x "
                  f"| {r['previous']:.3f} ({r['previous ratio']:.2f}x) | {r['after change']:.3f} |")
    else:
        print(machine)
        for n, r in results.items():
            print(f"{n:>6} entities: ScriptSystem {r['ScriptSystem']:.3f} ms, bare loop {r['bare loop']:.3f} ms "
                  f"-> {r['ratio']:.2f}x; spine's ScriptSystem {r['previous']:.3f} ms ({r['previous ratio']:.2f}x); "
                  f"frame after a change {r['after change']:.3f} ms")


if __name__ == "__main__":
    main()
