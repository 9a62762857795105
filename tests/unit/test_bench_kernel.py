"""The kernel benchmark times real, forwarded ticks (a rejected tick would time nothing)."""

from __future__ import annotations

from pathlib import Path

from openral_cfg.bench.kernel import run_bench

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


def test_kernel_bench_ticks_are_all_forwarded() -> None:
    out = run_bench(ROBOTS, "panda_mobile", 20)
    assert out["clear"] is True and out["accepted"] == 20
    # Nine arm capsules, the hand's and one per finger.
    assert out["grid_cells"] == 262_144 and out["capsules"] == 12
