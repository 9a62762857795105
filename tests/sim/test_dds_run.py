"""`openral run --transport dds` and `openral node`: the README's main scenario over DDS
(one process per component, loopback, own domain), an outside subscriber with its own
types, and every kind of process killed mid-run (fail closed, exit 3, nothing left).

Every wait is bounded (run_dds's wall budget, the listener's timeout); every process is
started by a ProcessGroup or here, and ended by its pid. Kill tests run 2 s of sim time,
one per process kind, plus the voxel bridge with the voxel check on (clear start).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import main_plan, pid_gone

from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.runner.dds_run import DdsRunSettings, run_dds
from openral_cfg.runner.inprocess import RunSettings, run_plan
from openral_cfg.transport.dds import lease_domain_id, loopback_config
from openral_cfg.transport.node import processes

ROOT = Path(__file__).resolve().parents[2]
ROBOTS, SCENES = ROOT / "robots", ROOT / "scenes"
LISTENER = ROOT / "tests" / "fixtures" / "dds" / "outside_listener.py"


def test_main_scenario_over_dds_matches_in_process_and_an_outside_subscriber_listens(
        tmp_path: Path) -> None:
    plan = main_plan()
    inproc = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=4.0,
                                        recall="mug"))
    assert inproc.exit_code == 0 and inproc.report is not None
    lease = lease_domain_id()
    config = loopback_config()
    out = tmp_path / "listener.json"
    env = {**os.environ, "CYCLONEDDS_URI": config}
    listener = subprocess.Popen([sys.executable, str(LISTENER), str(lease.domain_id), "90",
                                 str(out)], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, start_new_session=True)
    try:
        assert listener.stdout is not None
        assert listener.stdout.readline().strip() == b"ready"
        # The CLI, as a user runs it; the user's CYCLONEDDS_URI is what every node uses.
        cli = subprocess.run(
            [sys.executable, "-m", "openral_cfg.cli", "run", "--robot", "panda_mobile",
             "--robots-dir", str(ROBOTS), "--scenes-dir", str(SCENES), "--enable-octomap",
             "--no-enable-octomap-kernel-check", "--enable-object-detector", "--recall", "mug",
             "--transport", "dds", "--domain-id", str(lease.domain_id), "--format", "json"],
            env=env, capture_output=True, timeout=400, check=False)
        assert cli.returncode == 0, cli.stderr.decode()[-3000:]
        listener.wait(timeout=100)
    finally:
        if listener.poll() is None:
            listener.kill()
            listener.wait(timeout=10)
        lease.release()
    report = json.loads(cli.stdout)
    # The mug is found within 3 cm, and both runs found the same objects at (nearly) the
    # same places: the DDS run is the same schedule, lockstep, across processes.
    truth = {g["label"]: g for g in report["ground_truth"]}
    assert report["recall"]["found"] is True
    assert truth["mug"]["lift_error_m"] < 0.03
    dds_objects = {o["label"]: o["xyz"] for o in report["detected_objects"]}
    in_objects = {o.label: o.xyz for o in inproc.report.detected_objects}
    assert set(dds_objects) == set(in_objects)
    for label, xyz in in_objects.items():
        assert max(abs(a - b) for a, b in zip(xyz, dds_objects[label], strict=True)) < 0.02
    assert report["kernel"]["accepted_commands"] == inproc.report.kernel.accepted_commands
    assert report["completed"] is True and report["fault"] is None
    dds = report["dds"]
    assert [p["name"] for p in dds["processes"]] == [n for n, _ in processes(plan)]
    assert all(p["end"] == "completed" for p in dds["processes"])
    assert all(pid_gone(p["pid"]) for p in dds["processes"]), "a process outlived the run"
    # The outside subscriber, with its own types, got the joint states; rosbags decodes
    # the bytes it received to the same values.
    got = json.loads(out.read_text())
    assert got["count"] >= 10
    assert "panda_joint1" in got["names"] and got["rosbags_names"] == got["names"]
    assert got["rosbags_positions"] == got["idl_positions"]
    assert got["rosbags_stamps"] == got["idl_stamps"]
    stamps = [sec + ns * 1e-9 for sec, ns in got["idl_stamps"]]
    assert stamps == sorted(stamps) and stamps[-1] > stamps[0]  # sim time, advancing


# Every process kind of the README plan, each killed in turn (about 15 s each).
KILLS = ["mujoco_sim", "safety_kernel", "task_controller", "octomap_server", "voxel_bridge",
         "object_detector", "world_state"]


@pytest.mark.scenario
@pytest.mark.parametrize("victim", KILLS)
def test_killing_a_process_fails_closed(victim: str) -> None:
    plan = main_plan()
    kill_t = 0.5
    settings = DdsRunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=2.0,
                              recall="mug", kill_at=(victim, kill_t), wall_budget_s=300)
    outcome = run_dds(plan, settings)
    assert outcome.exit_code == 3
    report = outcome.report
    assert report is not None and report.dds is not None
    assert report.dds.died == victim
    assert report.fault is not None and report.fault.component == victim
    assert [d.code for d in outcome.diagnostics or []] == ["OR544"]
    assert "killed by SIGKILL" in report.fault.message
    assert all(pid_gone(p.pid) for p in report.dds.processes), "a process outlived the run"
    ends = {p.name: p.end for p in report.dds.processes}
    assert ends[victim] == "no result"
    reaction = report.dds.kernel_reaction
    period = 1 / 50
    if victim == "mujoco_sim":
        # No clock: nothing steps, every other process ends by itself (clock lost).
        assert "the simulator is gone" in reaction
        assert all(e == "clock_lost" for n, e in ends.items() if n != victim)
    else:
        sim = next(p for p in report.dds.processes if p.name == "mujoco_sim")
        assert sim.end == "completed" and victim in sim.dead_peers
        assert abs(sim.sim_time - 2.0) < 1e-9
    if victim == "safety_kernel":
        assert "the kernel is gone" in reaction
        # The simulator's last command came from the kernel before it died.
        assert "holding its last target" in reaction
        last = float(reaction.split("last command at t=")[1].split(" s")[0])
        assert last <= kill_t + 2 * period
    if victim == "task_controller":
        # The kernel forwards nothing new once commands stop: it holds.
        last = float(reaction.split("the last at t=")[1].split(" s")[0])
        assert last <= kill_t + 2 * period
        assert report.kernel.accepted_commands <= round((kill_t + 2 * period) * 50) + 1


@pytest.mark.scenario
def test_a_run_over_its_wall_budget_is_stopped_and_reported() -> None:
    """The wall budget ends a run that takes too long: every process stopped by pid,
    exit 3, OR545 (here the budget is shorter than start-up itself)."""
    plan = main_plan()
    settings = DdsRunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=2.0,
                              wall_budget_s=1.0)
    outcome = run_dds(plan, settings)
    assert outcome.exit_code == 3
    assert [d.code for d in outcome.diagnostics or []] == ["OR545"]
    report = outcome.report
    assert report is not None and report.dds is not None
    assert report.fault is not None and report.fault.phase == "timeout"
    assert all(pid_gone(p.pid) for p in report.dds.processes), "a process outlived the run"


def _node_pids(domain_id: int) -> list[int]:
    """Pids of `openral node` processes on this test's domain (read from /proc, only to
    check that none is left; nothing here signals them)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"node" in argv and b"--domain-id" in argv and \
                argv[argv.index(b"--domain-id") + 1] == str(domain_id).encode():
            found.append(int(entry.name))
    return found


def test_ctrl_c_stops_every_process(tmp_path: Path) -> None:
    import signal
    import time

    lease = lease_domain_id()
    cli = None
    try:
        cli = subprocess.Popen(
            [sys.executable, "-m", "openral_cfg.cli", "run", "--robot", "panda_mobile",
             "--robots-dir", str(ROBOTS), "--scenes-dir", str(SCENES), "--duration", "30",
             "--enable-octomap", "--no-enable-octomap-kernel-check", "--enable-object-detector",
             "--transport", "dds", "--domain-id", str(lease.domain_id)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        deadline = time.monotonic() + 60
        while len(_node_pids(lease.domain_id)) < 7 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(_node_pids(lease.domain_id)) == 7, "the run's processes never started"
        time.sleep(1.0)
        os.kill(cli.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends the run
        _, err = cli.communicate(timeout=60)
        assert cli.returncode == 130, err.decode()[-2000:]
        assert b"every process of the run was stopped" in err
        assert _node_pids(lease.domain_id) == []
    finally:
        if cli is not None and cli.poll() is None:
            cli.kill()
            cli.wait(timeout=10)
        lease.release()


@pytest.mark.scenario
def test_processes_end_by_themselves_when_the_run_itself_is_killed() -> None:
    """The run's own process dies (SIGKILL: no cleanup at all). Its children are in their
    own sessions, so nothing signals them: each notices it was orphaned and ends."""
    import signal
    import time

    lease = lease_domain_id()
    cli = None
    try:
        cli = subprocess.Popen(
            [sys.executable, "-m", "openral_cfg.cli", "run", "--robot", "panda_mobile",
             "--robots-dir", str(ROBOTS), "--scenes-dir", str(SCENES), "--duration", "600",
             "--transport", "dds", "--domain-id", str(lease.domain_id)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        plan_processes = len(processes(main_plan(LaunchOptions())))
        deadline = time.monotonic() + 60
        while len(_node_pids(lease.domain_id)) < plan_processes and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(_node_pids(lease.domain_id)) == plan_processes
        time.sleep(8.0)  # well into the run (start-up is a few seconds)
        os.kill(cli.pid, signal.SIGKILL)
        cli.wait(timeout=10)
        deadline = time.monotonic() + 30
        while _node_pids(lease.domain_id) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert _node_pids(lease.domain_id) == [], "orphaned processes kept running"
    finally:
        if cli is not None and cli.poll() is None:
            cli.kill()
            cli.wait(timeout=10)
        for pid in _node_pids(lease.domain_id):  # only if the assertion failed: by pid
            os.kill(pid, signal.SIGKILL)
        lease.release()


def test_the_launch_files_commands_run_the_plan_on_ros_domain_id(tmp_path: Path) -> None:
    """What `ros2 launch` would execute: every ExecuteProcess command of the rendered
    launch file (openral node KIND --plan PLAN --plan-hash HASH, no duration, the domain
    from ROS_DOMAIN_ID) starts, the nodes pace each other on /clock, and all stop by pid."""
    import ast

    from openral_cfg.compiler.plan import plan_to_json
    from openral_cfg.render import render
    from openral_cfg.topics import CLOCK, CLOCK_MSG
    from openral_cfg.transport.dds import DdsTransport, wait_until
    from openral_cfg.transport.lockstep import _CLOCK_READER_QOS
    from openral_cfg.transport.processes import ProcessGroup

    plan = main_plan()
    plan_path = tmp_path / "plan.json"
    plan_path.write_text(plan_to_json(plan), encoding="utf-8")
    tree = ast.parse(render(plan, "launch"))
    values = {"plan": str(plan_path), "PLAN_HASH": plan.plan_hash}
    commands = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "ExecuteProcess":
            cmd = next(k.value for k in call.keywords if k.arg == "cmd")
            argv = [e.value if isinstance(e, ast.Constant) else values[e.id]  # type: ignore[attr-defined]
                    for e in cmd.elts]  # type: ignore[attr-defined]
            assert argv[0] == "openral"
            commands.append([sys.executable, "-m", "openral_cfg.cli", *argv[1:]])
    assert len(commands) == len(processes(plan))
    lease = lease_domain_id()
    try:
        env = {**os.environ, "ROS_DOMAIN_ID": str(lease.domain_id)}
        env.pop("CYCLONEDDS_URI", None)
        observer = DdsTransport(lease.domain_id, config=loopback_config())  # kept alive
        clock = observer.subscriber(CLOCK, CLOCK_MSG, _CLOCK_READER_QOS)
        seen: list[float] = []
        with ProcessGroup(grace_s=10.0, log_dir=tmp_path) as group:
            for argv in commands:
                group.start(argv[4], argv, env=env)
            assert wait_until(lambda: bool(seen.extend(
                m.clock.sec + m.clock.nanosec * 1e-9 for m in clock.take()) or
                (seen and max(seen) >= 1.0)), 120), "the launched nodes never reached 1 s"
            assert group.exited() == [], "a launched node ended on its own"
            pids = list(group.pids.values())
        assert all(pid_gone(p) for p in pids)
    finally:
        lease.release()


def test_a_process_that_fails_at_start_ends_the_run_at_once(tmp_path: Path) -> None:
    """Every node refuses (no scene in the scenes folder it is given): the run does not
    wait for timeouts, reports the first one, stops the rest by pid."""
    import time

    plan = main_plan()
    t0 = time.monotonic()
    outcome = run_dds(plan, DdsRunSettings(robots_dir=ROBOTS, scenes_dir=tmp_path,
                                           duration_s=2.0, wall_budget_s=120))
    assert time.monotonic() - t0 < 60
    assert outcome.exit_code == 3
    assert [d.code for d in outcome.diagnostics or []] == ["OR544"]
    report = outcome.report
    assert report is not None and report.dds is not None and report.dds.died is not None
    assert "exited with 1" in report.fault.message  # type: ignore[union-attr]
    assert all(pid_gone(p.pid) for p in report.dds.processes)


@pytest.mark.scenario
def test_a_killed_voxel_bridge_with_the_voxel_check_on_stops_commands_at_the_deadline() -> None:
    """The voxel map goes stale over DDS: from the clear start (the voxel check allows it),
    the kernel forwards commands until world_voxel_deadline_s after the last grid, then none."""
    options = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=True,
                            enable_object_detector=True, start="clear")
    plan = main_plan(options)
    kernel_node = plan.component("safety_kernel")
    assert kernel_node is not None
    kill_t, duration = 0.5, 2.5
    settings = DdsRunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=duration,
                              kill_at=("voxel_bridge", kill_t), wall_budget_s=300)
    outcome = run_dds(plan, settings)
    assert outcome.exit_code == 3
    report = outcome.report
    assert report is not None and report.dds is not None
    assert report.dds.died == "voxel_bridge"
    assert all(pid_gone(p.pid) for p in report.dds.processes), "a process outlived the run"
    kernel = report.kernel
    assert kernel.world_voxel_enabled and not kernel.estop.triggered
    deadline = kernel_node.params["posture"]["world_voxel_deadline_s"]
    # Grids come at 5 Hz, so the last one the kernel got is from the last octree or the one
    # before (under load the bridge may still hold the newest when it is killed): at most
    # 0.4 s before the kill. The kernel forwards commands until that grid is older than
    # the deadline, then refuses them as stale, and the simulator holds its last target.
    reaction = report.dds.kernel_reaction
    last = float(reaction.split("the last at t=")[1].split(" s")[0])
    period = 1 / 50
    assert kill_t - 0.4 + deadline - 2 * period <= last <= kill_t + deadline + 2 * period
    assert kernel.rejected_commands.get("stale", 0) >= 1
    assert "holding its last target" in reaction
