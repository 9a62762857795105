"""`openral run`'s SIGTERM: an exception in the main thread, which no handler on the way
can turn into something else (issue 18)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from openral_cfg.runner.terminate import EXIT_TERMINATED, Terminated, sigterm_raises


def _term_self() -> None:
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(1.0)  # the handler runs at the next bytecode, well within this
    raise AssertionError("SIGTERM did not raise")


# The in-process tests go on after Terminated: no watchdog (grace_s=None), which would end
# the test process itself; the watchdog has its own tests, in a subprocess, below.
def test_sigterm_raises_terminated_and_the_handler_is_restored() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated), sigterm_raises(grace_s=None):
        _term_self()
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_terminated_turned_into_another_error_or_swallowed_is_still_terminated() -> None:
    with pytest.raises(Terminated) as caught, sigterm_raises(grace_s=None):
        try:
            _term_self()
        except Terminated as exc:  # what pybind11 does to an error during a module's init
            raise ImportError("initialization failed") from exc
    assert isinstance(caught.value.__cause__, ImportError)
    # swallowed on the way (the innermost context)
    with pytest.raises(Terminated), sigterm_raises(grace_s=None), \
            contextlib.suppress(Terminated):
        _term_self()


def test_without_a_sigterm_the_block_is_unchanged() -> None:
    with pytest.raises(KeyError), sigterm_raises():
        raise KeyError("x")
    with sigterm_raises():
        pass


def test_without_a_sigterm_the_watchdog_ends_with_the_block() -> None:
    with sigterm_raises():
        fd = signal.set_wakeup_fd(-1)
        assert fd != -1  # the watchdog's pipe is in place (put back for the block's end)
        signal.set_wakeup_fd(fd)
    for thread in threading.enumerate():
        if thread.name == "openral-sigterm-watchdog":
            thread.join(timeout=2.0)
            assert not thread.is_alive()
    assert signal.set_wakeup_fd(-1) == -1


# A main thread whose cleanup is stuck in C (libc's sleep: no bytecode runs, so nothing
# Python could do about it): the watchdog ends the process after its grace, with the last
# resort done and the TERM's exit code.
_STUCK_CLEANUP = """
import ctypes, sys, time
from pathlib import Path
from openral_cfg.runner.terminate import last_resort, sigterm_raises
libc = ctypes.CDLL(None)
with sigterm_raises(grace_s=0.5), last_resort(lambda: Path(sys.argv[1]).write_text("done")):
    try:
        print("ready", flush=True)
        time.sleep(60)
    finally:
        libc.sleep(30)
"""


def test_a_cleanup_stuck_in_c_is_ended_by_the_watchdog(tmp_path: Path) -> None:
    marker = tmp_path / "last_resort"
    proc = subprocess.Popen([sys.executable, "-c", _STUCK_CLEANUP, str(marker)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline() == "ready\n"
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=20)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == EXIT_TERMINATED, err
    assert marker.read_text() == "done"
    assert "the cleanup took longer than 0.5 s" in err and "Traceback" not in err
    assert 0.5 <= took < 20  # after the grace, long before libc's 30 s sleep ends
