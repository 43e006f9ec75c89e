"""Benchmark a 48-frame sequence rendered by one process, by `--jobs 2` and by `--ray --jobs 2`.

Each way runs `speculum render SCENE --time 1:48 -o DIR/f.####.png` as a fresh command (scene load,
GL context and shader compiles included, as a user would run it), `--rounds` times in turn; the
table gives the median wall time of each and the speed-up over one process, and checks that every
way wrote the same files bit for bit.

    python tools/bench_farm.py [SCENE] [--size 320x180] [--rounds 3] [--markdown]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WAYS = {"one process": [], "--jobs 2": ["--jobs", "2"], "--ray --jobs 2": ["--ray", "--jobs", "2"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", default=None)
    parser.add_argument("--size", default="320x180")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--frames", type=int, default=48)
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    times: dict[str, list[float]] = {way: [] for way in WAYS}
    outputs: dict[str, dict[str, bytes]] = {}
    with tempfile.TemporaryDirectory() as folder:
        for r in range(args.rounds):
            for way, extra in WAYS.items():
                out = Path(folder) / f"{r}-{way.replace(' ', '_')}"
                command = [sys.executable, "-m", "engine.cli", "--quiet", "render",
                           *([args.scene] if args.scene else []), "--time", f"1:{args.frames}",
                           "-o", str(out / "f.####.png"), "--size", args.size, *extra]
                t0 = time.perf_counter()
                subprocess.run(command, check=True)
                times[way].append(time.perf_counter() - t0)
                outputs[way] = {p.name: p.read_bytes() for p in sorted(out.iterdir())}
    same = all(outputs[way] == outputs["one process"] for way in WAYS)
    base = statistics.median(times["one process"])
    if args.markdown:
        print(f"| {args.frames} frames at {args.size} | median wall time (s) | speed-up | runs (s) |")  # noqa: T201
        print("|---|---|---|---|")  # noqa: T201
    for way, runs in times.items():
        median = statistics.median(runs)
        row = ", ".join(f"{t:.1f}" for t in runs)
        if args.markdown:
            print(f"| {way} | {median:.1f} | {base / median:.2f}x | {row} |")  # noqa: T201
        else:
            print(f"{way}: {median:.1f} s (speed-up {base / median:.2f}x; runs {row})")  # noqa: T201
    print(f"files identical across the ways: {same}")  # noqa: T201


if __name__ == "__main__":
    main()
