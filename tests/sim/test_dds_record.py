"""Recording over DDS (issue 20, part 3): `openral run --transport dds --record PATH` and
`openral record --domain-id N PATH`, on real Cyclone DDS, no mocks.

- The DDS run's bag holds the same channels, the same message count per topic and the
  same log times as the in-process run's bag of the same plan and seed. No difference is
  allowed: the lockstep runs the in-process schedule, every node stamps each sample with
  its tick's sim time, and the run waits for its recorder to have every sample the
  processes counted (the last tick included) before it closes the bag. Also with world
  state held back (SIGSTOP for 0.8 s): the simulator runs ahead of it as far as its
  bound allows (at least 5 ticks, never more than 10), and the bag is still the same.
- `openral record` started before `openral run --transport dds` on the same domain
  records the whole run, and its bag (stopped by SIGINT) reads back with rosbags: every
  topic with the run's own published count, /clock one per tick without a gap.
- Refusals (an existing bag, an unwritable PATH: OR509, exit 1, no traceback), SIGTERM
  (a whole bag; nothing on the domain: exit 4), and a TERMed recorded DDS run (no
  process, no partial bag).

Loopback Cyclone configuration (`lo`, multicast off) for every participant, a leased
domain id per test, every wait bounded, every process started here ended by its pid.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest
from conftest import ROBOTS, SCENES, main_plan, pid_gone
from mcap.reader import make_reader

from openral_cfg import msgs
from openral_cfg.runner.dds_run import DdsRunSettings, run_dds
from openral_cfg.runner.inprocess import RunSettings, run_plan
from openral_cfg.transport.dds import lease_domain_id, loopback_config

pytestmark = pytest.mark.sim

OPENRAL = [sys.executable, "-m", "openral_cfg.cli"]
MAIN_FLAGS = ["--robot", "panda_mobile", "--robots-dir", str(ROBOTS), "--scenes-dir",
              str(SCENES), "--enable-octomap", "--no-enable-octomap-kernel-check",
              "--enable-object-detector", "--recall", "mug"]
DURATION = 2.5
TICKS = round(DURATION * 50) + 1  # /clock: one per base tick, 0 and the last included
ENV = {**os.environ, "CYCLONEDDS_URI": loopback_config(), "MUJOCO_GL": "egl"}


def _log(bag: Path) -> dict[str, list[int]]:
    """Each channel's log times (ns), in file order; a channel without messages too."""
    files = sorted(bag.glob("*.mcap"))
    assert [f.name for f in files] == [f"{bag.name}.mcap"]
    out: dict[str, list[int]] = defaultdict(list)
    with files[0].open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        for ch in summary.channels.values():
            out[ch.topic]
        for _, ch, msg in reader.iter_messages(log_time_order=False):
            out[ch.topic].append(msg.log_time)
    return dict(out)


# None: as it runs; else (process, sim time, wall s): SIGSTOP it then, SIGCONT after, so
# the simulator runs ahead of it as far as its bound lets it (transport/lockstep.py).
STALLS = [None, ("world_state", 1.0, 0.8)]


@pytest.mark.parametrize("stall", STALLS, ids=["as-it-runs", "world-state-held-back"])
def test_a_dds_runs_bag_equals_the_in_process_runs_bag(
        tmp_path: Path, stall: tuple[str, float, float] | None) -> None:
    plan = main_plan()
    inproc_bag, dds_bag = tmp_path / "inproc", tmp_path / "dds"
    inproc = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES,
                                        duration_s=DURATION, recall="mug", record=inproc_bag))
    assert inproc.exit_code == 0, inproc.diagnostics
    lease = lease_domain_id()
    try:  # CYCLONEDDS_URI unset: every participant takes the generated loopback config
        dds = run_dds(plan, DdsRunSettings(robots_dir=ROBOTS, scenes_dir=SCENES,
                                           duration_s=DURATION, recall="mug",
                                           domain_id=lease.domain_id, wall_budget_s=300,
                                           record=dds_bag, stall_at=stall,
                                           log_dir=tmp_path / "logs"))
    finally:
        lease.release()
    assert dds.exit_code == 0, dds.diagnostics
    # The run-ahead: the simulator was never more than its lead (10 ticks, the longest
    # period) past anyone's done tick; held back, world state was left behind by at
    # least the 5 ticks its /tf history allows untaken (and that bag is the same too).
    sim = json.loads((tmp_path / "logs" / "mujoco_sim.result.json").read_text())
    lead = sim["lead_max"]
    assert len(lead) == 6  # every other process
    assert all(0 <= v <= 10 for v in lead.values()), lead
    if stall is not None:
        assert lead[stall[0]] >= 5, lead
    assert dds.diagnostics == [], dds.diagnostics  # no OR548: nothing missing
    assert dds.report is not None and dds.report.dds is not None
    assert all(pid_gone(p.pid) for p in dds.report.dds.processes)
    assert sorted(p.name for p in dds_bag.iterdir()) == ["dds.mcap", "metadata.yaml"]
    assert list(tmp_path.glob(".dds.*")) == []  # no partial folder beside it
    a, b = _log(inproc_bag), _log(dds_bag)
    # The same channels; the same count per topic; the same log times (sim time).
    assert set(a) == set(b)
    assert {t: len(v) for t, v in b.items()} == {t: len(v) for t, v in a.items()}
    for topic in a:
        assert sorted(b[topic]) == sorted(a[topic]), topic
    # Not vacuous: the run's streams are all there, cameras nobody reads stay empty
    # (a recorder is not a subscriber, over DDS as in-process), /clock has every tick.
    assert len(b["/clock"]) == TICKS
    assert len(b["/openral/joint_states"]) == TICKS
    assert len(b["/openral/cameras/agentview_left/image"]) > 10
    assert len(b["/openral/viz/voxels"]) == 3 and len(b["/openral/kernel/status"]) >= 1
    unread = [t for t, v in a.items() if t.endswith("/image") and not v]
    assert unread and all(b[t] == [] for t in unread)
    assert dds.report.recording is not None and inproc.report is not None
    assert inproc.report.recording is not None
    assert dds.report.recording.messages == inproc.report.recording.messages
    assert dds.report.recording.messages == {t: len(v) for t, v in b.items()}


def _messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """Each channel's (log time, CDR bytes), sorted."""
    files = sorted(bag.glob("*.mcap"))
    out: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    with files[0].open("rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages(log_time_order=False):
            out[ch.topic].append((msg.log_time, bytes(msg.data)))
    return {t: sorted(v) for t, v in out.items()}


def test_holding_processes_back_changes_no_byte_of_the_dds_runs_bag(tmp_path: Path) -> None:
    """The run-ahead is deterministic in what each process sees: with the detector held
    back (SIGSTOP 0.8 s; world state waits for it, the simulator runs ahead of both to its
    bound), every message of every topic is the same, byte for byte, as in a run that
    nobody held back."""
    plan = main_plan()
    bags = {}
    for name, stall in (("free", None), ("held", ("object_detector", 1.0, 0.8))):
        lease = lease_domain_id()
        try:
            out = run_dds(plan, DdsRunSettings(robots_dir=ROBOTS, scenes_dir=SCENES,
                                               duration_s=DURATION, recall="mug",
                                               domain_id=lease.domain_id, wall_budget_s=300,
                                               record=tmp_path / name, stall_at=stall,
                                               log_dir=tmp_path / f"{name}-logs"))
        finally:
            lease.release()
        assert out.exit_code == 0 and out.diagnostics == [], out.diagnostics
        bags[name] = _messages(tmp_path / name)
    lead = json.loads((tmp_path / "held-logs" / "mujoco_sim.result.json").read_text())
    assert lead["lead_max"]["object_detector"] >= 5, lead["lead_max"]
    assert set(bags["free"]) == set(bags["held"])
    for topic, got in bags["free"].items():
        assert got == bags["held"][topic], topic
    assert len(bags["held"]["/openral/world_state/detected_objects"]) > 5  # not vacuous


def _read_until(proc: subprocess.Popen[bytes], needle: bytes, timeout_s: float) -> bytes:
    """stderr of ``proc`` up to the line holding ``needle`` (bounded)."""
    assert proc.stderr is not None
    got = b""
    deadline = time.monotonic() + timeout_s
    while needle not in got:
        left = deadline - time.monotonic()
        assert left > 0 and proc.poll() is None, got.decode()
        ready, _, _ = select.select([proc.stderr], [], [], min(left, 1.0))
        if ready:
            got += os.read(proc.stderr.fileno(), 4096)
    return got


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.kill()  # by its pid
        proc.wait(timeout=10)


def _rosbags_counts(bag: Path) -> tuple[dict[str, int], list[int]]:
    """Per-topic counts read with rosbags, every message decoded; /clock's stamps."""
    from rosbags.rosbag2 import Reader

    counts: dict[str, int] = {}
    clock: list[int] = []
    store = msgs.typestore()
    with Reader(bag) as reader:
        for conn in reader.connections:
            counts.setdefault(conn.topic, 0)
        for conn, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] += 1
            if conn.topic == "/clock":
                clock.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
    return counts, clock


def _start_recorder(domain_id: int, bag: Path) -> subprocess.Popen[bytes]:
    """`openral record` on the domain, in its own session, once it says it records."""
    recorder = subprocess.Popen([*OPENRAL, "record", "--domain-id", str(domain_id), str(bag)],
                                env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                start_new_session=True)
    try:
        _read_until(recorder, b"openral record: recording DDS domain", 120)
    except BaseException:
        _stop(recorder)  # never left running, whatever went wrong before it said so
        raise
    return recorder


def test_openral_record_records_a_running_dds_graph_until_sigint(tmp_path: Path) -> None:
    bag = tmp_path / "graph"
    lease = lease_domain_id()
    recorder = None
    try:
        recorder = _start_recorder(lease.domain_id, bag)
        run = subprocess.run([*OPENRAL, "run", *MAIN_FLAGS, "--duration", str(DURATION),
                              "--transport", "dds", "--domain-id", str(lease.domain_id),
                              "--format", "json"], env=ENV, capture_output=True,
                             timeout=400, check=False)
        assert run.returncode == 0, run.stderr.decode()[-3000:]
        assert recorder.poll() is None  # a graph that ends does not end the recording
        os.kill(recorder.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends it
        _, err = recorder.communicate(timeout=60)
        assert recorder.returncode == 0, err.decode()[-3000:]
        assert b"Traceback" not in err
    finally:
        if recorder is not None:
            _stop(recorder)
        lease.release()
    assert sorted(p.name for p in bag.iterdir()) == ["graph.mcap", "metadata.yaml"]
    assert list(tmp_path.glob(".graph.*")) == []
    report = json.loads(run.stdout)
    counts, clock = _rosbags_counts(bag)
    # Every topic the run published, with the run's own count; /clock every tick, in
    # order, no gap; the lockstep's acknowledgements are not recorded.
    published = {t: n for t, n in report["topics"].items()}
    written = {t: n for t, n in published.items() if n}
    assert {t: counts[t] for t in written} == written
    assert set(counts) - set(published) == {"/clock"}
    assert all(counts[t] == 0 for t in published if t in counts and not published[t])
    assert clock == [k * 20_000_000 for k in range(TICKS)]


def test_openral_record_refuses_a_bag_it_cannot_write(tmp_path: Path) -> None:
    existing = tmp_path / "bag"
    existing.mkdir()
    (existing / "metadata.yaml").write_text("an earlier bag\n")
    blocker = tmp_path / "file"
    blocker.write_text("not a folder\n")
    for target in (existing, blocker / "bag"):
        res = subprocess.run([*OPENRAL, "record", "--domain-id", "0", str(target)], env=ENV,
                             capture_output=True, timeout=120, check=False)
        err = res.stderr.decode()
        assert res.returncode == 1, err
        assert "OR509" in err and str(target) in err and "Traceback" not in err
    assert (existing / "metadata.yaml").read_text() == "an earlier bag\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "file"]


def test_openral_record_on_an_empty_domain_ends_on_sigterm_with_a_whole_empty_bag(
        tmp_path: Path) -> None:
    bag = tmp_path / "empty"
    lease = lease_domain_id()
    recorder = None
    try:
        recorder = _start_recorder(lease.domain_id, bag)
        time.sleep(1.0)
        os.kill(recorder.pid, signal.SIGTERM)
        _, err = recorder.communicate(timeout=60)
    finally:
        if recorder is not None:
            _stop(recorder)
        lease.release()
    assert recorder.returncode == 4, err.decode()
    assert b"nothing recorded" in err and b"Traceback" not in err
    counts, clock = _rosbags_counts(bag)
    assert sum(counts.values()) == 0 and clock == []
    assert list(tmp_path.glob(".empty.*")) == []


def _children(pid: int) -> list[int]:
    kids: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids += [int(k) for k in (task / "children").read_text().split()]
        except OSError:
            continue
    return kids


def test_a_termed_recorded_dds_run_leaves_no_process_and_no_partial_bag(
        tmp_path: Path) -> None:
    """SIGTERM to `openral run --transport dds --record` mid-run: exit 143, the recorder
    and every node ended (their pids gone within 5 s), no bag and no partial folder."""
    bag = tmp_path / "run"
    lease = lease_domain_id()
    run = None
    try:
        run = subprocess.Popen([*OPENRAL, "run", *MAIN_FLAGS, "--duration", "30",
                                "--transport", "dds", "--domain-id", str(lease.domain_id),
                                "--record", str(bag)], env=ENV, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, start_new_session=True)
        deadline = time.monotonic() + 180
        # The recorder (forked first) and the seven nodes: eight children.
        while len(_children(run.pid)) < 8 and time.monotonic() < deadline:
            assert run.poll() is None
            time.sleep(0.2)
        pids = _children(run.pid)
        assert len(pids) == 8 and len(list(tmp_path.glob(".run.*"))) == 1
        time.sleep(2.0)
        os.kill(run.pid, signal.SIGTERM)
        since = time.monotonic()
        _, err = run.communicate(timeout=30)
        while not all(pid_gone(p) for p in pids) and time.monotonic() - since < 5.0:
            time.sleep(0.1)
        assert all(pid_gone(p) for p in pids), "a process outlived the run by 5 s"
        assert run.returncode == 143, err.decode()[-2000:]
        # The orderly stop, or (a node slow to stop, as on a cold CI venv) the watchdog's
        # last resorts after 3 s (runner/terminate.py): either way every pid is gone
        # (above) and no bag or partial folder is left (below).
        assert (b"its partial bag was removed" in err
                or b"the cleanup took longer than 3 s" in err), err.decode()[-2000:]
    finally:
        if run is not None:
            _stop(run)
        lease.release()
    assert not bag.exists() and list(tmp_path.glob(".run.*")) == []
