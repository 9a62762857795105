"""The bus of one `openral node` process, over Cyclone DDS: the same interface as the
in-process ``runtime.bus.Bus``, so ``runtime.ports.Ports`` (and every component) runs on
it unchanged.

- ``publish``: the in-process message is converted to its ROS 2 type by ``runtime.wire``
  (the exact mapping the in-process run is tested against) and written on ``rt/<topic>``.
- ``subscribe``: a local queue (or callback), fed by ``pump()`` from one DDS reader per
  topic; ``pump`` decodes each sample with rosbags and ``wire.decode``. Components see
  only what ``pump`` delivered, so a process decides when input arrives (the lockstep
  loop pumps once before each tick). Delivery is through DDS even between two components
  of one process (Cyclone hands a participant's own samples to its readers), so there is
  no second, in-process path to keep consistent.
- ``has_subscribers``: a DDS writer with a matched reader that is not a recorder (the
  sensor bridge renders only what someone reads, as in-process; a recorder observes like
  an in-process tap, ``dds.RECORDER_USERDATA``).
- source timestamps: with ``clock`` set (``openral node`` sets the sim time of the tick
  being stepped), every sample is written with that time as its DDS source timestamp: a
  recorder's log time is then the in-process recorder's, whatever the wire's delays.

Single writer: every plan topic except /tf and /tf_static has exactly one publisher
(the compiler's OR409/OR410). Its reader pins the first writer that matched it and checks
the writer of every sample it takes (``transport/pinning.py``): a sample from any other
writer is dropped undecoded, the topic is held from then on, and ``foreign_writers``
lists each such writer for the run's report (OR547, exit 3). For the simulator's command
topic that means it applies commands from the kernel only, and holds its last target
once anyone else has written there (HZ-013).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from openral_cfg import topics as T
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.msgs.convert import time_ns
from openral_cfg.runtime.bus import PublishedLog, Subscription
from openral_cfg.transport.dds import DdsPublisher, DdsSubscriber, DdsTransport
from openral_cfg.transport.pinning import WriterPins
from openral_cfg.wire import convert as wire

# /tf and /tf_static may have any writer (tf2): what one stamps in the future is kept, but
# not without bound.
PENDING_MULTI = 4096


class DdsBus(PublishedLog):
    def __init__(self, transport: DdsTransport, plan: RuntimePlan) -> None:
        super().__init__()
        self.transport = transport
        self._types = {t.name: t.msg_type for t in plan.topics}
        self._wire = wire.wire_context(plan)
        self._writers: dict[str, DdsPublisher] = {}
        self._readers: dict[str, DdsSubscriber] = {}
        self._subs: dict[str, list[Subscription]] = {}
        self._received: dict[str, int] = {}
        self.pins = WriterPins()
        self._static: dict[str, Any] = {}  # child frame -> its /tf_static transform
        self.clock: Callable[[], float] | None = None  # sim time of the tick, for stamps
        # Taken from DDS, not yet delivered: (source timestamp ns, sample) per topic, oldest
        # first. A writer may be ahead of this process (lockstep.py): its samples of later
        # ticks wait here until this process steps those ticks.
        self._pending: dict[str, deque[tuple[int, Any]]] = {}
        # topic -> how many samples this process may write on it in one tick (the lockstep's
        # bound: Schedule's edges); None: unchecked
        self.per_tick: dict[str, int] | None = None
        self._written: dict[str, int] = {}  # this tick's samples per topic

    def _type(self, topic: str) -> str:
        try:
            return self._types[topic]
        except KeyError:
            raise KeyError(f"{topic} is not a topic of this plan") from None

    # -- the Bus interface ----------------------------------------------------------------
    def subscribe(self, topic: str, owner: str,
                  callback: Callable[[Any], None] | None = None) -> Subscription:
        sub = Subscription(topic, owner, callback)
        if topic not in self._readers:
            self._readers[topic] = self.transport.subscriber(
                topic, self._type(topic),
                track_writers=topic not in T.MULTI_PUBLISHER_TOPICS)
        self._subs.setdefault(topic, []).append(sub)
        return sub

    def publish(self, topic: str, msg: Any) -> None:
        writer = self._writers.get(topic)
        if writer is None:
            writer = self._writers[topic] = self.transport.publisher(topic, self._type(topic))
        sent = msg
        if topic == T.TF_STATIC:
            # /tf_static keeps one sample per writer (transient local, depth 1), and one
            # process has one writer: like tf2's static broadcaster, send every static
            # transform this process has broadcast so far, not just the newest ones.
            for ts in msg.transforms:
                self._static[ts.child] = ts
            sent = replace(msg, transforms=tuple(self._static[c] for c in sorted(self._static)))
        msg_type, ros = wire.encode(sent, self._wire.of(topic))
        if msg_type != writer.msgtype:
            raise TypeError(f"{topic} carries {writer.msgtype}, not {msg_type}")
        stamp = None if self.clock is None else time_ns(self.clock())
        self._count_written(topic)
        writer.publish(ros, stamp)
        self._published(topic, msg)

    def new_tick(self) -> None:
        """A tick begins: count what this process writes in it afresh (``per_tick``)."""
        self._written = {}

    def _count_written(self, topic: str) -> None:
        """The lockstep's bound on what its readers hold assumes at most ``per_tick``
        samples of a topic a tick from this process: more is refused (the component
        faults) rather than overwriting a sample some reader has not taken."""
        if self.per_tick is None or topic not in self.per_tick:
            return
        n = self._written[topic] = self._written.get(topic, 0) + 1
        if n > self.per_tick[topic]:
            raise RuntimeError(f"{topic}: sample {n} in one tick (the lockstep allows "
                               f"{self.per_tick[topic]} from this process: "
                               "transport/lockstep.py)")

    def has_subscribers(self, topic: str) -> bool:
        writer = self._writers.get(topic)
        if writer is None:  # opened lazily: make it now so it can match readers
            writer = self._writers[topic] = self.transport.publisher(topic, self._type(topic))
        return writer.consumers() > 0

    # -- DDS side ---------------------------------------------------------------------
    def open_writer(self, topic: str) -> None:
        """Create the writer of ``topic`` now (ports open publishers lazily on publish;
        a writer must exist before the run starts so readers can match it)."""
        if topic not in self._writers:
            self._writers[topic] = self.transport.publisher(topic, self._type(topic))

    def seal(self) -> None:
        """Pin every single-publisher topic to the writer matched now (the run starts:
        every reader has matched its plan writer); see ``WriterPins.seal``."""
        for topic, reader in self._readers.items():
            if topic not in T.MULTI_PUBLISHER_TOPICS:
                matched = reader.matched_handles()
                # match order first; list() copies at once (the listener may add meanwhile)
                order = {h: i for i, h in enumerate(list(reader.writers))}
                matched.sort(key=lambda h: (order.get(h, len(order)), h))
                self.pins.seal(topic, matched, reader.writer_guid)

    def readers(self) -> list[DdsSubscriber]:
        return list(self._readers.values())

    def take(self, t: float = 0.0) -> int:
        """Move every sample waiting on every reader into this bus's own queue (nothing is
        delivered; the DDS history is then free again); returns how many. Samples from a
        writer other than a single-publisher topic's pinned one are dropped here.
        ``t``: the sim time now, for the report of a foreign writer."""
        taken = 0
        for topic, reader in self._readers.items():
            got = []
            while True:
                more = reader.take_with_writers(256, stamps=True)
                got += more
                if len(more) < 256:
                    break
            if not got:
                continue
            if topic not in T.MULTI_PUBLISHER_TOPICS:
                got = [(x, h, ts) for x, h, ts in got
                       if self.pins.admit(topic, h, reader.writers, reader.writer_guid, t)]
            queue = self._pending.setdefault(topic, deque(
                maxlen=PENDING_MULTI if topic in T.MULTI_PUBLISHER_TOPICS else None))
            queue.extend((ts, sample) for sample, _, ts in got)
            taken += len(got)
        return taken

    def pump(self, t: float = 0.0, upto: float | None = None) -> int:
        """Take (``take``), then deliver every sample stamped at or before sim time
        ``upto`` (None: every sample) to the local subscriptions, oldest first per topic;
        returns how many were delivered. Later ones stay queued for a later pump."""
        self.take(t)
        limit = None if upto is None else time_ns(upto)
        delivered = 0
        for topic, reader in self._readers.items():  # subscription order, as before
            queue = self._pending.get(topic)
            if not queue:
                continue
            ctx = self._wire.of(topic)
            # in arrival order; one writer's stamps never go back, so for a single
            # writer this is a prefix (on /tf, another writer's later samples stay too)
            due = [x for x in queue if limit is None or x[0] <= limit]
            if len(due) == len(queue):
                queue.clear()
            else:
                later = [x for x in queue if x[0] > limit]  # type: ignore[operator]
                queue.clear()
                queue.extend(later)
            for _, sample in due:
                msg = wire.decode(reader.msgtype, reader.decode(sample), ctx)
                self._latest[topic] = msg
                self._received[topic] = self._received.get(topic, 0) + 1
                for sub in self._subs.get(topic, ()):
                    sub._push(msg)
                delivered += 1
        return delivered

    @property
    def foreign_writers(self) -> list[dict[str, object]]:
        """Every writer outside the plan seen on a single-publisher topic (report form)."""
        return self.pins.report()

    @property
    def published(self) -> dict[str, int]:
        return dict(self._counts)

    @property
    def received(self) -> dict[str, int]:
        return dict(self._received)
