"""SIGTERM as a clean abnormal end of a run (issue 18).

Python's default SIGTERM ends the process at once: no ``finally`` runs, so a recorder's
partial bag and a DDS run's processes would be left behind. Inside ``sigterm_raises()``
a SIGTERM raises ``Terminated`` instead, in the main thread, and every cleanup on the way
out runs (the recorder aborts, ``ProcessGroup`` stops its processes). A second SIGTERM
during that cleanup gets the default action again: the user who insists is obeyed.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

EXIT_TERMINATED = 128 + signal.SIGTERM  # what a shell reports for a process killed by TERM


class Terminated(BaseException):
    """The run received SIGTERM. A BaseException, like KeyboardInterrupt, so no
    ``except Exception`` on the way (a component's fault handler) swallows it."""


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """SIGTERM raises ``Terminated`` inside the block (main thread only: elsewhere Python
    cannot install a handler, and the block runs unchanged).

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
