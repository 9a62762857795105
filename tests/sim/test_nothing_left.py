"""Nothing left behind (issue 18, finding 5): a `--record` run killed by TERM or KILL
leaves no process and, after the next run over the same path, no partial bag; `--out`
holds one run's files only.

Real processes: `openral run` is started as a subprocess, its recorder found among its
children in /proc, and the signal sent to the run's pid only.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROBOTS, SCENES

from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions

pytestmark = pytest.mark.sim

OPENRAL = [sys.executable, "-c", "from openral_cfg.cli import main; main()"]
RUN = [*OPENRAL, "run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
       "--scenes-dir", str(SCENES)]
GONE_WITHIN_S = 5.0  # the bound: no process of the run left after this
START_LIMIT_S = 180.0  # a loaded machine takes long to import and compile; bounded


def _children(pid: int) -> list[int]:
    kids: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):  # the task ended meanwhile
            kids += [int(k) for k in (task / "children").read_text().split()]
    return kids


def _gone(pid: int) -> bool:
    """Ended: no such process, or a zombie waiting for init to reap it."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] == "Z"


def _partial(bag: Path) -> list[Path]:
    return sorted(bag.parent.glob(f".{bag.name}.*"))


def _wait_until_recording(proc: subprocess.Popen[bytes], bag: Path) -> list[int]:
    """The run's children once its recorder has opened the partial bag."""
    deadline = time.monotonic() + START_LIMIT_S
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        kids = _children(proc.pid)
        if kids and list(bag.parent.glob(f".{bag.name}.*/{bag.name}/{bag.name}.mcap")):
            return kids
        time.sleep(0.05)
    raise AssertionError("the recorder never opened its bag")


def _assert_all_gone(pids: list[int], since: float) -> None:
    while not all(_gone(p) for p in pids):
        assert time.monotonic() - since < GONE_WITHIN_S, [p for p in pids if not _gone(p)]
        time.sleep(0.05)


def _next_run(bag: Path) -> subprocess.CompletedProcess[str]:
    done = subprocess.run([*RUN, "--duration", "0.2", "--record", str(bag)],
                          capture_output=True, text=True, timeout=START_LIMIT_S)
    assert done.returncode == 0, done.stderr
    assert (bag / "metadata.yaml").is_file() and _partial(bag) == []
    return done


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["TERM", "KILL"])
def test_a_killed_record_run_leaves_no_process_and_no_partial_bag(
        tmp_path: Path, sig: signal.Signals) -> None:
    bag = tmp_path / "run"
    proc = subprocess.Popen([*RUN, "--duration", "600", "--record", str(bag)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        kids = _wait_until_recording(proc, bag)
        t0 = time.monotonic()
        os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=GONE_WITHIN_S)
        _assert_all_gone([proc.pid, *kids], t0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if sig is signal.SIGTERM:  # a clean abnormal end: said, and the partial bag removed
        assert proc.returncode == 143, err.decode()
        assert "terminated (SIGTERM)" in err.decode() and "Traceback" not in err.decode()
    else:
        assert proc.returncode == -signal.SIGKILL
    assert not bag.exists()
    done = _next_run(bag)
    assert "OR526" not in done.stderr  # the recorder removed its own folder already


def test_a_partial_bag_of_a_run_killed_with_its_recorder_goes_with_the_next_run(
        tmp_path: Path) -> None:
    """Killed too fast to clean up (the recorder first, then the run, both SIGKILL): the
    partial bag stays, and the next run over the same path removes it and says so."""
    bag = tmp_path / "run"
    proc = subprocess.Popen([*RUN, "--duration", "600", "--record", str(bag)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        kids = _wait_until_recording(proc, bag)
        for pid in kids:
            os.kill(pid, signal.SIGKILL)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=GONE_WITHIN_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    left = _partial(bag)
    assert len(left) == 1 and (left[0] / bag.name / f"{bag.name}.mcap").is_file()
    done = _next_run(bag)
    lines = [line for line in done.stderr.splitlines() if "OR526" in line]
    assert lines == [f"{left[0]}: OR526 info: removed {left[0]}, a partial bag a killed run "
                     f"left beside {bag}"]


SELF_KILLING_RECORDER = """
import os, signal, sys, time
from pathlib import Path
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.wire.record import Recorder

plan = RuntimePlan.model_validate_json(Path(sys.argv[1]).read_text())
bag = Path(sys.argv[2])
rec = Recorder(plan, bag, (), lambda: 0.0, start_method=sys.argv[3])
deadline = time.monotonic() + 120
while not list(bag.parent.glob(f".{bag.name}.*/{bag.name}/*.mcap")):
    assert time.monotonic() < deadline
    time.sleep(0.05)
kids = []
for task in Path("/proc/self/task").glob("*"):
    kids += (task / "children").read_text().split()
print(" ".join(kids), flush=True)
# Does the recorder hold a copy of our end of the pipe (a fork inherits one)?
ours = f"socket:[{os.fstat(rec._conn.fileno()).st_ino}]"
fds = [os.readlink(f) for f in Path(f"/proc/{rec._proc.pid}/fd").iterdir()]
print("holds our end" if ours in fds else "free", flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_the_recorder_dies_with_its_parent_however_it_was_started(
        tmp_path: Path, method: str) -> None:
    """Both start methods: a forked child closes its inherited copy of the parent's pipe
    end, and either asks for SIGTERM when the parent dies (PR_SET_PDEATHSIG)."""
    plan = compile_robot("panda_mobile", ROBOTS, LaunchOptions()).plan
    assert plan is not None
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(plan.model_dump_json(), encoding="utf-8")
    bag = tmp_path / "run"
    done = subprocess.run([sys.executable, "-c", SELF_KILLING_RECORDER, str(plan_file),
                           str(bag), method], capture_output=True, text=True,
                          timeout=START_LIMIT_S)
    t0 = time.monotonic()
    assert done.returncode == -signal.SIGKILL, done.stderr
    pids, held = done.stdout.splitlines()
    assert held == "free"
    kids = [int(k) for k in pids.split()]
    assert kids  # the recorder (and with spawn, multiprocessing's resource tracker)
    _assert_all_gone(kids, t0)
    while _partial(bag):  # the recorder removes its folder on the way out
        assert time.monotonic() - t0 < GONE_WITHIN_S, _partial(bag)
        time.sleep(0.05)


def test_out_holds_this_runs_files_only(tmp_path: Path) -> None:
    """An earlier run's detection.png and grab.png (this run writes neither) are removed
    before the run, said on stderr; a file of the user's in the folder stays."""
    out = tmp_path / "out"
    out.mkdir()
    for name in ("detection.png", "grab.png", "report.json"):
        (out / name).write_bytes(b"an earlier run")
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    done = subprocess.run([*RUN, "--duration", "0.2", "--out", str(out)],
                          capture_output=True, text=True, timeout=START_LIMIT_S)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "plan.json", "report.json"]
    assert json.loads((out / "report.json").read_text())["completed"] is True
    assert (f"openral run: removed report.json, detection.png, grab.png of an earlier run "
            f"from {out}") in done.stderr


def test_an_exception_out_of_a_recorded_run_leaves_no_bag_and_no_recorder(
        tmp_path: Path) -> None:
    """run_plan's way out, whatever it is: the partial bag goes, the recorder ends."""
    import multiprocessing as mp

    from openral_cfg.runner.inprocess import RunSettings, run_plan

    plan = compile_robot("panda_mobile", ROBOTS, LaunchOptions()).plan
    assert plan is not None
    bag = tmp_path / "run"
    seen: list[int] = []

    def explode(t: float) -> None:
        seen.extend(c.pid for c in mp.active_children() if c.pid is not None)
        if t >= 0.1:
            raise RuntimeError("an error out of the run")

    with pytest.raises(RuntimeError, match="an error out of the run"):
        run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=1.0,
                                   record=bag), explode)
    assert seen and all(_gone(pid) for pid in set(seen))
    assert not bag.exists() and _partial(bag) == []
