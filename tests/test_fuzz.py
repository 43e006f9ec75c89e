"""The fuzz suite (tests/fuzzing.py): every input that ever failed, replayed; and a short seeded
campaign of new ones. tools/fuzz.py runs longer campaigns (docs/reliability.md).

Each case runs ``speculum check`` and ``speculum render`` on a broken scene in a worker process;
a case fails on an exit status other than 0, 1 or 2 (or than the one its case.json expects), a
traceback, a hang, a crash, NaN/Inf/negative radiance in the image, or raw warnings or control
characters on the terminal.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import fuzzing
import pytest

#: The CI campaign: this many new cases from this seed (the tool runs hundreds).
RUNS = 24
SEED = 20261217


@pytest.fixture(scope="module")
def worker() -> Iterator[fuzzing.Worker]:
    w = fuzzing.Worker()
    yield w
    w.stop()


def _report(case: fuzzing.Case, outcomes: list[fuzzing.Outcome]) -> str:
    return "\n".join(
        f"{case.mutation}\n  {' '.join(o.argv)}\n  {o.failure}\n  " + "\n  ".join(o.output.strip().splitlines()[-8:])
        for o in outcomes
        if o.failure
    )


CORPUS = fuzzing.corpus_names()  # the cases are copied into each test's own tmp_path, not at collection


def test_the_corpus_holds_every_class_of_the_issue() -> None:
    names = set(CORPUS)
    for expected in ("segfault-color-temperature-nan", "bad-utf8-near-a-syntax-error", "corrupt-crate-file",
                     "xform-ops-nan-inf-string", "named-pipe-reference-sublayer-texture",
                     "layers-each-referencing-the-next-twice", "unwritable-outputs", "set-out-of-range"):
        assert expected in names


@pytest.mark.parametrize("name", CORPUS)
def test_an_input_that_once_failed_no_longer_does(worker: fuzzing.Worker, name: str, tmp_path: Path) -> None:
    ((_, case),) = fuzzing.corpus_cases(work=tmp_path, only=name)
    outcomes = fuzzing.run_case(worker, case)
    assert not any(o.failure for o in outcomes), _report(case, outcomes)


def test_a_short_campaign_finds_no_failure(worker: fuzzing.Worker, tmp_path: Path) -> None:
    failures = []
    kinds = set()
    for case, outcomes in fuzzing.campaign(RUNS, SEED, tmp_path):
        kinds.add(case.kind)
        if any(o.failure for o in outcomes):
            failures.append(_report(case, outcomes))
    assert not failures, "\n\n".join(failures)
    assert len(kinds) >= 6, kinds  # the campaign exercised many kinds of breakage


def test_the_classifier_sees_each_kind_of_failure(tmp_path: Path) -> None:
    import numpy as np

    assert fuzzing.classify(["check"], 0, "fine").failure == ""
    assert fuzzing.classify(["check"], 3, "").failure == "exit status 3"
    assert fuzzing.classify(["check"], 1, "Traceback (most recent call last):\n").failure == "traceback"
    assert "warning" in fuzzing.classify(["check"], 0, "/x/y.py:3: RuntimeWarning: overflow\n").failure
    assert "control" in fuzzing.classify(["check"], 0, "ok \x1b[2J").failure
    out = tmp_path / "x.npy"
    np.save(out, np.array([[[0.0, np.nan, 1.0]]], dtype=np.float32))
    assert "NaN" in fuzzing.classify(["render", "-o", str(out)], 0, "").failure
    np.save(out, np.array([[[0.0, -1.0, 1.0]]], dtype=np.float32))
    assert "negative" in fuzzing.classify(["render", "-o", str(out)], 0, "").failure
    assert fuzzing.classify(["check"], None, "", "hang: no answer in 5 s").failure.startswith("hang")


def test_a_hang_and_a_crash_are_caught_and_the_worker_comes_back(worker: fuzzing.Worker, tmp_path: Path) -> None:
    import os

    pipe = tmp_path / "pipe.usda"
    os.mkfifo(pipe)
    # The root layer a named pipe: refused before it is read (no hang)...
    outcome = worker.run(["check", str(pipe)], timeout=30)
    assert outcome.status == 2 and not outcome.failure, outcome
    # ...and the worker's own watchdog on something that really blocks: reading the pipe.
    hung = worker.run(["--worker-test-read", str(pipe)], timeout=2)
    assert hung.failure.startswith("hang"), hung
    assert worker.run(["check", "--help"], timeout=30).status == 0  # a fresh worker answers
