"""Sequences across processes (engine/farm.py): `render --time START:END -o out.####.png`,
--skip-existing, --jobs N and --ray (a local Ray of two workers), equal to a single process bit
for bit, a killed worker's frames rendered again, progress lines when the output is no terminal."""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from test_animation import write_animated

from engine.cli import TimeRange, frame_path, main
from engine.farm import chunks

SIZE = ["--size", "64x48"]


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}  # everything there: no leftovers either


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    return write_animated(tmp_path_factory.mktemp("farm") / "anim.usda")


@pytest.fixture(scope="module")
def single(scene: Path, tmp_path_factory) -> dict[str, bytes]:
    """The reference: the sequence 0..44 every 4 codes, rendered by this process."""
    out = tmp_path_factory.mktemp("single")
    assert main(["render", str(scene), "--time", "0:44:4", "-o", str(out / "f.####.png"), *SIZE]) == 0
    files = _files(out)
    assert len(files) == 12
    return files


def test_chunks_are_contiguous_even_and_split_at_gaps() -> None:
    assert chunks(list(range(10)), 3) == [(0, 3), (4, 7), (8, 9)]
    assert chunks(list(range(4)), 8) == [(0, 0), (1, 1), (2, 2), (3, 3)]
    assert chunks([0, 1, 2, 7, 8, 9], 2) == [(0, 2), (7, 9)]
    covered = [i for a, b in chunks([1, 2, 3, 5, 6, 9], 4) for i in range(a, b + 1)]
    assert covered == [1, 2, 3, 5, 6, 9]


def test_frame_numbers_are_padded_as_the_pattern_says() -> None:
    whole = TimeRange(0, 48, 4)
    assert frame_path(Path("out/f.####.png"), 12.0, whole) == Path("out/f.0012.png")
    assert frame_path(Path("f_#.exr"), 123.0, whole).name == "f_123.exr"  # wider than the run: not cut
    half = TimeRange(0, 2, 0.5)
    assert [frame_path(Path("f.###.npy"), c, half).name for c in half.codes()] == [
        "f.000.0.npy", "f.000.5.npy", "f.001.0.npy", "f.001.5.npy", "f.002.0.npy"]
    assert frame_path(Path("f.####.png"), -4.0, TimeRange(-8, 0, 4)).name == "f.-004.png"


def test_a_sequence_is_one_file_per_time_code_each_as_rendered_alone(scene: Path, single: dict[str, bytes],
                                                                     tmp_path: Path) -> None:
    assert list(single) == [f"f.{c:04d}.png" for c in range(0, 48, 4)]
    alone = tmp_path / "alone.png"
    assert main(["render", str(scene), "--time", "24", "-o", str(alone), *SIZE]) == 0
    assert alone.read_bytes() == single["f.0024.png"]  # no history carried from the frames before it


def test_skip_existing_resumes_an_interrupted_sequence(scene: Path, single: dict[str, bytes], tmp_path: Path) -> None:
    out = tmp_path / "resume"
    out.mkdir()
    for name in list(single)[:5]:  # an interrupted job left five frames
        (out / name).write_bytes(single[name])
    kept = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert main(["render", str(scene), "--time", "0:44:4", "-o", str(out / "f.####.png"), "--skip-existing",
                 *SIZE]) == 0
    assert _files(out) == single
    assert all((out / name).stat().st_mtime_ns == mtime for name, mtime in kept.items())  # left as they were


def test_jobs_render_the_same_files_as_one_process(scene: Path, single: dict[str, bytes], tmp_path: Path,
                                                   caplog) -> None:
    out = tmp_path / "jobs"
    with caplog.at_level(logging.INFO, logger="speculum"):
        assert main(["render", str(scene), "--time", "0:44:4", "-o", str(out / "f.####.png"), "--jobs", "2",
                     *SIZE]) == 0
    assert _files(out) == single
    assert "12 frame(s) written" in caplog.text and "on 2 process(es)" in caplog.text


def _kill_first_worker(out: Path, deadline: float) -> list[int]:
    """SIGKILL the worker rendering chunk 0 into `out` once it wrote its first frame; returns its pid."""
    killed: list[int] = []
    while time.monotonic() < deadline and not killed:
        if any(out.glob("f.*.png")):
            for entry in Path("/proc").iterdir():
                if not entry.name.isdigit():
                    continue
                try:
                    argv = (entry / "cmdline").read_bytes().split(b"\0")
                except OSError:
                    continue
                if b"--chunk" in argv and argv[argv.index(b"--chunk") + 1].startswith(b"0:") and \
                        str(out).encode() in b" ".join(argv):
                    os.kill(int(entry.name), signal.SIGKILL)
                    killed.append(int(entry.name))
        time.sleep(0.005)
    return killed


@pytest.mark.parametrize("runner", [["--jobs", "2"], ["--ray", "--jobs", "2"]], ids=["processes", "ray"])
def test_a_killed_workers_frames_are_rendered_again(scene: Path, single: dict[str, bytes], tmp_path: Path,
                                                    caplog, runner: list[str]) -> None:
    if "--ray" in runner:
        pytest.importorskip("ray", reason="the ray package is a dev dependency; without it --ray says so")
    out = tmp_path / "killed"
    killer: list[list[int]] = []
    thread = threading.Thread(target=lambda: killer.append(_kill_first_worker(out, time.monotonic() + 120)))
    thread.start()
    try:
        with caplog.at_level(logging.INFO, logger="speculum"):
            # --frames 4: each time code runs 4 frames, so a worker is slow enough to be caught mid-chunk
            status = main(["render", str(scene), "--time", "0:44:4", "-o", str(out / "f.####.png"), "--frames", "4",
                           *runner, *SIZE])
    finally:
        thread.join()
    assert killer and killer[0], "no worker was caught running"
    assert status == 0
    assert "missing after try 1: rendering them again" in caplog.text
    assert "(2 tries)" in caplog.text
    reference = tmp_path / "reference"
    assert main(["render", str(scene), "--time", "0:44:4", "-o", str(reference / "f.####.png"), "--frames", "4",
                 *SIZE]) == 0
    assert _files(out) == _files(reference)


def test_frames_still_missing_after_the_retries_are_reported_one_by_one(scene: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "unwritable"
    out.mkdir()
    (out / "f.0008.png").mkdir()  # a folder where a frame must go: that frame cannot be written
    status = main(["render", str(scene), "--time", "0:12:4", "-o", str(out / "f.####.png"), "--jobs", "2",
                   "--retries", "1", *SIZE])
    err = capsys.readouterr().err
    assert status == 1
    assert "1 of 4 frame(s) not written after 2 tries on 2 process(es)" in err
    assert "f.0008.png (time code 8)" in err


def test_sequence_arguments_are_checked_before_anything_runs(scene: Path, tmp_path: Path, capsys) -> None:
    assert main(["render", str(scene), "--time", "0:8", "-o", str(tmp_path / "f.png")]) == 2
    assert "needs #### in the file name" in capsys.readouterr().err
    assert main(["render", str(scene), "--jobs", "2", "-o", str(tmp_path / "f.png")]) == 2
    assert "--jobs is for sequences" in capsys.readouterr().err
    for bad in ("8:0", "0:8:0", "0:8:x", "1:2:3:4"):
        with pytest.raises(SystemExit):
            main(["render", str(scene), "--time", bad, "-o", str(tmp_path / "f.####.png")])
