"""Which process stalled, from the DDS processes' own result files (issue 18, part 3):
`runner/dds_run.stalled_process`."""

from __future__ import annotations

from fractions import Fraction

from openral_cfg.runner.dds_run import stalled_process

PROCS = [(n, None) for n in ("mujoco_sim", "octomap_server", "task_controller",
                             "safety_kernel")]
HZ = Fraction(50)


def _results(**per: dict) -> dict[str, dict]:
    return {n: dict(per.get(n, {}), end="completed") for n, _ in PROCS}


def test_the_earliest_dropped_peer_is_the_culprit() -> None:
    results = _results(mujoco_sim={"dead_peers": {"safety_kernel": 30}},
                       safety_kernel={"dead_peers": {}})
    assert stalled_process(PROCS, results, HZ) == (
        "safety_kernel", 0.6, "dropped from the lockstep by mujoco_sim")
    # the one stopped first, by tick, then by plan order
    results = _results(mujoco_sim={"dead_peers": {"safety_kernel": 31}},
                       safety_kernel={"dead_peers": {"task_controller": 25}})
    assert stalled_process(PROCS, results, HZ)[0] == "task_controller"


def test_a_peer_dropped_while_it_waited_for_the_clock_is_not_the_culprit() -> None:
    """The simulator stopped while sending tick 25's /clock: the kernel got it, the task
    controller did not (it saw the clock stand still after tick 24), so the kernel dropped
    the task controller at 25. The simulator stalled, not the task controller."""
    results = _results(safety_kernel={"dead_peers": {"task_controller": 25},
                                      "clock_stall": [25, 5.0]},
                       task_controller={"clock_stall": [24, 5.1]})
    name, t, how = stalled_process(PROCS, results, HZ)  # type: ignore[misc]
    assert (name, t) == ("mujoco_sim", 0.48)
    assert how == "the clock stood still 5.1 s, seen by task_controller"
    # A peer that had the tick it was dropped at is still the culprit, clock stall or not.
    results["task_controller"]["clock_stall"] = [25, 5.1]
    assert stalled_process(PROCS, results, HZ)[0] == "task_controller"  # type: ignore[index]
