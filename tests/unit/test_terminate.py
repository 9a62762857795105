"""`openral run`'s SIGTERM: an exception in the main thread, which no handler on the way
can turn into something else (issue 18)."""

from __future__ import annotations

import contextlib
import os
import signal
import time

import pytest

from openral_cfg.runner.terminate import Terminated, sigterm_raises


def _term_self() -> None:
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(1.0)  # the handler runs at the next bytecode, well within this
    raise AssertionError("SIGTERM did not raise")


def test_sigterm_raises_terminated_and_the_handler_is_restored() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated), sigterm_raises():
        _term_self()
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_terminated_turned_into_another_error_or_swallowed_is_still_terminated() -> None:
    with pytest.raises(Terminated) as caught, sigterm_raises():
        try:
            _term_self()
        except Terminated as exc:  # what pybind11 does to an error during a module's init
            raise ImportError("initialization failed") from exc
    assert isinstance(caught.value.__cause__, ImportError)
    # swallowed on the way (the innermost context)
    with pytest.raises(Terminated), sigterm_raises(), contextlib.suppress(Terminated):
        _term_self()


def test_without_a_sigterm_the_block_is_unchanged() -> None:
    with pytest.raises(KeyError), sigterm_raises():
        raise KeyError("x")
    with sigterm_raises():
        pass
