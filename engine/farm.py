"""Rendering a sequence across processes: `render --jobs N` (local processes) and `--ray [ADDRESS]`.

The time codes of a sequence (`--time START:END[:STEP]`) are split into contiguous chunks, one per
worker; each worker is `speculum render` itself, given the same arguments and ``--chunk FIRST:LAST``
(indices into the sequence's time codes), so it opens the scene once, makes its own headless GL
context and writes its frames to the output pattern. A frame of a sequence is rendered as it would
be alone (the play head held at its time code, history cut: cli._render_sequence), so the files do
not depend on which worker drew them: they equal a single-process render bit for bit.

When the workers are done, the frames whose file is missing (a worker that failed or was killed)
are given to new workers, each missing run of frames a chunk of its own, up to ``retries`` times;
what is still missing is reported frame by frame with the last worker's error, and the command
fails. ``--skip-existing`` lets a worker leave the frames a previous try (or job) wrote. The
temporary files of writes a killed worker left are removed at the end.

With ``--ray``, each chunk is a Ray task (``ray.remote``) that runs the worker's command line in a
Ray worker process; without an address a local Ray is started on this machine with ``--jobs``
CPUs (default: all). A cluster needs a GPU (or a software GL) per worker, the scene and its assets
at the same path on every node, and the output folder on shared storage (docs/pipeline.md).
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from engine import progress
from engine.imageio import temporaries

log = logging.getLogger("speculum")

#: (first, last) indices of a worker's share of a sequence's time codes, inclusive.
Chunk = tuple[int, int]

#: Seconds between two looks at the output folder while workers run (for the progress display).
POLL = 0.2


@dataclass(slots=True)
class FarmResult:
    """What a farmed sequence did: frames written (including by retries), tries used, and the
    frames still missing with the last error of the worker that had them."""

    written: int = 0
    tries: int = 0
    missing: dict[int, str] = field(default_factory=dict)


def chunks(indices: Sequence[int], parts: int) -> list[tuple[int, int]]:
    """`indices` (sorted) split into at most `parts` runs of consecutive indices, as even as can be,
    each (first, last) inclusive; a gap in `indices` always starts a new run."""
    runs: list[list[int]] = []
    for i in indices:
        if runs and runs[-1][-1] == i - 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    out: list[tuple[int, int]] = []
    total = len(indices)
    for run in runs:
        share = max(1, round(parts * len(run) / total)) if total else 1
        size = -(-len(run) // share)
        out += [(run[k], run[min(k + size, len(run)) - 1]) for k in range(0, len(run), size)]
    return out


def render_farm(worker_argv: Callable[[tuple[int, int]], list[str]], files: Sequence[Path], *, jobs: int,
                skip_existing: bool = False, retries: int = 2, ray_address: str | None = None) -> FarmResult:
    """Render the frames whose files are `files` (index i of the sequence -> files[i]) with
    `jobs` workers, each running ``speculum`` with ``worker_argv(chunk)``; see the module docstring.
    `skip_existing`: the frames whose file exists are left as they are (and the workers are told
    ``--skip-existing``, which their retries need). `ray_address`: None for local processes,
    ``local`` for a Ray started here, else a Ray cluster's address."""
    result = FarmResult()
    before = {i: key for i, f in enumerate(files) if (key := _stat(f)) is not None}

    def written(i: int) -> bool:
        """Whether frame i's file is this job's: a file written since it began (outputs are written
        by a rename, so a new file has a new identity) or, skipping existing ones, one that was there."""
        key = _stat(files[i])
        return key is not None and (key != before.get(i) or skip_existing)

    todo = [i for i in range(len(files)) if not (skip_existing and i in before)]
    runner = _RayRunner(ray_address, jobs) if ray_address is not None else _ProcessRunner(jobs)
    try:
        with progress.task("frames", total=len(files), unit="frames") as task:
            task.advance(len(files) - len(todo), note="already there")
            errors: dict[tuple[int, int], str] = {}
            for attempt in range(retries + 1):
                if not todo:
                    break
                result.tries += 1
                task.base = task.done  # this try's frames count from here
                work = chunks(todo, jobs)
                if attempt:
                    log.warning("%d frame(s) missing after try %d: rendering them again (%d chunk(s))", len(todo),
                                attempt, len(work))
                errors = runner.run([worker_argv(c) for c in work], work, partial(_tick, task, list(todo), written))
                todo = [i for i in todo if not written(i)]
            for i in todo:
                result.missing[i] = next((e for (a, b), e in errors.items() if a <= i <= b), "no file was written")
    finally:
        runner.close()
    for file in files:  # what a worker killed mid-write left (imageio writes by a rename)
        for stale in temporaries(file):
            stale.unlink(missing_ok=True)
    result.written = sum(1 for i in range(len(files)) if _stat(files[i]) not in (None, before.get(i)))
    return result


def _stat(path: Path) -> tuple[int, int, int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


def _tick(task: progress.Task, todo: list[int], written: Callable[[int], bool]) -> None:
    done = len(todo) - sum(1 for i in todo if not written(i))
    if done > task.done - task.base:
        task.advance(done - (task.done - task.base))


def worker_command(argv: list[str]) -> list[str]:
    """The command line of a worker process: this Python running the engine's command line."""
    return [sys.executable, "-m", "engine.cli", *argv]


class _ProcessRunner:
    """Workers as local processes, `jobs` at a time."""

    def __init__(self, jobs: int) -> None:
        self.jobs = max(1, jobs)

    def run(self, argvs: list[list[str]], work: list[Chunk], tick: Callable[[], None]) -> dict[Chunk, str]:
        """Run every command (at most `jobs` at once); returns chunk -> error of those that failed."""
        errors: dict[tuple[int, int], str] = {}
        pending = list(zip(work, argvs, strict=True))
        running: list[tuple[tuple[int, int], subprocess.Popen[bytes], Any]] = []
        while pending or running:
            while pending and len(running) < self.jobs:
                chunk, argv = pending.pop(0)
                log_file = _temp_log()
                process = subprocess.Popen(worker_command(argv), stdout=subprocess.DEVNULL, stderr=log_file,
                                           env={**os.environ, "SPECULUM_WORKER": f"{chunk[0]}:{chunk[1]}"})
                running.append((chunk, process, log_file))
            time.sleep(POLL)
            tick()
            still = []
            for chunk, process, log_file in running:
                code = process.poll()
                if code is None:
                    still.append((chunk, process, log_file))
                    continue
                if code != 0:
                    errors[chunk] = _failure(code, log_file)
                log_file.close()
            running = still
        tick()
        return errors

    def close(self) -> None:
        pass


class _RayRunner:
    """Workers as Ray tasks, on the cluster at `address` or a local Ray of `jobs` CPUs."""

    def __init__(self, address: str, jobs: int) -> None:
        try:
            import ray
        except ImportError:
            raise RuntimeError("--ray needs the ray package: pip install 'speculum[ray]' (or: pip install ray)") \
                from None
        self.ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            if address == "local":
                ray.init(num_cpus=max(1, jobs), include_dashboard=False, log_to_driver=False,
                         runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(sys.path)}})
            else:
                ray.init(address=address, log_to_driver=False)
        self.task = ray.remote(num_cpus=1, max_retries=0)(_ray_render)

    def run(self, argvs: list[list[str]], work: list[Chunk], tick: Callable[[], None]) -> dict[Chunk, str]:
        errors: dict[tuple[int, int], str] = {}
        refs = {self.task.remote(argv): chunk for argv, chunk in zip(argvs, work, strict=True)}
        remaining = list(refs)
        while remaining:
            done, remaining = self.ray.wait(remaining, num_returns=len(remaining), timeout=POLL)
            tick()
            for ref in done:
                chunk = refs[ref]
                try:
                    code, text = self.ray.get(ref)
                except Exception as error:  # the worker died (killed, out of memory): its frames are retried
                    errors[chunk] = f"the Ray worker failed: {type(error).__name__}: {str(error).splitlines()[0]}"
                    continue
                if code != 0:
                    errors[chunk] = text or f"exit status {code}"
        tick()
        return errors

    def close(self) -> None:
        if self._started:
            self.ray.shutdown()


def _ray_render(argv: list[str]) -> tuple[int, str]:
    """A Ray task: one worker's chunk, in the Ray worker process (its own GL context)."""
    proc = subprocess.run(worker_command(argv), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=False)
    return proc.returncode, _last_lines(proc.stderr.decode("utf-8", "replace"))


def _temp_log() -> Any:
    import tempfile

    return tempfile.TemporaryFile()


def _failure(code: int, log_file: Any) -> str:
    log_file.seek(0)
    text = _last_lines(log_file.read().decode("utf-8", "replace"))
    if code < 0:
        return f"the worker was killed (signal {-code})" + (f": {text}" if text else "")
    return text or f"the worker exited with status {code}"


def _last_lines(text: str, lines: int = 3) -> str:
    return " | ".join(line.strip() for line in text.strip().splitlines()[-lines:])
