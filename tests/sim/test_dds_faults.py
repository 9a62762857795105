"""Faults of a DDS run that are not a process dying (issue 18, parts 2 and 3):

- a writer outside the plan on the kernel's command topic, hit and run (a writer made,
  matched, written once, deleted, again and again), persistent, or already there when the
  run starts: every one of its samples is dropped, the simulator holds the kernel's last
  target (or applies nothing at all), the report names each writer, exit 3 and OR547;
- a process stopped (SIGSTOP) for longer than the acknowledgement timeout, then resumed:
  the kernel, the simulator, a perception process: exit 3, OR544 naming it.

Loopback, a leased domain id, every wait bounded, every process started here ended by its
pid (the run's own by its ProcessGroup). Each test is one run of 1-2 s of sim time
(10-20 s wall each on a loaded 2-core machine).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import main_plan, pid_gone

from openral_cfg import topics as T
from openral_cfg.runner.dds_run import DdsRunSettings, run_dds
from openral_cfg.transport.dds import lease_domain_id, loopback_config
from openral_cfg.transport.node import processes, schedule

pytestmark = pytest.mark.scenario

ROOT = Path(__file__).resolve().parents[2]
ROBOTS, SCENES = ROOT / "robots", ROOT / "scenes"
PEER = ROOT / "tests" / "fixtures" / "dds" / "peer.py"
YAW = "mobilebase0_joint_mobile_yaw"  # the attacker's target: 3.0 rad (peer.py ATTACK)


def _run_with_attacker(role: str, tmp_path: Path, duration: float, start: float,
                       period: float):
    """One DDS run with ``peer.py ROLE`` writing on the kernel's command topic from sim
    time ``start``; returns (outcome, the simulator's result file, what the attacker
    printed after "ready")."""
    plan = main_plan()
    lease = lease_domain_id()
    attacker = subprocess.Popen(
        [sys.executable, str(PEER), role, str(lease.domain_id), "240", str(period), str(start)],
        env={**os.environ, "CYCLONEDDS_URI": loopback_config()}, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, start_new_session=True)
    try:
        assert attacker.stdout is not None
        assert attacker.stdout.readline().strip() == b"ready"
        outcome = run_dds(plan, DdsRunSettings(
            robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=duration, recall="mug",
            domain_id=lease.domain_id, wall_budget_s=300, log_dir=tmp_path))
    finally:
        attacker.terminate()  # by its pid; it prints nothing more once stopped
        try:
            attacker.wait(timeout=20)
        except subprocess.TimeoutExpired:
            attacker.kill()
            attacker.wait(timeout=10)
        lease.release()
    sim = json.loads((tmp_path / "mujoco_sim.result.json").read_text())
    printed = attacker.stdout.read().decode()
    return outcome, sim, printed


def test_a_hit_and_run_writer_on_the_command_topic_never_moves_a_joint(tmp_path: Path) -> None:
    t0 = time.monotonic()
    outcome, sim, _ = _run_with_attacker("hit", tmp_path, duration=1.5, start=0.3, period=0.05)
    report = outcome.report
    assert report is not None and report.dds is not None
    foreign = [fw for fw in report.dds.foreign_writers if fw.topic == T.KERNEL_COMMAND]
    # Hit and run, again and again: a new writer (GUID) each time, each one caught.
    assert len(foreign) >= 2, (report.dds.foreign_writers, time.monotonic() - t0)
    assert all(fw.seen_by == ("mujoco_sim",) and fw.samples_dropped == 1 for fw in foreign)
    assert len({fw.guid for fw in foreign}) == len(foreign)
    assert all(not fw.guid.startswith("handle:") for fw in foreign)  # named by its GUID
    assert outcome.exit_code == 3
    assert [d.code for d in outcome.diagnostics or []] == ["OR547"]  # one per topic
    assert report.fault is not None and report.fault.phase == "foreign_writer"
    assert report.completed is False
    # The simulator never applied one: the base yaw stays where the kernel left it, far
    # from the attacker's 3.0 rad (the README scenario turns the base by well under 1 rad
    # in 1.5 s), and it kept the kernel's commands from before the first hit only.
    yaw = sim["final_joint_positions"][YAW]
    assert abs(yaw) < 1.0 and abs(yaw - 3.0) > 2.0
    first = min(fw.first_seen_sim_time for fw in foreign)
    assert 0.3 <= first <= 1.5
    last_cmd = sim["last_received_t"][T.KERNEL_COMMAND]
    assert last_cmd <= first + 1e-9  # held from the first foreign sample on
    assert "held" in report.dds.kernel_reaction
    assert all(pid_gone(p.pid) for p in report.dds.processes)


def test_a_persistent_second_writer_is_named_in_the_report(tmp_path: Path) -> None:
    outcome, sim, printed = _run_with_attacker("persist", tmp_path, duration=1.5, start=0.3,
                                      period=0.05)
    report = outcome.report
    assert report is not None and report.dds is not None
    assert outcome.exit_code == 3
    codes = [d.code for d in outcome.diagnostics or []]
    assert codes == ["OR547"]
    assert T.KERNEL_COMMAND in (outcome.diagnostics or [])[0].message
    (fw,) = report.dds.foreign_writers
    assert fw.topic == T.KERNEL_COMMAND and fw.seen_by == ("mujoco_sim",)
    assert fw.samples_dropped >= 3
    assert 0.3 <= fw.first_seen_sim_time <= 1.5
    assert fw.guid == json.loads(printed.splitlines()[0])["guid"]  # the attacker's writer
    assert abs(sim["final_joint_positions"][YAW] - 3.0) > 2.0
    # The run itself carried on (the simulator completed its ticks, holding): a fault
    # reported, not a run stopped in the middle.
    ends = {p.name: p.end for p in report.dds.processes}
    assert ends["mujoco_sim"] == "completed"


def test_a_writer_already_there_when_the_run_starts_holds_the_topic_from_tick_0(
        tmp_path: Path) -> None:
    """Two writers matched at the start: which is the kernel's cannot be told, so the
    simulator applies no command at all (the pin is sealed with the topic held), exit 3."""
    outcome, sim, _ = _run_with_attacker("persist", tmp_path, duration=1.0, start=0.0,
                                      period=0.05)
    report = outcome.report
    assert report is not None and report.dds is not None
    assert outcome.exit_code == 3
    assert [d.code for d in outcome.diagnostics or []] == ["OR547"]
    (fw,) = report.dds.foreign_writers
    assert fw.topic == T.KERNEL_COMMAND and fw.first_seen_sim_time == 0.0
    assert fw.samples_dropped >= 1
    assert T.KERNEL_COMMAND not in sim["last_received_t"]  # nothing ever applied
    assert "never received a command" in report.dds.kernel_reaction
    assert abs(sim["final_joint_positions"][YAW]) < 1e-6


STALLS = ["safety_kernel", "mujoco_sim", "object_detector"]


@pytest.mark.parametrize("victim", STALLS)
def test_a_stalled_process_is_a_fault(victim: str, tmp_path: Path) -> None:
    """SIGSTOP for 5 s at sim time 0.5 s, then SIGCONT (by pid, from the run's own
    ProcessGroup): the lockstep drops it after its 3 s acknowledgement timeout (or, for
    the simulator, every other process sees the clock stand still that long); the run
    ends with exit 3, OR544 naming it, even though it came back and ran to the end."""
    plan = main_plan()
    settings = DdsRunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=2.0,
                              recall="mug", stall_at=(victim, 0.5, 5.0), wall_budget_s=300,
                              log_dir=tmp_path)
    outcome = run_dds(plan, settings)
    report = outcome.report
    assert report is not None and report.dds is not None
    assert [d.code for d in outcome.diagnostics or []] == ["OR544"], report.dds
    assert outcome.exit_code == 3
    assert report.dds.died is None and report.dds.stalled == victim
    assert report.fault is not None and report.fault.component == victim
    assert f"process {victim} stalled at" in report.fault.message
    assert 0.4 <= report.fault.sim_time <= 2.0  # the tick it stood at, or after
    assert report.completed is False
    reaction = report.dds.kernel_reaction
    if victim == "safety_kernel":
        assert "the kernel stalled" in reaction
    elif victim == "mujoco_sim":
        assert "the simulator stalled" in reaction
        assert "the clock stood still" in report.fault.message
    else:
        assert f"{victim} stalled" in reaction
        # Whoever waits for it drops it first (the run-ahead makes that a race): the
        # simulator (within its lead) or a reader of its detections, as the schedule says.
        sched = schedule(plan, processes(plan))
        waiting = [q for q in sched.order if victim in sched.peers_of(q)]
        assert waiting == ["mujoco_sim", "world_state"]
        assert any(f"dropped from the lockstep by {q})" in report.fault.message
                   for q in waiting), report.fault.message
    assert all(pid_gone(p.pid) for p in report.dds.processes), "a process outlived the run"
