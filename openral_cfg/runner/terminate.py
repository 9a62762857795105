"""SIGTERM as a clean abnormal end of a run (issue 18).

Python's default SIGTERM ends the process at once: no ``finally`` runs, so a recorder's
partial bag and a DDS run's processes would be left behind. Inside ``sigterm_raises()``
a SIGTERM raises ``Terminated`` instead, in the main thread, and every cleanup on the way
out runs (the recorder aborts, ``ProcessGroup`` stops its processes). A second SIGTERM
during that cleanup gets the default action again: the user who insists is obeyed.

The orderly cleanup is bounded. Python runs a signal handler only between bytecodes, so a
main thread inside a long C call (a model compile, a renderer's teardown) or blocked on a
child would put the exception off, for as long as that lasts. A watchdog thread learns of
the SIGTERM from the C-level handler itself (``signal.set_wakeup_fd``), at once. If the
process still runs ``CLEANUP_GRACE_S`` later, the watchdog does the last resorts
registered with ``last_resort()`` (SIGKILL the run's own children by pid, remove the
partial bag) and ends the process with the same exit code.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

EXIT_TERMINATED = 128 + signal.SIGTERM  # what a shell reports for a process killed by TERM
# The orderly cleanup's share of the 5 s in which a TERMed run is gone (issue 18): the
# recorder's abort and a DDS group's stop take well under a second on an idle machine.
CLEANUP_GRACE_S = 3.0

_LAST_RESORTS: list[Callable[[], None]] = []


@contextlib.contextmanager
def last_resort(action: Callable[[], None]) -> Iterator[None]:
    """Inside the block, ``action`` is what the watchdog does before it ends the process.
    It runs on the watchdog's thread while the main thread may be anywhere: it must only
    signal processes by pid and remove files, never wait or take a lock."""
    _LAST_RESORTS.append(action)
    try:
        yield
    finally:
        _LAST_RESORTS.remove(action)


def _watchdog(read_fd: int, grace_s: float) -> None:
    try:
        while True:
            got = os.read(read_fd, 64)
            if not got:  # the block ended without a SIGTERM: nothing to watch
                return
            if signal.SIGTERM in got:
                break
    finally:
        os.close(read_fd)
    time.sleep(grace_s)
    # Still here: the orderly cleanup is stuck. Last resorts, then out.
    for action in list(_LAST_RESORTS):
        with contextlib.suppress(BaseException):
            action()
    with contextlib.suppress(OSError):
        os.write(2, f"openral run: terminated (SIGTERM); the cleanup took longer than "
                    f"{grace_s:g} s, so the run's processes were killed and its partial "
                    "files removed\n".encode())
    os._exit(EXIT_TERMINATED)


def _start_watchdog(grace_s: float) -> tuple[int, int] | None:
    """A pipe the C-level signal handler writes to, and its reader thread. None where the
    wakeup fd is taken by someone else (an event loop): the handler alone then."""
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)  # set_wakeup_fd requires it
    try:
        previous = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    except ValueError:
        os.close(read_fd)
        os.close(write_fd)
        return None
    if previous != -1:  # not ours to replace
        signal.set_wakeup_fd(previous)
        os.close(read_fd)
        os.close(write_fd)
        return None
    threading.Thread(target=_watchdog, args=(read_fd, grace_s), daemon=True,
                     name="openral-sigterm-watchdog").start()
    return read_fd, write_fd


class Terminated(BaseException):
    """The run received SIGTERM. A BaseException, like KeyboardInterrupt, so no
    ``except Exception`` on the way (a component's fault handler) swallows it."""


@contextlib.contextmanager
def sigterm_raises(grace_s: float | None = CLEANUP_GRACE_S) -> Iterator[None]:
    """SIGTERM raises ``Terminated`` inside the block (main thread only: elsewhere Python
    cannot install a handler, and the block runs unchanged).

    After a SIGTERM the process is expected to end: ``grace_s`` after it, the watchdog
    ends it, whatever the main thread does meanwhile (the block's end does not disarm
    it). ``None``: no watchdog, for a caller that goes on after ``Terminated``.

    The block ends in ``Terminated`` whenever a SIGTERM came, even if what was raised got
    turned into something else on the way (a C extension's import reports any error as
    ImportError: a TERM during the components' imports once read "no runtime
    implementation for mujoco_sim", exit 3) or swallowed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []

    def on_term(signum: int, frame: Any) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        received.append(signum)
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, on_term)
    watch = _start_watchdog(grace_s) if grace_s is not None else None
    try:
        yield
    except Terminated:
        raise
    except BaseException as exc:
        if received:
            raise Terminated() from exc
        raise
    else:
        if received:
            raise Terminated()
    finally:
        signal.signal(signal.SIGTERM, previous)
        if watch is not None:
            signal.set_wakeup_fd(-1)
            if not received:  # EOF ends the watchdog; after a SIGTERM it keeps its watch
                os.close(watch[1])
