"""Pacing of a DDS run: lockstep on simulation time, with acknowledgements, in which a
process runs ahead as far as what it reads allows.

Why lockstep and not a real-time pace: on a loaded 2-core machine the perception
processes can be several times slower than real time for a while (an OctoMap insert, a
render); a simulator paced by the wall clock would then run ahead of them and every
consumer would see fewer, older messages than in-process, so what a run finds would
depend on the machine's load. Lockstep makes every process see exactly the messages it
sees in the in-process schedule (which stays the bit-deterministic reference: within a
tick, components step in plan order), however the wire and the machine are timed.

Why it runs ahead: a process need not wait for processes whose output it does not read.
The simulator steps on while the perception processes work on an older tick, as long as
the loop that feeds its commands (task, kernel) has done the tick before; they catch up
on messages that wait for them.

The protocol (all its topics reliable; ``/clock`` is rosgraph_msgs/msg/Clock as ROS 2
has it; ``Schedule`` is the rule, which every process computes from the plan):

- Processes are ordered as their first component is in the plan (the simulator first).
  Tick k is sim time k / base_hz, base_hz the plan's highest component rate. A process
  steps on the ticks the executor steps one of its components (``due``); it "has done
  tick k" when it has stepped every such tick <= k.
- Every sample a process writes has its tick's sim time as DDS source timestamp. A process
  delivers to its components, before it steps tick k, exactly the samples stamped <= t_k
  (``DdsBus.pump``); later ones stay queued in the process for later ticks.
- The simulator steps tick k, then publishes ``/clock`` = t_k (its own acknowledgement).
- Every other process p acknowledges on ``/openral/lockstep/<p>`` (a Clock): the tick d it
  has done, with, as the sample's source timestamp, the tick a >= d through which it has
  *taken* its input (every sample of every producer stamped <= t_a is in the process, not
  in a DDS history). It acknowledges while it waits too, so "done" covers the ticks it has
  nothing due on: when d reaches the tick before the next one it steps on, and otherwise
  every ``Schedule.progress_stride`` ticks of d or a (within the only bounds that ask for
  progress between its steps: the simulator's lead and its readers' histories). A process
  acknowledges a tick only once it saw what ``Schedule.inputs`` asks for that tick and
  then took its input.
- Its input of tick k: ``/clock`` >= t_k, and every *producer* (a process that publishes
  a topic p subscribes to, from the plan's wiring) done with tick k if it comes before p
  in plan order, with tick k - 1 if it comes after (within a tick, plan order). Nothing
  else: a process waits for no peer whose output it does not read. Since a producer's
  acknowledgement of k is written after its samples of k, and Cyclone delivers a
  participant's samples to another over one loopback socket in the order written (the
  design this relies on since the first lockstep), the samples are in p's readers once p
  has the acknowledgement.
- Before p steps tick k and writes its samples (``Schedule.outputs``, ``holds``): every
  reader before p in plan order has done k (it steps first within the tick, so it must
  not find p's sample of k in its input of k: a feedback edge); and every reader has
  *taken* enough that no DDS history can overflow: a reader whose history keeps D samples
  of a topic that p writes n of a tick must have taken p's ticks up to the
  (D // n + 1)-th latest one p steps on at or before k (the bounded lead: a dropped sample
  would make the run nondeterministic). ``DdsBus`` refuses a component that writes more
  than its share in one tick. /tf_static is exempt: every sample carries the whole set.
- The simulator steps tick k+1 once the processes it reads (the kernel's commands: so the
  task before it too) and every process that may end the run (the task controller) have
  done tick k, the readers of its topics have taken enough (above), and nobody is more
  than ``lead`` ticks behind (the plan's longest period).
- Before tick 0 each process acknowledges "ready" (sec = -1, no taken tick) once its
  subscriptions matched, and the simulator starts only when every process is ready
  (bounded).
- Ending before the duration (the grab task finished, ``openral node --end-with-task``):
  a process's *final* acknowledgement of tick k asks the run to end after tick k. It is
  the acknowledgement itself, mirrored below -1 s (sec = -2 - s_k, nanosec = ns_k), and
  its last one, so it travels in the one reliable stream the simulator already waits on,
  and the simulator (which waits for every such process to have done k before k+1) knows
  it before it would step tick k+1: the end tick is the same however the wire is timed.
  The simulator then steps nothing more and publishes ``/openral/lockstep/end`` = t_k
  (reliable, latched); every other process reads it and ends once it has done tick k. A
  final acknowledgement of a tick the process has nothing due on up to (the next tick it
  would step is later) is truthful: it has done every tick up to k.

Fail closed: a process whose acknowledgement has not advanced for ``ack_timeout_s``
(wall) while another waits for it (as done or as taken) is declared dead by that waiter
and no longer waited for; the run goes on without it (the kernel then judges its inputs
stale by sim time), and the run's end is a fault (OR544, exit 3), even if the process
comes back. The simulator waits for every process at least every ``lead`` ticks, so a
silent process is found wherever it sits. A clock that stands still for longer than
``ack_timeout_s`` is recorded the same way (the simulator stalled). A process that sees no
new ``/clock`` for ``clock_timeout_s`` ends: the simulator is gone, nothing steps, the
kernel forwards nothing.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from cyclonedds.core import InstanceState, Policy, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.util import duration

from openral_cfg import topics as T
from openral_cfg.transport.dds import DdsTransport, xcdr1_qos
from openral_cfg.transport.pinning import WriterPins

_MEMO_MAX = 4096  # answers a Schedule keeps (a few ticks' worth for every process)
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


# Every acknowledgement is converted tick <-> time a few times on each side, exactly
# (Fractions); the same few ticks come up again and again, so each is worked out once.
@functools.lru_cache(maxsize=8192)
def tick_time(tick: int, base_hz: Fraction) -> tuple[int, int]:
    """(sec, nanosec) of tick ``tick``, exact: the ns are rounded once from a fraction."""
    if tick < 0:
        return (READY, 0)
    ns = round(Fraction(tick) / base_hz * 1_000_000_000)
    return (ns // 1_000_000_000, ns % 1_000_000_000)


@functools.lru_cache(maxsize=8192)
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
    return _due_ratios(_ratios(rates, base_hz), tick)


def _ratios(rates: tuple[Fraction, ...], base_hz: Fraction) -> tuple[tuple[int, int], ...]:
    """Each rate over the base rate as (numerator, denominator): the executor's rule in
    integers, ``floor(tick * r / base_hz)``, exactly, without a Fraction per tick (every
    wait pass of every process asks it, many times a tick)."""
    out = []
    for r in rates:
        f = Fraction(r) / base_hz
        out.append((f.numerator, f.denominator))
    return tuple(out)


def _due_ratios(ratios: tuple[tuple[int, int], ...], tick: int) -> bool:
    return tick == 0 or any(tick * p // q != (tick - 1) * p // q for p, q in ratios)


@dataclass(frozen=True)
class Edge:
    """``writer``'s process publishes ``topic``, which ``reader``'s process reads.

    ``per_tick``: samples the writer's process publishes on it per tick it steps on (one
    per component that publishes it; ``DdsBus`` refuses more). ``depth``: the history the
    reader's DDS reader keeps (None: nothing is lost by overwriting, /tf_static, whose
    every sample carries the whole set)."""

    topic: str
    writer: str
    reader: str
    per_tick: int
    depth: int | None


class Schedule:
    """Which acknowledgements a process needs before it steps a tick (module docstring,
    "The protocol"). Pure: every process computes the same from the plan.

    ``order``: the processes in plan order, the simulator first; ``rates``: each one's
    component rates; ``edges``: the plan's wiring between processes; ``enders``: the
    processes that may end the run early (their final acknowledgement must reach the
    simulator before it steps on); ``lead``: the most ticks the simulator may be ahead of
    any live process's acknowledgement."""

    def __init__(self, order: list[str], rates: dict[str, tuple[Fraction, ...]],
                 base_hz: Fraction, edges: list[Edge], enders: tuple[str, ...] = (),
                 lead: int | None = None) -> None:
        self.order, self.rates, self.base_hz = list(order), dict(rates), base_hz
        self.edges, self.enders = list(edges), tuple(enders)
        self._index = {n: i for i, n in enumerate(self.order)}
        for e in self.edges:
            if e.depth is not None and e.depth < e.per_tick:
                raise ValueError(f"{e.topic}: {e.writer} publishes {e.per_tick} samples a "
                                 f"tick, {e.reader}'s reader keeps {e.depth}")
        periods = [math.ceil(base_hz / min(r)) for r in self.rates.values() if r]
        self.lead = lead if lead is not None else max([1, *periods])
        if self.lead < 1:
            raise ValueError("the lead is at least one tick")
        self._ratios = {n: _ratios(r, base_hz) for n, r in self.rates.items() if r}
        # Every wait pass asks the same (name, tick) questions again; the answers never
        # change (the rule is pure), so each is worked out once. Bounded: a process asks
        # about ticks near its own, so an old answer is not asked for again.
        self._memo: dict[tuple[str, str, int], Any] = {}
        self._producers = {n: sorted({e.writer for e in self.edges
                                      if e.reader == n and e.writer != n},
                                     key=self._index.__getitem__) for n in self.order}

    @property
    def clock(self) -> str:
        return self.order[0]

    def last_due(self, name: str, tick: int) -> int:
        ratios = self._ratios.get(name)
        if tick < 0 or ratios is None:
            return tick
        while tick > 0 and not _due_ratios(ratios, tick):
            tick -= 1
        return tick

    def due(self, name: str, tick: int) -> bool:
        ratios = self._ratios.get(name)
        return ratios is None or _due_ratios(ratios, tick)

    def _remembered(self, what: str, name: str, tick: int,
                    work: Callable[[str, int], dict[str, int]]) -> dict[str, int]:
        """``work(name, tick)``, worked out once; a copy, so a caller may change it."""
        key = (what, name, tick)
        got = self._memo.get(key)
        if got is None:
            if len(self._memo) > _MEMO_MAX:
                self._memo.clear()
            got = self._memo[key] = work(name, tick)
        return dict(got)

    def next_due(self, name: str, after: int) -> int:
        """The first tick > ``after`` that ``name`` steps on."""
        tick = after + 1
        while not self.due(name, tick):
            tick += 1
        return tick

    def _before(self, a: str, b: str) -> bool:
        return self._index[a] < self._index[b]

    def producers(self, name: str) -> list[str]:
        got = self._producers.get(name)
        if got is None:  # not a process of the plan: it reads nothing
            return []
        return list(got)

    def peers_of(self, name: str) -> list[str]:
        """Every process whose acknowledgements ``name`` may ever wait for."""
        if name == self.clock:
            return [n for n in self.order if n != name]
        out = {e.writer for e in self.edges if e.reader == name}
        out |= {e.reader for e in self.edges if e.writer == name}
        out.discard(name)
        out.discard(self.clock)  # its acknowledgement is /clock
        return sorted(out, key=self._index.__getitem__)

    def inputs(self, name: str, tick: int) -> dict[str, int]:
        return self._remembered("inputs", name, tick, self._inputs)

    def _inputs(self, name: str, tick: int) -> dict[str, int]:
        """What ``name`` must have seen acknowledged before it takes its input of ``tick``:
        a producer before it in plan order must have done ``tick``, one after it
        ``tick - 1`` (within a tick, plan order), each as the last tick <= that it steps
        on. The simulator is the clock: /clock >= t_tick (not in the result)."""
        out: dict[str, int] = {}
        for q in self.producers(name):
            if q == self.clock:
                continue
            t = tick if self._before(q, name) else tick - 1
            if t >= 0:
                _need(out, q, self.last_due(q, t))
        if name == self.clock and tick > 0:
            for q in self.enders:
                if q != name:
                    _need(out, q, self.last_due(q, tick - 1))
        return out

    def outputs(self, name: str, tick: int) -> dict[str, int]:
        return self._remembered("outputs", name, tick, self._outputs)

    def _outputs(self, name: str, tick: int) -> dict[str, int]:
        """What ``name`` must have seen acknowledged (as done) before it publishes at
        ``tick``: a reader before it in plan order has done ``tick`` (within a tick it
        steps first, so it must not find the sample of ``tick`` in its input); the
        simulator is at most ``lead`` ticks ahead of anyone."""
        out: dict[str, int] = {}
        for e in self.edges:
            if e.writer == name and e.reader != name and not self._before(name, e.reader):
                _need(out, e.reader, self.last_due(e.reader, tick))
        if name == self.clock:
            for q in self.order[1:]:
                if tick - self.lead >= 0:
                    _need(out, q, tick - self.lead)
        return out

    def holds(self, name: str, tick: int) -> dict[str, int]:
        return self._remembered("holds", name, tick, self._holds)

    def _holds(self, name: str, tick: int) -> dict[str, int]:
        """What ``name`` must have seen acknowledged as *taken* before it publishes at
        ``tick`` (peer -> the least tick through which it took its input): no reader of
        its topics may lose a sample to its DDS history depth (the bounded lead)."""
        out: dict[str, int] = {}
        for e in self.edges:
            if e.writer != name or e.reader == name or e.depth is None:
                continue
            # A reader that took its input through tick a holds every sample of this
            # writer up to tick a (a - 1 for a writer after it); the later ones wait in
            # its DDS history. They are written at the writer's ticks, per_tick each: the
            # reader must have taken all but depth of them.
            keep = e.depth // e.per_tick
            ticks = self._sample_ticks(name, tick, keep + 1)
            if len(ticks) > keep:
                _need(out, e.reader, ticks[keep] + (0 if self._before(name, e.reader) else 1))
        if name != self.clock:
            out.pop(self.clock, None)  # /clock >= t_tick: the simulator took through tick
        return out

    def needs(self, name: str, tick: int) -> dict[str, int]:
        return self._remembered("needs", name, tick, self._needs)

    def _needs(self, name: str, tick: int) -> dict[str, int]:
        """Every acknowledgement ``name`` needs (as done) before it steps ``tick`` (peer ->
        the least tick it must have done); READY for everyone before tick 0 of the
        simulator. ``holds`` says what they must have taken."""
        if name == self.clock and tick == 0:
            return {q: READY for q in self.order[1:]}
        out = self.inputs(name, tick)
        for q, t in self.outputs(name, tick).items():
            _need(out, q, t)
        if name != self.clock:
            # It steps only with /clock >= t_tick, which is all it could need of the
            # simulator (every entry for it is <= tick).
            out.pop(self.clock, None)
        return out

    def progress_stride(self, name: str) -> int:
        """How many ticks ``name`` may let pass between acknowledgements of its progress
        between the ticks it steps on, so that no bound on it waits for one it has not
        sent: half the simulator's lead (the lead asks done >= tick - lead), and one
        less than the fewest writer ticks any of its readers keeps (a writer's ``holds``
        asks it to have taken through ``depth // per_tick`` of the writer's ticks back,
        one more for a writer after it in plan order; a writer that does not step every
        tick keeps more ticks than that). At least 1."""
        keeps = [e.depth // e.per_tick for e in self.edges
                 if e.reader == name and e.writer != name and e.depth is not None]
        return max(1, min([self.lead // 2, *(k - 1 for k in keeps)]))

    def _sample_ticks(self, name: str, tick: int, n: int) -> list[int]:
        """The latest ``n`` ticks <= ``tick`` at which ``name`` steps, newest first."""
        out: list[int] = []
        k = tick
        while k >= 0 and len(out) < n:
            if self.due(name, k):
                out.append(k)
            k -= 1
        return out


def _need(out: dict[str, int], peer: str, tick: int) -> None:
    if tick > out.get(peer, READY - 1):
        out[peer] = tick


@dataclass
class Peer:
    name: str
    reader: Any  # DdsSubscriber
    tick: int | None = None  # last acknowledged tick (None: nothing yet)
    taken: int | None = None  # it took its input through this tick (>= tick)
    changed: float = field(default_factory=time.monotonic)
    dead_at_tick: int | None = None
    final: int | None = None  # it asked the run to end after this tick

    @property
    def alive(self) -> bool:
        return self.dead_at_tick is None


class Lockstep:
    """One process's side of the protocol: it listens to the acknowledgements of the
    processes ``schedule.peers_of(me)`` names, and waits for what ``schedule.needs``
    asks of them before each tick it steps."""

    def __init__(self, transport: DdsTransport, me: str, schedule: Schedule,
                 ack_timeout_s: float, clock_timeout_s: float) -> None:
        self.me, self.schedule, self.base_hz = me, schedule, schedule.base_hz
        self.is_clock = me == schedule.clock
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
        self.peers = {
            n: Peer(n, transport.subscriber(T.lockstep_ack_topic(n), T.CLOCK_MSG, _ACK_QOS,
                                            track_writers=True))
            for n in schedule.peers_of(me)}
        for p in self.peers.values():
            self._waitset.attach(ReadCondition(p.reader.reader, cond))
        if self.is_clock:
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
        self.acked: int | None = None  # this process's last acknowledgement (not the clock)
        self.taken: int | None = None  # it took its input through this tick
        self._taken_sent = READY  # the taken tick of its last acknowledgement
        # Progress between the ticks it steps on is said every this many ticks (progress).
        self._stride = schedule.progress_stride(me)
        self._final_sent = False
        self.clock_stall: tuple[int, float] | None = None  # (tick it stood at, wall s)
        self.waited_s = 0.0  # wall time spent in the waits (the run's report: wait vs work)
        self.blocked_by: dict[str, float] = {}  # peer -> wall s waited for it ("clock")
        self.passes = 0  # waits (wake-ups) so far
        self.sent = 0  # acknowledgements sent so far

    def endpoints(self) -> list[Any]:
        readers = [p.reader for p in self.peers.values()]
        return readers + [r for r in (self._clock_reader, self._end_reader) if r is not None]

    def publish(self, tick: int, final: bool = False) -> None:
        """Acknowledge ``tick`` (the simulator: publish /clock = t_tick); ``final``: and
        ask the run to end after it (module docstring). Nothing is acknowledged after a
        final acknowledgement: it is the last sample of the stream, so nobody misses it.
        Its source timestamp is the time of the tick through which this process has taken
        its input (``self.taken``, at least ``tick``)."""
        if self._final_sent:
            return
        if tick >= 0:
            self.taken = tick if self.taken is None else max(self.taken, tick)
        at = self.taken if tick >= 0 and not self.is_clock else tick
        sec, ns = tick_time(at, self.base_hz)  # type: ignore[arg-type]
        stamp = sec * 1_000_000_000 + ns if tick >= 0 else None
        sec, ns = tick_time(tick, self.base_hz)
        if final:
            if self.is_clock:
                raise ValueError("the simulator ends the run with announce_end")
            sec, ns = final_time(tick, self.base_hz)
            self.end_tick = tick if self.end_tick is None else min(self.end_tick, tick)
            self._final_sent = True
        # stamped (source timestamp) with the tick's own time, as every sample of a node
        self._out.publish(self._clock_cls(clock=self._time_cls(sec=sec, nanosec=ns)), stamp)
        self.acked = tick
        self.sent += 1
        if tick >= 0 and not self.is_clock:
            self._taken_sent = at  # type: ignore[assignment]

    def announce_end(self, tick: int) -> None:
        """The simulator: the run ends after ``tick`` (every other process reads it)."""
        sec, ns = tick_time(tick, self.base_hz)
        self.end_tick = tick
        self._end_out.publish(self._clock_cls(clock=self._time_cls(sec=sec, nanosec=ns)),
                              sec * 1_000_000_000 + ns)

    def end_asked(self) -> int | None:
        """The earliest tick after which a peer asked the run to end (None: none did)."""
        asked = [p.final for p in self.peers.values() if p.final is not None]
        return min(asked) if asked else None

    def seal(self) -> None:
        """Pin every lockstep reader to the writer matched now (``WriterPins.seal``)."""
        for r in self.endpoints():
            self.pins.seal(r.topic, r.matched_handles(), r.writer_guid)

    def _admitted(self, reader: Any, stamps: bool = False) -> list[Any]:
        """The samples of ``reader``'s pinned writer, decoded (``stamps``: each with its
        source timestamp, ns)."""
        taken = reader.take_with_writers(stamps=True)
        if not taken:  # most passes: nothing new on most readers
            return []
        t = float(max(self.clock_tick or 0, 0) / self.base_hz)
        got = [(reader.decode(sample), ts) for sample, h, ts in taken
               if self.pins.admit(reader.topic, h, reader.writers, reader.writer_guid, t)]
        return got if stamps else [msg for msg, _ in got]

    def _take(self) -> None:
        now = time.monotonic()
        for p in self.peers.values():
            for msg, stamp in self._admitted(p.reader, stamps=True):
                tick, final = ack_of(msg.clock.sec, msg.clock.nanosec, self.base_hz)
                if p.tick is None or tick > p.tick:
                    p.tick, p.changed = tick, now
                # the source timestamp: the tick through which it took its input (never
                # less than the tick acknowledged; "ready" carries none)
                taken = tick if tick < 0 else max(tick, tick_of(
                    stamp // 1_000_000_000, stamp % 1_000_000_000, self.base_hz))
                if p.taken is None or taken > p.taken:
                    p.taken, p.changed = taken, now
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

    def _unmet(self, needs: dict[str, int], holds: dict[str, int] | None = None) -> list[str]:
        """The live peers whose acknowledgement does not cover ``needs`` (done) or
        ``holds`` (taken)."""
        out = []
        for name in {**needs, **(holds or {})}:
            p = self.peers[name]
            if not p.alive:
                continue
            done, taken = needs.get(name), (holds or {}).get(name)
            if ((done is not None and (p.tick is None or p.tick < done))
                    or (taken is not None and (p.taken is None or p.taken < taken))):
                out.append(name)
        return out

    def _met(self, needs: dict[str, int], holds: dict[str, int] | None = None) -> bool:
        return not self._unmet(needs, holds)

    def _drop_silent(self, unmet: list[str], tick: int, timeout_s: float,
                     since: float) -> None:
        """Declare dead every peer in ``unmet`` that was silent for longer than
        ``timeout_s`` (counted from its last acknowledgement, or from ``since``, the start
        of this wait, if later)."""
        now = time.monotonic()
        for name in unmet:
            p = self.peers[name]
            if now - max(p.changed, since) > timeout_s:
                p.dead_at_tick = tick
                # said at once in the process's log (a launched stack has no run report)
                print(f"openral node {self.me}: {p.name} silent for {timeout_s:g} s at tick "
                      f"{tick}: no longer waited for (a fault: OR544)", file=sys.stderr,
                      flush=True)

    def _wait(self) -> None:
        self.passes += 1
        t0 = time.monotonic()
        # Woken by any acknowledgement, /clock or the end: the 50 ms only bound a pass
        # (the silence timeouts are checked once per pass).
        self._waitset.wait(duration(milliseconds=50))
        self.waited_s += time.monotonic() - t0

    def wait_needs(self, tick: int, timeout_s: float | None = None,
                   on_pass: Callable[[], None] | None = None,
                   needs: dict[str, int] | None = None) -> None:
        """Block until every live peer acknowledged what ``schedule.needs(me, tick)`` and
        ``schedule.holds(me, tick)`` ask (or ``needs`` alone); a peer silent for
        ``timeout_s`` (default ``ack_timeout_s``) is dropped. ``on_pass``: run after each
        pass's take (the caller takes its input)."""
        if needs is None:
            want, hold = self.schedule.needs(self.me, tick), self.schedule.holds(self.me, tick)
        else:
            want, hold = needs, {}
        limit = self.ack_timeout_s if timeout_s is None else timeout_s
        since = last = time.monotonic()
        while True:
            now = time.monotonic()
            if now - last > SELF_STALL_S:
                since = now  # this process was stopped itself: peers get a fresh window
            last = now
            self._take()
            if on_pass is not None:
                on_pass()
            if time.monotonic() - now > SELF_STALL_S:
                since = time.monotonic()  # stopped while taking samples: the same
            unmet = self._unmet(want, hold)
            if not unmet:
                return
            self._drop_silent(unmet, tick, limit, since)
            if self._met(want, hold):
                return
            t0 = self.waited_s
            self._wait()
            for name in self._unmet(want, hold):  # whom the time was spent waiting for
                self.blocked_by[name] = self.blocked_by.get(name, 0.0) + self.waited_s - t0

    def wait_peers(self, tick: int, timeout_s: float | None = None) -> None:
        """Block until every live peer covers ``tick`` (its last tick <= ``tick`` it steps
        on): the start (READY) and the end of a run."""
        self.wait_needs(tick, timeout_s, needs={
            n: self.schedule.last_due(n, tick) for n in self.peers})

    def wait_clock(self, tick: int, timeout_s: float | None = None,
                   on_pass: Callable[[], None] | None = None) -> bool:
        """Block until /clock >= t_tick (True), or the clock stopped for
        ``clock_timeout_s``, or the run ended before ``tick`` (False; ``end_tick`` tells
        the two apart). ``on_pass`` as in ``wait_needs``."""
        limit = self.clock_timeout_s if timeout_s is None else timeout_s
        self._clock_changed = changed = last = time.monotonic()
        prev = self.clock_tick
        while True:
            now = time.monotonic()
            if now - last > SELF_STALL_S:  # stopped ourselves: not the clock's silence
                self._clock_changed = changed = now
            last = now
            self._take()
            if on_pass is not None:
                on_pass()
            if time.monotonic() - now > SELF_STALL_S:  # stopped while taking samples
                self._clock_changed = changed = time.monotonic()
            if self.clock_tick != prev:
                gap = time.monotonic() - changed
                # The clock stood still longer than a peer may stay silent: the simulator
                # stalled (or waited that long for someone it then dropped; the run's
                # report tells the two apart by the simulator's dropped peers).
                if (prev is not None and prev >= 0 and gap > self.ack_timeout_s
                        and self.clock_stall is None):
                    self.clock_stall = (prev, round(gap, 3))
                prev, changed = self.clock_tick, time.monotonic()
            if self.end_tick is not None and tick > self.end_tick:
                return False  # the run ends before that tick
            if self.clock_tick is not None and self.clock_tick >= tick:
                return True
            if time.monotonic() - self._clock_changed > limit:
                return False
            t0 = self.waited_s
            self._wait()
            self.blocked_by["clock"] = self.blocked_by.get("clock", 0.0) + self.waited_s - t0

    def progress(self, before: int) -> None:
        """Acknowledge how far this process got while it waits for ``before`` (the next
        tick it steps on): done through the latest tick < ``before``, and taken through
        the latest tick, whose input it has taken: /clock has reached it and every
        producer acknowledged it (``Schedule.inputs``). Call it right after taking input:
        what it took was then in the readers before the acknowledgements it judged by."""
        if self.is_clock or self._final_sent or self.clock_tick is None:
            return
        top = self.clock_tick if self.end_tick is None else min(self.clock_tick,
                                                                self.end_tick)
        low = READY if self.acked is None else self.acked
        for tick in range(top, low, -1):
            if self._met(self.schedule.inputs(self.me, tick)):
                done = min(tick, before - 1)
                if done < 0:
                    return  # before tick 0 there is nothing to say but "ready"
                self.taken = tick if self.taken is None else max(self.taken, tick)
                # Said when someone may be waiting for it. Between the ticks it steps on,
                # only the simulator's lead and its readers' history bounds ask for a
                # process's progress, so every ``_stride`` ticks is enough (within both:
                # Schedule.progress_stride), and at once when every tick before the next
                # one it steps on is done. Each acknowledgement wakes every peer that
                # listens: a 5 Hz process saying every 50 Hz tick woke the simulator four
                # times a tick for nothing. Taken input is said only 2 or more past the
                # tick done (a process that steps every tick would otherwise send two a
                # tick, one nobody waits for: its taken is never what holds anyone up).
                news = done > low and (done >= before - 1 or done - low >= self._stride)
                taken_news = (self.taken - done >= 2
                              and self.taken - self._taken_sent >= self._stride)
                if news or taken_news:
                    self.publish(max(done, low))
                return

    def dead_peers(self) -> dict[str, int]:
        return {p.name: p.dead_at_tick for p in self.peers.values()
                if p.dead_at_tick is not None}
