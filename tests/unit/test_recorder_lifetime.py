"""The recorder's lifetime rules (issue 18), without a run: PR_SET_PDEATHSIG on its own
(no pipe to give EOF), and which leftover folders beside a --record target go."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from openral_cfg.wire.record import LOCK_NAME, UNLOCKED_GRACE_S, _lock, remove_leftovers

# A forked child that asks for SIGTERM at its parent's death and then only sleeps: no
# pipe, so only the kernel's death signal can end it. The parent SIGKILLs itself.
ORPHAN = """
import multiprocessing as mp, os, signal, sys, time
from pathlib import Path
from openral_cfg.wire.record import die_with_parent

def child(parent, ready):
    die_with_parent(parent)
    Path(ready).write_text(str(os.getpid()))
    time.sleep(600)

ready = Path(sys.argv[1])
proc = mp.get_context("fork").Process(target=child, args=(os.getpid(), str(ready)))
proc.start()
while not ready.exists():
    time.sleep(0.01)
os.kill(os.getpid(), signal.SIGKILL)
"""


def _gone(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] == "Z"


def test_die_with_parent_ends_the_child_when_the_parent_is_killed(tmp_path: Path) -> None:
    ready = tmp_path / "ready"
    done = subprocess.run([sys.executable, "-c", ORPHAN, str(ready)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == -9, done.stderr
    child = int(ready.read_text())
    deadline = time.monotonic() + 5.0
    while not _gone(child):
        assert time.monotonic() < deadline, f"orphan {child} still runs"
        time.sleep(0.05)


def test_only_unheld_folders_of_this_target_are_removed(tmp_path: Path) -> None:
    target = tmp_path / "run"
    dead = tmp_path / ".run.dead0001"  # its run died: the lock file is there, unheld
    dead.mkdir()
    (dead / LOCK_NAME).touch()
    (dead / "run").mkdir()
    (dead / "run" / "run.mcap").write_bytes(b"partial")
    live = tmp_path / ".run.live0001"  # a live run holds its lock
    live.mkdir()
    fd = _lock(live)
    young = tmp_path / ".run.young001"  # no lock yet: a run between mkdtemp and lock
    young.mkdir()
    old = tmp_path / ".run.old00001"  # no lock, and long past that moment
    old.mkdir()
    past = time.time() - UNLOCKED_GRACE_S - 10
    os.utime(old, (past, past))
    others = [tmp_path / ".run.x.y", tmp_path / ".runs.abcdefgh", tmp_path / ".other.a1"]
    for folder in others:
        folder.mkdir()
    try:
        assert remove_leftovers(target) == [dead, old]
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
            [live.name, young.name, *(o.name for o in others)])
    finally:
        os.close(fd)
    assert remove_leftovers(target) == [live]  # its holder is gone now
