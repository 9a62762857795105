"""`openral bench dds`: publish -> receive latency over the DDS transport between two
processes, for a 640x480 rgb8 Image and a JointState (figures, not tests).

The sender stamps each message with CLOCK_MONOTONIC (one clock for every process on a
Linux machine) just before ``publish`` (which includes the rosbags -> IdlStruct
conversion); the receiver takes the difference right after ``take`` has decoded it back
into a rosbags message. So the figure is the whole path a component sees, both
conversions, serialisation and the loopback hop. Loopback only, own domain id.
"""

import json
import subprocess
import sys
import time
from typing import Annotated, Any

import numpy as np
import typer

from openral_cfg import topics
from openral_cfg.transport.dds import DdsTransport, lease_domain_id, loopback_config, wait_until

CASES: dict[str, tuple[str, str]] = {
    "image": (topics.image_topic("bench"), topics.IMAGE_MSG),
    "joint_state": (topics.JOINT_STATES, topics.JOINT_STATE_MSG),
}


def _message(store: Any, case: str, stamp_ns: int) -> Any:
    T = store.types["builtin_interfaces/msg/Time"]
    H = store.types["std_msgs/msg/Header"]
    header = H(stamp=T(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000),
               frame_id="bench")
    if case == "image":
        return store.types["sensor_msgs/msg/Image"](
            header=header, height=480, width=640, encoding="rgb8", is_bigendian=0, step=1920,
            data=_IMAGE,
        )
    return store.types["sensor_msgs/msg/JointState"](
        header=header, name=[f"panda_joint{i}" for i in range(1, 10)],
        position=np.linspace(-1, 1, 9), velocity=np.zeros(9), effort=np.zeros(9),
    )


_IMAGE = np.random.default_rng(0).integers(0, 256, 640 * 480 * 3, dtype=np.uint8)


def receive(domain: int, case: str, count: int, timeout_s: float) -> int:
    """The receiving process: prints 'ready', then one JSON list of latencies (ms)."""
    topic, msgtype = CASES[case]
    dds = DdsTransport(domain, config=loopback_config())
    sub = dds.subscriber(topic, msgtype)
    print("ready", flush=True)
    latencies: list[float] = []
    deadline = time.monotonic() + timeout_s
    while len(latencies) < count and time.monotonic() < deadline:
        if not sub.wait(min(0.5, max(0.0, deadline - time.monotonic()))):
            continue
        for msg in sub.take():
            now = time.monotonic_ns()
            sent = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            latencies.append((now - sent) / 1e6)
    print(json.dumps(latencies), flush=True)
    return 0


def measure(case: str, count: int, rate_hz: float, timeout_s: float = 120.0) -> dict[str, Any]:
    topic, msgtype = CASES[case]
    lease = lease_domain_id()
    proc = subprocess.Popen(
        [sys.executable, "-m", "openral_cfg.bench.dds", str(lease.domain_id), case, str(count),
         str(timeout_s)],
        stdout=subprocess.PIPE, text=True,
    )
    try:
        assert proc.stdout is not None
        if proc.stdout.readline().strip() != "ready":
            raise RuntimeError("the receiving process did not start")
        dds = DdsTransport(lease.domain_id, config=loopback_config())
        pub = dds.publisher(topic, msgtype)
        if not wait_until(lambda: pub.matched() > 0, 20):
            raise RuntimeError("the receiver did not match within 20 s")
        time.sleep(0.2)  # let the reader side finish matching too
        store = dds.types.store
        period = 1.0 / rate_hz
        start = time.monotonic()
        for i in range(count + 20):  # a few spare: best effort may drop one
            pub.publish(_message(store, case, time.monotonic_ns()))
            time.sleep(max(0.0, start + (i + 1) * period - time.monotonic()))
            if proc.poll() is not None:
                break
        out, _ = proc.communicate(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        lease.release()
    values = np.array(json.loads(out.strip().splitlines()[-1]))
    return {
        "case": case, "messages": int(values.size), "rate_hz": rate_hz,
        "p50_ms": float(np.percentile(values, 50)), "p99_ms": float(np.percentile(values, 99)),
        "max_ms": float(values.max()),
    }


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("dds")
    def bench_dds(
        count: Annotated[int, typer.Option("--count", min=20)] = 500,
        as_json: Annotated[bool, typer.Option("--json")] = False,
    ) -> None:
        """Publish -> receive latency between two processes over DDS (loopback)."""
        results = [measure("image", count, 30.0), measure("joint_state", count, 100.0)]
        if as_json:
            typer.echo(json.dumps(results, indent=2, sort_keys=True))
            return
        for r in results:
            typer.echo(f"{r['case']:<11} {r['messages']} msgs at {r['rate_hz']:.0f} Hz: "
                       f"p50 {r['p50_ms']:.3f} ms  p99 {r['p99_ms']:.3f} ms  "
                       f"max {r['max_ms']:.3f} ms")


if __name__ == "__main__":
    sys.exit(receive(int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), float(sys.argv[4])))
