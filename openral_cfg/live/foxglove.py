"""``openral run ... --foxglove [HOST:]PORT``: the in-process run, live, to Foxglove.

A Foxglove WebSocket server (the ``foxglove-sdk`` package: ``foxglove.start_server``, one
channel per topic with its ``ros2msg`` schema and ``cdr`` messages) fed by a bus tap. What
it streams is exactly what ``--record`` writes into a bag, converted by the same code
(``wire.record.RosStream``: every plan topic in its declared ROS 2 type, ``/clock``,
CameraInfo, the voxel / object / detection markers), so a layout made for the bag
(``docs/foxglove/openral-run.json``) opens the live view too. Sim time goes out with the
``time`` capability (the protocol's Time message, once per base tick), and every message's
log time is the sim time of the tick that published it, as in the bag.

Two processes, as for ``--record``: the run's, with the tap (``LiveView``), and a viewer
process (``_Viewer``, forked before any component is built, at nice 5) that holds the
server, converts, serialises and sends. The run never waits for a viewer:
- the tap, inside ``Bus.publish``, reads one shared byte per topic that the viewer
  process sets while a client subscribes to it (or to a marker made from it), and only
  then queues a reference; bus messages are immutable once published (the octree's live
  tree is snapshotted first, as the recorder does). With no client nothing is queued;
- a sender thread pickles the queued messages down a pipe; the queue is bounded and drops
  its oldest entry when full, so a slow viewer process only loses messages;
- the conversion runs in the viewer process, not under the run's GIL, and the SDK drops
  a slow client's oldest data (``message_backlog_size``), never blocking a caller.
Because the viewer only reads, the in-process run's results are those of a run without
``--foxglove`` (``tests/sim/test_foxglove.py`` compares the reports).

``/tf_static`` is transient local on the bus; the WebSocket has no latching, so each new
subscription to it gets the static transforms sent so far again (a viewer that connects
mid-run still sees the camera frames); so do the kernel's last status (published when it
changes) and an E-stop's status message.

The server listens on 127.0.0.1 unless the user names another interface; it has no
authentication, so anyone who can reach the port can watch the run (not steer it: the
server advertises no client-publish, parameter or service capability).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import pickle
import socket
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

# Imported here, in the run's process, before the fork: importing starts no thread (the
# server's runtime starts in the viewer process), and the child then imports nothing.
import foxglove
from foxglove.websocket import Capability

from openral_cfg import msgs
from openral_cfg import topics as T
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.contracts import messages as m
from openral_cfg.msgs import convert as cv
from openral_cfg.runtime.bus import LATCH_DEPTH
from openral_cfg.wire import convert as wire
from openral_cfg.wire.record import RosStream, select_topics

INBOX_MAX = 512  # queued bus messages; beyond this the oldest is dropped (never blocks)
FLUSH_S = 2.0  # at the end, how long the viewer may take to send what is still queued
START_S = 30.0  # the viewer process binds its port within this, or OR511
# Per client, data messages the SDK buffers before dropping the oldest (its default 1024
# would be ~250 MB of camera frames for a stalled viewer).
CLIENT_BACKLOG = 256
_REPLAY_STATIC = "__replay_tf_static__"
_REPLAY_STATUS = "__replay_status__"
_REPLAY_LAST = "__replay_last__"
_END = "__end__"


class LiveViewError(RuntimeError):
    """The server could not start (OR511): the address is taken, or not this host's."""


@dataclass
class LiveStats:
    """What the live view did, for one line on stderr (never in the report)."""

    url: str
    sent: Counter[str] = field(default_factory=Counter)
    dropped: int = 0
    subscriptions: int = 0  # subscriptions made over the whole run
    errors: int = 0
    first_error: str = ""

    def error(self, text: str) -> None:
        self.errors += 1
        self.first_error = self.first_error or text

    def summary(self) -> str:
        total = sum(self.sent.values())
        line = (f"live view {self.url}: {total} message{'s' * (total != 1)} sent on "
                f"{len(self.sent)} topic{'s' * (len(self.sent) != 1)}, "
                f"{self.subscriptions} subscription{'s' * (self.subscriptions != 1)}")
        if self.dropped:
            line += f", {self.dropped} queued message(s) dropped (the viewer fell behind)"
        if self.errors:
            line += f"; {self.errors} error(s), first: {self.first_error}"
        return line


def _outputs(plan: RuntimePlan) -> tuple[RosStream, list[str]]:
    stream = RosStream(plan, select_topics(plan))
    return stream, sorted(stream.outputs())


# -- the run's process ------------------------------------------------------------------

class LiveView:
    """The bus tap of ``--foxglove``; ``tick(t)`` after each base tick, ``close()`` once.
    Raises LiveViewError when the viewer process cannot serve HOST:PORT."""

    def __init__(self, plan: RuntimePlan, host: str, port: int,
                 clock: Callable[[], float]) -> None:
        from openral_cfg.live.address import url

        self._clock = clock  # () -> sim time of the tick being run
        stream, names = _outputs(plan)
        index = {t: i for i, t in enumerate(names)}
        # Per bus topic, the output channels a message on it feeds (its own, its markers').
        self._feeds = {t: tuple(index[o] for o in (t, *stream.derived(t)) if o in index)
                       for t in names}
        self.stats = LiveStats(url=url(host, port))
        # fork where there is one: made before any component (no GL context, no MuJoCo
        # state), and the child needs no second import of numpy, pydantic and rosbags.
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        # One byte per output topic (1 while a client subscribes) and a last one for "any
        # subscription at all": written by the viewer process, read by the tap.
        self._flags = ctx.Array("b", len(names) + 1, lock=False)
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_viewer_main, name="openral-foxglove", daemon=True,
                                 args=(child, plan.model_dump_json(), host, port, names,
                                       self._flags, self.stats.url))
        self._proc.start()
        child.close()
        status, detail = self._reply(START_S)
        if status != "ready":
            self._stop_process()
            raise LiveViewError(f"cannot serve {self.stats.url}: {detail}")
        self._closed = False
        self._outbox: deque[Any] = deque(maxlen=INBOX_MAX)
        self._wake = threading.Event()
        self._sender = threading.Thread(target=self._pump, name="openral-foxglove-send",
                                        daemon=True)
        self._sender.start()

    def __call__(self, topic: str, msg: Any) -> None:
        """Bus tap: runs synchronously inside ``publish``; only hands the message on."""
        flags = self._flags
        if topic == "/tf_static":
            pass  # always: the viewer keeps them for clients that come later
        elif topic == "/tf":
            if not flags[-1]:
                return
        elif isinstance(msg, m.KernelStatus):
            pass  # always (the kernel publishes it when it changes): a later client sees it
        elif not any(flags[i] for i in self._feeds.get(topic, ())):
            return
        if isinstance(msg, m.OctreeHandle):  # the tree is live: snapshot it now
            msg = replace(msg, tree=wire.octree_snapshot(msg.tree))
        self._push((topic, msg, float(self._clock())))

    def tick(self, t: float) -> None:
        """After each base tick: the sim clock (Time message and /clock)."""
        if self._flags[-1]:
            self._push((T.CLOCK, None, t))

    def _push(self, item: Any) -> None:
        if len(self._outbox) == INBOX_MAX:
            self.stats.dropped += 1
        self._outbox.append(item)
        self._wake.set()

    def _pump(self) -> None:
        # Pickling here, not in the tap: the run's thread only queues a reference, and
        # this thread works while the run is in MuJoCo or numpy with the GIL released.
        while True:
            self._wake.clear()
            while self._outbox:
                item = self._outbox.popleft()
                try:
                    self._conn.send_bytes(pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL))
                except (OSError, ValueError):  # the viewer process is gone; close() says so
                    return
                if item == _END:
                    return
            self._wake.wait(0.1)

    def _reply(self, timeout: float) -> tuple[str, Any]:
        try:
            if self._conn.poll(timeout):
                return self._conn.recv()
            return "error", f"the viewer process did not answer within {timeout:.0f} s"
        except (EOFError, OSError):
            return "error", "the viewer process ended unexpectedly"

    def _stop_process(self) -> None:
        self._proc.join(timeout=2.0)
        if self._proc.is_alive():
            self._proc.kill()  # our own child, by its handle
            self._proc.join(timeout=2.0)
        self._conn.close()

    def close(self) -> LiveStats:
        """Let the viewer send what is queued (at most FLUSH_S), then stop its server."""
        if self._closed:
            return self.stats
        self._closed = True
        self._push(_END)
        self._sender.join(timeout=FLUSH_S + 5.0)
        status, detail = self._reply(FLUSH_S + 5.0)
        if status == "ok":
            detail.dropped += self.stats.dropped
            self.stats = detail
        else:
            self.stats.error(str(detail))
        self._stop_process()
        return self.stats


# -- the viewer process -----------------------------------------------------------------

def _viewer_main(conn: Any, plan_json: str, host: str, port: int, names: list[str],
                 flags: Any, shown: str) -> None:
    """Serve HOST:PORT; answer ("ready", None) or ("error", text), then convert what the
    run sends until _END, and answer ("ok", LiveStats)."""
    # Lower priority than the run: on a busy machine the view lags, not the simulation.
    with contextlib.suppress(OSError, AttributeError):
        os.nice(5)
    try:
        _check_bind(host, port)
    except OSError as exc:
        conn.send(("error", exc.strerror or str(exc)))
        return
    # Ready once the address is known to be ours: the schemas and channels (rosbags'
    # typestore, ~0.1-0.5 s) are built while the run builds, not before it.
    conn.send(("ready", None))
    try:
        viewer = _Viewer(RuntimePlan.model_validate_json(plan_json), host, port, names,
                         flags, shown)
    except BaseException as exc:  # said at the end of the run; the run goes on
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    reader = threading.Thread(target=viewer.read, args=(conn,), daemon=True)
    reader.start()
    viewer.work()
    with contextlib.suppress(OSError):
        conn.send(("ok", viewer.stats))


def _check_bind(host: str, port: int) -> None:
    """Raise OSError unless HOST:PORT can be listened on (as the SDK's server binds:
    the first address of HOST that binds, with SO_REUSEADDR)."""
    error: OSError | None = None
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise OSError(f"{host!r} does not resolve ({exc.strerror})") from None
    for family, kind, proto, _, address in infos:
        with socket.socket(family, kind, proto) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind(address)
                return
            except OSError as exc:
                error = exc
    raise error or OSError(f"{host!r} has no address")


class _Viewer:
    """The server and the conversion, in the viewer process."""

    def __init__(self, plan: RuntimePlan, host: str, port: int, names: list[str],
                 flags: Any, shown: str) -> None:
        self._names = names
        self._index = {t: i for i, t in enumerate(names)}
        self._flags = flags
        self._counts = [0] * len(names)
        self._lock = threading.Lock()  # the SDK calls back on its own threads
        self._clients: set[int] = set()
        self.stats = LiveStats(url=shown)
        self._ctx = foxglove.Context()
        self._stream, _ = _outputs(plan)
        self._channels: dict[str, Any] = {}
        self._static: deque[Any] = deque(maxlen=LATCH_DEPTH)  # for late subscribers
        # The kernel status is published when it changes: the last one, for the same.
        self._last: dict[str, tuple[Any, float]] = {}
        self._inbox: deque[Any] = deque()  # bounded by the run's outbox and the pipe
        self._wake = threading.Event()
        self._flush_until = 0.0  # set when the run says it ended
        self._estop_text: str | None = None
        # Every channel before the server starts: with SDK 0.30 a channel created while
        # a client is connected, by a thread that keeps the GIL, can miss that client's
        # subscription ("attempted to subscribe to unknown channel").
        self._advertise()
        try:
            self._server = foxglove.start_server(
                name=f"openral run: {plan.robot.name}", host=host, port=port,
                capabilities=[Capability.Time], server_listener=self,
                message_backlog_size=CLIENT_BACKLOG, context=self._ctx)
        except RuntimeError as exc:  # FoxgloveError: taken since the check
            raise LiveViewError(str(exc)) from None

    def _advertise(self) -> None:
        """One channel per output topic, with its full ``ros2msg`` schema (the text
        rosbag2 writes into MCAP); rosbags' typestore is built here, while the run builds."""
        outputs = self._stream.outputs()
        for topic in self._names:
            msg_type = outputs[topic][0]
            self._channels[topic] = foxglove.Channel(
                topic, schema=foxglove.Schema(name=msg_type, encoding="ros2msg",
                                              data=msgs.msgdef(msg_type).encode()),
                message_encoding="cdr", context=self._ctx)

    # -- server listener (the SDK's threads) ------------------------------------------
    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._subscribed(channel.topic, +1, client.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self._subscribed(channel.topic, -1, client.id)

    def _subscribed(self, topic: str, delta: int, client: int) -> None:
        i = self._index.get(topic)
        if i is None:
            return
        with self._lock:
            self._counts[i] = max(self._counts[i] + delta, 0)
            self._flags[i] = 1 if self._counts[i] else 0
            self._flags[len(self._names)] = 1 if any(self._counts) else 0
            first = delta > 0 and client not in self._clients
            if delta > 0:
                self.stats.subscriptions += 1
                self._clients.add(client)
        if first:
            self._push((_REPLAY_STATUS, None, 0.0))
        if delta > 0 and topic == "/tf_static":
            self._push((_REPLAY_STATIC, None, 0.0))
        elif delta > 0:
            self._push((_REPLAY_LAST, topic, 0.0))

    # -- reading and working ----------------------------------------------------------
    def _push(self, item: Any) -> None:
        self._inbox.append(item)
        self._wake.set()

    def read(self, conn: Any) -> None:
        """The reader thread: the pipe into the inbox, until _END (or the run is gone)."""
        while True:
            try:
                item = pickle.loads(conn.recv_bytes())
            except (EOFError, OSError):
                item = _END
            if item == _END:  # what is still queued gets FLUSH_S more, then is dropped
                self._flush_until = time.monotonic() + FLUSH_S
            self._push(item)
            if item == _END:
                return

    def work(self) -> None:
        while True:
            self._wake.clear()
            while self._inbox:
                item = self._inbox.popleft()
                if item == _END:
                    self._finish()
                    return
                if self._flush_until and time.monotonic() > self._flush_until:
                    self.stats.dropped += 1
                    continue
                self._handle(*item)
            self._wake.wait(0.1)

    def _finish(self) -> None:
        self._server.stop()
        for ch in self._channels.values():
            ch.close()

    def _wanted(self, topic: str) -> bool:
        ch = self._channels.get(topic)
        return ch is not None and ch.has_sinks()

    def _handle(self, topic: str, msg: Any, now: float) -> None:
        try:
            if topic == _REPLAY_STATIC:
                # The subscription is live once the callback returned; these go to every
                # /tf_static subscriber (a repeat of a static transform is harmless).
                for static in list(self._static):
                    self._send(self._stream.convert("/tf_static", static, static.stamp,
                                                    self._wanted), static.stamp)
                return
            if topic == _REPLAY_STATUS:
                self._publish_status()
                return
            if topic == _REPLAY_LAST:  # msg is the topic a client just subscribed to
                if msg in self._last:
                    last, at = self._last[msg]
                    self._send(self._stream.convert(msg, last, at, self._wanted), at)
                return
            if topic == "/tf_static":
                self._static.append(msg)
            if topic == T.CLOCK:
                self._server.broadcast_time(cv.time_ns(now))
            self._send(self._stream.convert(topic, msg, now, self._wanted), now)
            if isinstance(msg, m.KernelStatus):
                self._last[topic] = (msg, now)
                self._kernel_status(msg)
        except Exception as exc:  # never into the run: count it, say it at the end
            self.stats.error(f"{topic}: {type(exc).__name__}: {exc}")

    def _send(self, outputs: Any, now: float) -> None:
        for out_topic, msg_type, ros, _qos in outputs:
            self._channels[out_topic].log(msgs.serialize(ros, msg_type),
                                          log_time=cv.time_ns(now))
            self.stats.sent[out_topic] += 1

    def _kernel_status(self, status: m.KernelStatus) -> None:
        """An E-stop or refusal also shows in Foxglove's problems list (the protocol's
        status message) with the kernel's own words: at once, and to each client that
        connects later (the protocol does not latch it)."""
        if status.state in ("estop", "refused") and self._estop_text is None:
            self._estop_text = (f"safety kernel {status.state} at step {status.step} "
                                f"(t = {status.stamp:.2f} s): {status.kind}; {status.detail}")
            self._publish_status()

    def _publish_status(self) -> None:
        if self._estop_text is not None:
            with contextlib.suppress(Exception):
                self._server.publish_status(self._estop_text, foxglove.StatusLevel.Error,
                                            id="openral-kernel")
