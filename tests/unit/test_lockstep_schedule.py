"""The lockstep's scheduling rule (issue 20, "a DDS run that uses its processes";
transport/lockstep.py ``Schedule``): which peers a process waits for at which tick, as
done and as taken, with exact ticks, on the README plan's wiring and on a small plan made
to have a feedback edge, a depth-1 reader and a short lead. Pure: no DDS."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest

from openral_cfg.commands.flags import LaunchFlags
from openral_cfg.compose import compile_robot
from openral_cfg.transport.lockstep import READY, Edge, Schedule
from openral_cfg.transport.node import processes, schedule

ROOT = Path(__file__).resolve().parents[2]
ROBOTS, SCENES = ROOT / "robots", ROOT / "scenes"
SIM, OCT, VOX, DET, WS, TASK, KER = ("mujoco_sim", "octomap_server", "voxel_bridge",
                                     "object_detector", "world_state", "task_controller",
                                     "safety_kernel")
PERCEPTION = (OCT, VOX, DET, WS)


@pytest.fixture(scope="module")
def readme() -> Schedule:
    options = LaunchFlags.of(enable_octomap=True, enable_octomap_kernel_check=False,
                             enable_object_detector=True).options()
    compiled = compile_robot("panda_mobile", ROBOTS, options, scenes_dir=SCENES)
    assert compiled.plan is not None
    return schedule(compiled.plan, processes(compiled.plan))


def test_the_readme_plans_wiring(readme: Schedule) -> None:
    assert readme.order == [SIM, OCT, VOX, DET, WS, TASK, KER]
    assert readme.lead == 10  # the longest period: 5 Hz under 50 Hz
    assert readme.enders == (TASK,)
    tf = {e.reader: e for e in readme.edges if e.topic == "/tf"}
    # the simulator and its sensor bridge both publish /tf: two a tick; the reader keeps 10
    assert set(tf) == {OCT, VOX, WS, KER}
    assert all((e.writer, e.per_tick, e.depth) == (SIM, 2, 10) for e in tf.values())
    assert all(e.depth is None for e in readme.edges if e.topic == "/tf_static")
    # Whom each listens to: its producers and its readers, never the whole plan.
    assert readme.peers_of(SIM) == [OCT, VOX, DET, WS, TASK, KER]
    assert readme.peers_of(OCT) == [VOX]
    assert readme.peers_of(VOX) == [OCT, WS]
    assert readme.peers_of(DET) == [WS]
    assert readme.peers_of(WS) == [VOX, DET]
    assert readme.peers_of(TASK) == [KER]
    assert readme.peers_of(KER) == [TASK]


def test_the_simulator_waits_for_its_commands_and_runs_ahead_of_perception(
        readme: Schedule) -> None:
    assert readme.needs(SIM, 0) == {n: READY for n in readme.order[1:]}
    assert readme.holds(SIM, 0) == {}
    # Tick 1: the kernel's command of tick 0 and the task (it may end the run) only.
    assert readme.needs(SIM, 1) == {KER: 0, TASK: 0}
    assert readme.holds(SIM, 1) == {}
    # Tick 7: /tf (2 a tick, depth 10) and the cameras (depth 5) allow 5 ticks untaken.
    assert readme.needs(SIM, 7) == {KER: 6, TASK: 6}
    assert readme.holds(SIM, 7) == {OCT: 2, VOX: 2, DET: 2, WS: 2, KER: 2}
    # Tick 20: and nobody more than 10 ticks behind (the lead); joint states (1 a tick,
    # depth 10) hold the task to 10.
    assert readme.needs(SIM, 20) == {KER: 19, TASK: 19, OCT: 10, VOX: 10, DET: 10, WS: 10}
    assert readme.holds(SIM, 20) == {OCT: 15, VOX: 15, DET: 15, WS: 15, KER: 15, TASK: 10}
    # Not one of the perception processes is needed as done before tick 10: the
    # simulator steps ticks 1..9 while they work on tick 0 (as taken: 5 ticks behind).
    for tick in range(1, 10):
        assert not set(readme.needs(SIM, tick)) & set(PERCEPTION), tick
    assert readme.needs(SIM, 10) == {KER: 9, TASK: 9, OCT: 0, VOX: 0, DET: 0, WS: 0}


def test_a_process_waits_only_for_the_producers_of_what_it_reads(readme: Schedule) -> None:
    # octomap and the detector read only the simulator's topics: /clock is all they need
    assert readme.needs(OCT, 20) == {} and readme.needs(DET, 20) == {}
    assert readme.needs(VOX, 20) == {OCT: 20}
    assert readme.needs(VOX, 0) == {OCT: 0}
    assert readme.needs(WS, 20) == {VOX: 20, DET: 20}
    assert readme.needs(KER, 21) == {TASK: 21}  # not the perception before it
    assert readme.needs(TASK, 21) == {}
    # the task writes the kernel's input, depth 10: at most 10 of its ticks untaken
    assert readme.holds(TASK, 9) == {} and readme.holds(TASK, 21) == {KER: 11}
    # inputs: what a process must see before it may say it took its input of a tick
    assert readme.inputs(VOX, 15) == {OCT: 10}
    assert readme.inputs(WS, 15) == {VOX: 10, DET: 10}
    assert readme.inputs(SIM, 5) == {KER: 4, TASK: 4}


def _small(depth_fb: int | None = 10, lead: int | None = None) -> Schedule:
    """sim (50 Hz) -> a (50 Hz) -> b (5 Hz) -> a: b feeds a back, a writes b a topic it
    keeps one sample of."""
    rates = {"sim": (Fraction(50),), "a": (Fraction(50),), "b": (Fraction(5),)}
    edges = [Edge("/x", "sim", "a", 1, 10), Edge("/y", "a", "b", 1, 1),
             Edge("/fb", "b", "a", 1, depth_fb)]
    return Schedule(["sim", "a", "b"], rates, Fraction(50), edges, lead=lead)


def test_a_feedback_edge_and_a_depth_one_reader() -> None:
    s = _small()
    # a reads b, which comes after it: b's tick 11 is not in a's tick 12; b's 10 is
    assert s.needs("a", 12) == {"b": 10}
    assert s.needs("a", 10) == {"b": 0}  # b stepped 0, then nothing up to 9
    # b reads a (before it): a's tick 20 first. b writes a's input after a in the
    # tick: a must have stepped 20 before b may publish at 20.
    assert s.needs("b", 20) == {"a": 20}
    # a writes /y, which b keeps one of: b must have taken a's tick 11 before a writes 12
    assert s.holds("a", 12) == {"b": 11}
    assert s.holds("a", 0) == {}
    # /fb at depth 10 never binds at 5 Hz; at depth 1 a must have taken b's tick 10
    # (as a reader before b: through tick 11) before b writes at 20
    assert s.holds("b", 20) == {}
    assert _small(depth_fb=1).holds("b", 20) == {"a": 11}
    # b steps on 0, 10, 20: the next tick after 10 is 20, and 10 covers 10..19
    assert s.next_due("b", 10) == 20 and s.last_due("b", 19) == 10
    assert s.next_due("a", 10) == 11


def test_progress_between_steps_is_said_within_the_lead_and_every_history_bound(
        readme: Schedule) -> None:
    # README: /tf is 2 samples a tick into a history of 10, so 5 ticks; the lead is 10.
    assert {n: readme.progress_stride(n) for n in PERCEPTION} == {n: 4 for n in PERCEPTION}
    assert readme.progress_stride(TASK) == 5  # it reads no /tf: half the lead
    # a keeps one of /y (written every tick): it must say every tick, as before
    assert _small(lead=10).progress_stride("b") == 1
    assert _small(lead=3).progress_stride("a") == 1  # half of a lead of 3
    assert _small(lead=10).progress_stride("a") == 5


def test_the_lead_bounds_the_simulator_over_everyone() -> None:
    s = _small(lead=3)
    assert s.needs("sim", 2) == {}  # it reads nothing of a or b
    assert s.needs("sim", 3) == {"a": 0, "b": 0}
    assert s.needs("sim", 10) == {"a": 7, "b": 7}
    assert _small().lead == 10


def test_a_reader_that_keeps_fewer_than_a_tick_is_refused() -> None:
    rates = {"sim": (Fraction(50),), "a": (Fraction(50),)}
    with pytest.raises(ValueError, match="keeps 1"):
        Schedule(["sim", "a"], rates, Fraction(50), [Edge("/tf", "sim", "a", 2, 1)])


def _executor_rule(rates: tuple[Fraction, ...], base_hz: Fraction, tick: int) -> bool:
    """The executor's own rule (runtime/executor.py ``Executor.due``), in Fractions."""
    return tick == 0 or any(tick * r // base_hz != (tick - 1) * r // base_hz for r in rates)


@pytest.mark.parametrize("rates", [
    (Fraction(5),), (Fraction(50),), (Fraction(15, 2),), (Fraction(30),),
    (Fraction(5), Fraction(30)), (Fraction(7),), (Fraction(1, 3),)])
def test_the_due_rule_in_integers_is_the_executors(rates: tuple[Fraction, ...]) -> None:
    from openral_cfg.transport.lockstep import due

    base = Fraction(50)
    s = Schedule(["sim", "p"], {"sim": (base,), "p": rates}, base, [])
    want = [k for k in range(601) if _executor_rule(rates, base, k)]
    assert [k for k in range(601) if s.due("p", k)] == want
    assert [k for k in range(601) if due(rates, base, k)] == want
    # last_due: the latest stepped tick <= k (a walk back over the executor's rule)
    for k in range(0, 601, 7):
        assert s.last_due("p", k) == max(t for t in want if t <= k)


def test_a_remembered_answer_is_not_changed_by_its_caller(readme: Schedule) -> None:
    first = readme.needs(SIM, 20)
    first[KER] = -5  # a caller adding to its copy (needs() itself adds to inputs())
    first.clear()
    assert readme.needs(SIM, 20) == {KER: 19, TASK: 19, OCT: 10, VOX: 10, DET: 10, WS: 10}
    held = readme.holds(SIM, 20)
    held.pop(OCT)
    assert readme.holds(SIM, 20)[OCT] == 15
    # and needs() on a tick whose inputs() were asked first is still the whole answer
    assert readme.inputs(SIM, 33) == {KER: 32, TASK: 32}
    assert readme.needs(SIM, 33) == {KER: 32, TASK: 32, OCT: 23, VOX: 23, DET: 23, WS: 23}
