"""ProcessGroup: the first process to end is reported, and nothing outlives the group,
whether the block ends normally, by an exception, by Ctrl-C, or on a stubborn child."""

from __future__ import annotations

import os
import sys
import time

import pytest

from openral_cfg.transport.processes import ProcessGroup

SLEEPER = [sys.executable, "-c", "import time; time.sleep(60)"]
CRASHER = [sys.executable, "-c", "import sys, time; time.sleep(0.3); sys.exit(3)"]
# ignores SIGTERM: only SIGKILL ends it
STUBBORN = [sys.executable, "-c",
            "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
            "print('up', flush=True); time.sleep(60)"]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().split(") ")[1][0] != "Z"
    except FileNotFoundError:
        return False


def test_reports_the_process_that_died_and_stops_the_rest() -> None:
    with ProcessGroup(grace_s=2) as group:
        group.start("sim", SLEEPER)
        group.start("kernel", CRASHER)
        group.start("detector", SLEEPER)
        pids = group.pids
        died = group.wait_any(timeout_s=20)
        assert died is not None and (died.name, died.returncode) == ("kernel", 3)
        assert _alive(pids["sim"]) and _alive(pids["detector"])
    assert not any(_alive(p) for p in pids.values())


def test_wait_any_is_bounded() -> None:
    with ProcessGroup(grace_s=2) as group:
        group.start("sim", SLEEPER)
        start = time.monotonic()
        assert group.wait_any(timeout_s=0.3) is None
        assert time.monotonic() - start < 5
        pid = group.pids["sim"]
    assert not _alive(pid)


def test_an_exception_or_ctrl_c_stops_everything() -> None:
    for error in (RuntimeError("crash in the parent"), KeyboardInterrupt()):
        with pytest.raises(type(error)), ProcessGroup(grace_s=2) as group:
            group.start("a", SLEEPER)
            group.start("b", SLEEPER)
            pids = list(group.pids.values())
            raise error
        assert not any(_alive(p) for p in pids)


def test_a_child_that_ignores_sigterm_is_killed(tmp_path) -> None:
    with ProcessGroup(grace_s=0.5, log_dir=tmp_path) as group:
        pid = group.start("stubborn", STUBBORN)
        deadline = time.monotonic() + 20
        while (tmp_path / "stubborn.log").read_text() != "up\n" and time.monotonic() < deadline:
            time.sleep(0.02)
        start = time.monotonic()
    assert not _alive(pid)
    assert time.monotonic() - start < 5
    assert os.path.exists(tmp_path / "stubborn.log")
