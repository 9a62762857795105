"""Processes a DDS run starts, and the guarantee that none outlives it.

``ProcessGroup`` starts named commands, reports the first one that exits, and stops every
process it started by its own pid (SIGTERM, a bounded grace period, then SIGKILL) when
the block ends: normally, on an exception, on Ctrl-C (KeyboardInterrupt) or on a timeout.
Each child runs in its own session, so a Ctrl-C at the terminal reaches only the parent,
which then stops the children in order, instead of every process at once.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType


@dataclass(frozen=True)
class Exited:
    name: str
    pid: int
    returncode: int


class ProcessGroup:
    def __init__(self, *, grace_s: float = 5.0, log_dir: Path | None = None) -> None:
        self.grace_s = grace_s
        self.log_dir = log_dir
        self._procs: dict[str, subprocess.Popen[bytes]] = {}
        self._logs: list[object] = []

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop_all()

    @property
    def pids(self) -> dict[str, int]:
        return {name: p.pid for name, p in self._procs.items()}

    def start(self, name: str, argv: Sequence[str], env: Mapping[str, str] | None = None) -> int:
        if name in self._procs:
            raise ValueError(f"a process named {name} is already running")
        out: int | object = subprocess.DEVNULL
        if self.log_dir is not None:
            handle = (self.log_dir / f"{name}.log").open("wb")
            self._logs.append(handle)
            out = handle
        proc = subprocess.Popen(
            list(argv), env=dict(env) if env is not None else None, stdin=subprocess.DEVNULL,
            stdout=out, stderr=subprocess.STDOUT, start_new_session=True,  # type: ignore[arg-type]
        )
        self._procs[name] = proc
        return proc.pid

    def exited(self) -> list[Exited]:
        """Every started process that has ended, in start order."""
        return [
            Exited(name, p.pid, p.returncode)
            for name, p in self._procs.items()
            if p.poll() is not None
        ]

    def wait_any(self, timeout_s: float, poll_s: float = 0.02) -> Exited | None:
        """The first process to end within ``timeout_s``, or None if all still run."""
        deadline = time.monotonic() + timeout_s
        while True:
            done = self.exited()
            if done:
                return done[0]
            if time.monotonic() >= deadline:
                return None
            time.sleep(poll_s)

    def kill(self, name: str, sig: signal.Signals = signal.SIGKILL) -> None:
        """Signal one process this group started, by its pid (fault injection)."""
        proc = self._procs[name]
        if proc.poll() is None:
            _signal(proc, sig)

    def kill_all(self) -> None:
        """SIGKILL every process not yet reaped, without waiting: the last resort of a
        TERMed run whose orderly stop is stuck (runner/terminate.py), from another
        thread."""
        for p in list(self._procs.values()):
            if p.returncode is None:
                _signal(p, signal.SIGKILL)

    def stop_all(self) -> None:
        """SIGTERM every running process, wait at most ``grace_s`` in all, SIGKILL the
        rest, and reap them all. Only pids this group started are ever signalled."""
        running = [p for p in self._procs.values() if p.poll() is None]
        for p in reversed(running):  # last started first: consumers before producers
            _signal(p, signal.SIGTERM)
        deadline = time.monotonic() + self.grace_s
        for p in running:
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal(p, signal.SIGKILL)
        for p in running:
            p.wait(timeout=10)  # SIGKILL cannot be ignored; this only reaps
        for handle in self._logs:
            handle.close()  # type: ignore[attr-defined]
        self._logs.clear()


def _signal(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    # The child is not reaped until we wait on it, so its pid cannot have been reused.
    with contextlib.suppress(ProcessLookupError):
        os.kill(proc.pid, sig)
