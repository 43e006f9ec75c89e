"""engine/progress.py: log lines when the output is no terminal, a rich bar on one, nothing quiet."""

from __future__ import annotations

import logging

import pytest

from engine import progress


@pytest.fixture(autouse=True)
def _restore():
    yield
    progress.configure(terminal=False)


def test_log_lines_say_count_share_and_time_left(monkeypatch, caplog) -> None:
    monkeypatch.setattr(progress, "SHOW_AFTER", 0.0)
    progress.configure(terminal=False)
    with caplog.at_level(logging.INFO, logger="speculum"), progress.task("frames", total=4, unit="frames") as task:
        task.advance(note="f.0001.png")
        task.advance()
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0].startswith("frames 1/4 (25%) frames, ") and "s left - f.0001.png" in lines[0]
    assert len(lines) == 2 and lines[1].startswith("frames 2/4 (50%) frames") and lines[1].endswith("- done")


def test_quick_work_and_quiet_show_nothing(monkeypatch, caplog) -> None:
    progress.configure(terminal=False)
    with caplog.at_level(logging.INFO, logger="speculum"), progress.task("quick", total=3) as task:
        task.advance(3)  # within SHOW_AFTER
    monkeypatch.setattr(progress, "SHOW_AFTER", 0.0)
    progress.configure(quiet=True)
    with caplog.at_level(logging.INFO, logger="speculum"), progress.task("hushed", total=3) as task:
        task.advance(3)
    assert not caplog.records


def test_a_terminal_gets_a_bar(monkeypatch, capfd) -> None:
    monkeypatch.setattr(progress, "SHOW_AFTER", 0.0)
    progress.configure(terminal=True)
    with progress.task("frames", total=2, unit="frames") as task:
        task.advance()
        task.advance()
    err = capfd.readouterr().err
    assert "frames" in err and "2/2" in err
