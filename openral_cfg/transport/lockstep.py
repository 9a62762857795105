"""Pacing of a DDS run: lockstep on simulation time, with acknowledgements.

Why lockstep and not a real-time pace: on a loaded 2-core machine the perception
processes can be several times slower than real time for a while (an OctoMap insert, a
render); a simulator paced by the wall clock would then run ahead of them and every
consumer would see fewer, older messages than in-process, so what a run finds would
depend on the machine's load. Lockstep makes a DDS run see the same message order as the
in-process schedule (which stays the bit-deterministic reference) at the price of
speed: no process ever runs more than one tick ahead of another.

The protocol (all topics reliable; ``/clock`` is rosgraph_msgs/msg/Clock as ROS 2 has it):

- Processes are ordered as their first component is in the plan (the simulator first).
  Tick k is sim time k / base_hz, base_hz the plan's highest component rate.
- The simulator steps tick k, then publishes ``/clock`` = t_k.
- Every other process p steps tick k when it has seen ``/clock`` >= t_k and the
  acknowledgement of tick k from every live process before it; it then publishes its
  own acknowledgement on ``/openral/lockstep/<p>`` (a Clock, t_k). So, within a tick,
  components step in plan order across processes, as they do in one process.
- The simulator steps tick k+1 once every live process acknowledged tick k.
- A process acknowledges only the ticks it steps on (the executor's schedule, which every
  process computes from the plan), and "acknowledged tick k" means acknowledged the last
  tick <= k it steps on: a 5 Hz process under a 50 Hz simulator holds nobody up on the
  nine ticks in ten it has nothing to do (it still takes its input every tick).
- Before tick 0 each process acknowledges "ready" (sec = -1) once its subscriptions
  matched, and the simulator starts only when every process is ready (bounded).
- Ending before the duration (the grab task finished, ``openral node --end-with-task``):
  a process's *final* acknowledgement of tick k asks the run to end after tick k. It is
  the acknowledgement itself, mirrored below -1 s (sec = -2 - s_k, nanosec = ns_k), so it
  travels in the one reliable stream the simulator already waits on, and the simulator
  knows it before it would step tick k+1: the end tick is the same however the wire is
  timed. The simulator then steps nothing more and publishes ``/openral/lockstep/end`` =
  t_k (reliable, latched); every other process reads it and ends once it has stepped
  tick k. A final acknowledgement of a tick the process has nothing due on up to (the
  next tick it would step is later) is truthful: it acknowledges every tick up to k.

Fail closed: a process whose acknowledgement has not advanced for ``ack_timeout_s``
(wall) is declared dead by whoever waits for it and no longer waited for; the run goes
on without it (the kernel then judges its inputs stale by sim time), and the run's end is
a fault (OR544, exit 3), even if the process comes back. A clock that stands still for
longer than ``ack_timeout_s`` is recorded the same way (the simulator stalled). A process that sees
no new ``/clock`` for ``clock_timeout_s`` ends: the simulator is gone, nothing steps, the
kernel forwards nothing.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from cyclonedds.core import InstanceState, Policy, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.util import duration

from openral_cfg import topics as T
from openral_cfg.transport.dds import DdsTransport, xcdr1_qos
from openral_cfg.transport.pinning import WriterPins

READY = -1  # the acknowledgement a process sends once it is ready for tick 0
FINAL_BELOW = -2  # a final acknowledgement's sec is FINAL_BELOW - (its tick's sec)
# One pass of a wait loop takes about its 50 ms wait; a pass much longer than that means
# this process itself was not running (stopped, starved): time it did not watch is not
# held against a peer or the clock, and what arrived meanwhile is taken first. Without
# this, a simulator resumed after a stop dropped a peer whose acknowledgement was still in
# its socket buffer.
SELF_STALL_S = 1.0
# Reliable and latched: a late reader gets the latest acknowledgement on match.
_ACK_QOS = xcdr1_qos(Policy.Reliability.Reliable(duration(seconds=1)),
                Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
_CLOCK_READER_QOS = xcdr1_qos(Policy.Reliability.Reliable(duration(seconds=1)),
                         Policy.History.KeepLast(10))


def tick_time(tick: int, base_hz: Fraction) -> tuple[int, int]:
    """(sec, nanosec) of tick ``tick``, exact: the ns are rounded once from a fraction."""
    if tick < 0:
        return (READY, 0)
    ns = round(Fraction(tick) / base_hz * 1_000_000_000)
    return (ns // 1_000_000_000, ns % 1_000_000_000)


def tick_of(sec: int, nanosec: int, base_hz: Fraction) -> int:
    if sec < 0:
        return READY
    return round(Fraction(sec * 1_000_000_000 + nanosec, 1_000_000_000) * base_hz)


def final_time(tick: int, base_hz: Fraction) -> tuple[int, int]:
    """(sec, nanosec) of the final acknowledgement of ``tick`` (>= 0): the run ends after it."""
    if tick < 0:
        raise ValueError("a run ends after a tick it stepped, not before tick 0")
    sec, ns = tick_time(tick, base_hz)
    return (FINAL_BELOW - sec, ns)


def ack_of(sec: int, nanosec: int, base_hz: Fraction) -> tuple[int, bool]:
    """(the tick an acknowledgement covers, whether it is final: the run ends after it)."""
    if sec <= FINAL_BELOW:
        return tick_of(FINAL_BELOW - sec, nanosec, base_hz), True
    return tick_of(sec, nanosec, base_hz), False


def due(rates: tuple[Fraction, ...], base_hz: Fraction, tick: int) -> bool:
    """Whether a process with components at ``rates`` steps at ``tick`` (the executor's
    rule: a component steps when its period counter advances, and always at tick 0)."""
    return tick == 0 or any(tick * r // base_hz != (tick - 1) * r // base_hz for r in rates)


def last_due(rates: tuple[Fraction, ...], base_hz: Fraction, tick: int) -> int:
    """The latest tick <= ``tick`` at which such a process steps (READY before tick 0)."""
    while tick > 0 and not due(rates, base_hz, tick):
        tick -= 1
    return tick


@dataclass
class Peer:
    name: str
    reader: Any  # DdsSubscriber
    rates: tuple[Fraction, ...] = ()
    tick: int | None = None  # last acknowledged tick (None: nothing yet)
    changed: float = field(default_factory=time.monotonic)
    dead_at_tick: int | None = None
    final: int | None = None  # it asked the run to end after this tick

    @property
    def alive(self) -> bool:
        return self.dead_at_tick is None

    def needed(self, tick: int, base_hz: Fraction) -> int:
        """The acknowledgement that covers ``tick``: a process acknowledges only the
        ticks it steps on, so nobody waits for it on the others."""
        return tick if tick < 0 or not self.rates else last_due(self.rates, base_hz, tick)


class Lockstep:
    """One process's side of the protocol (``waits_for``: the processes whose
    acknowledgements this one needs before it steps)."""

    def __init__(self, transport: DdsTransport, me: str, base_hz: Fraction,
                 waits_for: list[tuple[str, tuple[Fraction, ...]]], is_clock: bool,
                 ack_timeout_s: float,
                 clock_timeout_s: float) -> None:
        self.me, self.base_hz, self.is_clock = me, base_hz, is_clock
        self.ack_timeout_s, self.clock_timeout_s = ack_timeout_s, clock_timeout_s
        store = transport.types.store.types
        self._clock_cls = store[T.CLOCK_MSG]
        self._time_cls = store["builtin_interfaces/msg/Time"]
        self._waitset = WaitSet(transport.participant)
        cond = SampleState.Any | ViewState.Any | InstanceState.Any
        # /clock and each acknowledgement have one writer too: pinned as the plan's topics
        # are (a foreign /clock or acknowledgement is dropped, and that stream held: the
        # process then sees its clock stop or its peer fall silent, both faults).
        self.pins = WriterPins()
        self.peers = [
            Peer(n, transport.subscriber(T.lockstep_ack_topic(n), T.CLOCK_MSG, _ACK_QOS,
                                         track_writers=True), rates)
            for n, rates in waits_for]
        for p in self.peers:
            self._waitset.attach(ReadCondition(p.reader.reader, cond))
        if is_clock:
            self._out = transport.publisher(T.CLOCK, T.CLOCK_MSG)
            self._end_out = transport.publisher(T.LOCKSTEP_END, T.CLOCK_MSG, _ACK_QOS)
            self._clock_reader = self._end_reader = None
        else:
            self._out = transport.publisher(T.lockstep_ack_topic(me), T.CLOCK_MSG, _ACK_QOS)
            self._clock_reader = transport.subscriber(T.CLOCK, T.CLOCK_MSG, _CLOCK_READER_QOS,
                                                      track_writers=True)
            self._end_reader = transport.subscriber(T.LOCKSTEP_END, T.CLOCK_MSG, _ACK_QOS,
                                                    track_writers=True)
            self._waitset.attach(ReadCondition(self._clock_reader.reader, cond))
            self._waitset.attach(ReadCondition(self._end_reader.reader, cond))
        self.clock_tick: int | None = None
        self.end_tick: int | None = None  # the run ends after this tick (announced or asked)
        self._clock_changed = time.monotonic()
        self.clock_stall: tuple[int, float] | None = None  # (tick it stood at, wall s)

    def endpoints(self) -> list[Any]:
        readers = [p.reader for p in self.peers]
        return readers + [r for r in (self._clock_reader, self._end_reader) if r is not None]

    def publish(self, tick: int, final: bool = False) -> None:
        """Acknowledge ``tick`` (the simulator: publish /clock = t_tick); ``final``: and
        ask the run to end after it (module docstring)."""
        sec, ns = tick_time(tick, self.base_hz)
        stamp = sec * 1_000_000_000 + ns if tick >= 0 else None
        if final:
            if self.is_clock:
                raise ValueError("the simulator ends the run with announce_end")
            sec, ns = final_time(tick, self.base_hz)
            self.end_tick = tick if self.end_tick is None else min(self.end_tick, tick)
        # stamped (source timestamp) with the tick's own time, as every sample of a node
        self._out.publish(self._clock_cls(clock=self._time_cls(sec=sec, nanosec=ns)), stamp)

    def announce_end(self, tick: int) -> None:
        """The simulator: the run ends after ``tick`` (every other process reads it)."""
        sec, ns = tick_time(tick, self.base_hz)
        self.end_tick = tick
        self._end_out.publish(self._clock_cls(clock=self._time_cls(sec=sec, nanosec=ns)),
                              sec * 1_000_000_000 + ns)

    def end_asked(self) -> int | None:
        """The earliest tick after which a peer asked the run to end (None: none did)."""
        asked = [p.final for p in self.peers if p.final is not None]
        return min(asked) if asked else None

    def seal(self) -> None:
        """Pin every lockstep reader to the writer matched now (``WriterPins.seal``)."""
        for r in self.endpoints():
            self.pins.seal(r.topic, r.matched_handles(), r.writer_guid)

    def _admitted(self, reader: Any) -> list[Any]:
        t = float(max(self.clock_tick or 0, 0) / self.base_hz)
        return [reader.decode(sample) for sample, h in reader.take_with_writers()
                if self.pins.admit(reader.topic, h, reader.writers, reader.writer_guid, t)]

    def _take(self) -> None:
        now = time.monotonic()
        for p in self.peers:
            for msg in self._admitted(p.reader):
                tick, final = ack_of(msg.clock.sec, msg.clock.nanosec, self.base_hz)
                if p.tick is None or tick > p.tick:
                    p.tick, p.changed = tick, now
                if final and (p.final is None or tick < p.final):
                    p.final = tick
        if self._clock_reader is not None:
            for msg in self._admitted(self._clock_reader):
                tick = tick_of(msg.clock.sec, msg.clock.nanosec, self.base_hz)
                if self.clock_tick is None or tick > self.clock_tick:
                    self.clock_tick, self._clock_changed = tick, now
        if self._end_reader is not None:
            for msg in self._admitted(self._end_reader):
                tick = tick_of(msg.clock.sec, msg.clock.nanosec, self.base_hz)
                if tick >= 0 and (self.end_tick is None or tick < self.end_tick):
                    self.end_tick = tick

    def _peers_at(self, tick: int, timeout_s: float, since: float) -> bool:
        """Whether every live peer acknowledged ``tick``; a peer silent for longer than
        ``timeout_s`` (counted from its last acknowledgement, or from ``since``, the
        start of this wait, if later) is declared dead here."""
        now = time.monotonic()
        done = True
        for p in self.peers:
            if not p.alive or (p.tick is not None and p.tick >= p.needed(tick, self.base_hz)):
                continue
            if now - max(p.changed, since) > timeout_s:
                p.dead_at_tick = tick
                # said at once in the process's log (a launched stack has no run report)
                print(f"openral node {self.me}: {p.name} silent for {timeout_s:g} s at tick "
                      f"{tick}: no longer waited for (a fault: OR544)", file=sys.stderr,
                      flush=True)
                continue
            done = False
        return done

    def wait_peers(self, tick: int, timeout_s: float | None = None) -> None:
        """Block until every live peer acknowledged ``tick`` (dead ones are dropped)."""
        limit = self.ack_timeout_s if timeout_s is None else timeout_s
        since = last = time.monotonic()
        while True:
            now = time.monotonic()
            if now - last > SELF_STALL_S:
                since = now  # this process was stopped itself: peers get a fresh window
            last = now
            self._take()
            if time.monotonic() - now > SELF_STALL_S:
                since = time.monotonic()  # stopped while taking samples: the same
            if self._peers_at(tick, limit, since):
                return
            self._waitset.wait(duration(milliseconds=50))

    def wait_clock(self, after: int, timeout_s: float | None = None) -> int | None:
        """The newest clock tick > ``after`` (blocking, bounded); None when the clock
        stopped for ``clock_timeout_s``, or when the run ended at or before ``after``
        (``end_tick``: the caller tells the two apart). The caller waits for its peers
        (``wait_peers``) on the ticks it steps on."""
        limit = self.clock_timeout_s if timeout_s is None else timeout_s
        self._clock_changed = since = last = time.monotonic()
        while True:
            now = time.monotonic()
            if now - last > SELF_STALL_S:  # stopped ourselves: not the clock's silence
                self._clock_changed = since = now
            last = now
            self._take()
            if time.monotonic() - now > SELF_STALL_S:  # stopped while taking samples
                self._clock_changed = since = time.monotonic()
            if self.end_tick is not None and after >= self.end_tick:
                return None  # the run ended after a tick this process has done
            if self.clock_tick is not None and self.clock_tick > after:
                gap = time.monotonic() - since
                # The clock stood still longer than a peer may stay silent: the simulator
                # stalled (or waited that long for someone it then dropped; the run's
                # report tells the two apart by the simulator's dropped peers).
                if after >= 0 and gap > self.ack_timeout_s and self.clock_stall is None:
                    self.clock_stall = (after, round(gap, 3))
                return self.clock_tick
            if time.monotonic() - self._clock_changed > limit:
                return None
            self._waitset.wait(duration(milliseconds=50))

    def dead_peers(self) -> dict[str, int]:
        return {p.name: p.dead_at_tick for p in self.peers if p.dead_at_tick is not None}
