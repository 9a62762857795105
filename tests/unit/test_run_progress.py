"""The progress line of `openral run` on a terminal (issue 17, part 7): a grab shows the
sim time and what the task is doing, said before a plan is made; other runs keep a bar."""

from __future__ import annotations

import io
from types import SimpleNamespace

import pytest

from openral_cfg.commands.run import _Progress
from openral_cfg.runner.inprocess import task_status
from openral_cfg.task.grab import PhaseRecord


def _lines(buf: io.StringIO) -> list[str]:
    return [part.strip() for part in buf.getvalue().split("\r") if part.strip()]


def test_a_grab_shows_what_the_task_does_not_a_bar(monkeypatch: pytest.MonkeyPatch) -> None:
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    p = _Progress(60.0, grab=True)
    p(0.04)
    p(0.06)  # the same tenth of a second: not written again
    p.status("planning the grasp: track 3 at (1.630, 0.300, 0.940)")
    p(0.8)
    assert _lines(err) == ["0.0 s sim",
                           "0.1 s sim  planning the grasp: track 3 at (1.630, 0.300, 0.940)",
                           "0.8 s sim  planning the grasp: track 3 at (1.630, 0.300, 0.940)"]
    p.status("x" * 200)
    last = err.getvalue().split("\r")[-1]
    assert len(last) == _Progress.WIDTH and last.endswith("…")
    assert "#" not in err.getvalue()


def test_a_run_without_a_grab_keeps_its_bar(monkeypatch: pytest.MonkeyPatch) -> None:
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    p = _Progress(4.0)
    p(2.0)
    assert _lines(err) == ["[" + "#" * 15 + " " * 15 + "]  2.00/4.00 s sim"]


def test_the_task_status_names_the_phase_and_its_detail() -> None:
    task = SimpleNamespace(records=[PhaseRecord("recall", 0.0)])
    assert task_status(task) == "looking for the object"
    task.records.append(PhaseRecord("search", 2.0, detail="the arm clear of the detection "
                                    "camera's view"))
    assert task_status(task) == "searching: the arm clear of the detection camera's view"
    task.records.append(PhaseRecord("plan", 3.2, detail="refine the grasp from the standoff"))
    assert task_status(task) == "planning the grasp: refine the grasp from the standoff"
