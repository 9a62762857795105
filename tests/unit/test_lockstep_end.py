"""The lockstep's early end (issue 20, --grab over DDS): a final acknowledgement is the
acknowledgement of its tick, mirrored below -1 s, so it cannot be told from nothing or
from "ready", and it round-trips exactly for every tick; the in-process stop rule of a
grab (done: at once; aborted: ABORT_LINGER_S later) is the one TaskController states."""

from __future__ import annotations

from fractions import Fraction
from types import SimpleNamespace

import pytest

from openral_cfg.components.task_controller import ABORT_LINGER_S, TaskController
from openral_cfg.transport.lockstep import READY, ack_of, final_time, tick_of, tick_time

BASES = [Fraction(50), Fraction(30), Fraction(1000, 3)]


@pytest.mark.parametrize("base_hz", BASES)
def test_a_final_acknowledgement_round_trips_and_is_told_apart(base_hz: Fraction) -> None:
    for tick in [0, 1, 2, 49, 50, 51, 704, 3000, 10 ** 6]:
        sec, ns = final_time(tick, base_hz)
        assert sec <= -2 and 0 <= ns < 1_000_000_000
        assert ack_of(sec, ns, base_hz) == (tick, True)
        plain = tick_time(tick, base_hz)
        assert ack_of(*plain, base_hz) == (tick, False)
        assert tick_of(*plain, base_hz) == tick
    assert ack_of(*tick_time(READY, base_hz), base_hz) == (READY, False)
    with pytest.raises(ValueError):
        final_time(READY, base_hz)


def _controller(phase: str, records: list[float]) -> TaskController:
    """A TaskController shell around a stand-in task (run_may_end reads only these)."""
    c = TaskController.__new__(TaskController)
    c.task = SimpleNamespace(phase=phase,  # type: ignore[assignment]
                             records=[SimpleNamespace(start=t) for t in records])
    return c


def test_the_run_may_end_at_done_at_once_and_after_an_abort_a_linger_later() -> None:
    assert _controller("done", [0.0, 14.08]).run_may_end(14.08)
    assert not _controller("hold", [0.0, 12.58]).run_may_end(20.0)
    aborted = _controller("aborted", [0.0, 2.02, 8.52])
    assert not aborted.run_may_end(8.52)
    assert not aborted.run_may_end(8.52 + ABORT_LINGER_S - 0.02)
    assert aborted.run_may_end(float(Fraction(952, 100)))  # the 50 Hz tick 1 s later
    scripted = TaskController.__new__(TaskController)
    scripted.task = None
    assert not scripted.run_may_end(100.0)
