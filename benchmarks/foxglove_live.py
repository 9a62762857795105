"""What `--foxglove` costs: the README main run (4 s sim) as a user runs it.

    MUJOCO_GL=egl nice -n 5 python benchmarks/foxglove_live.py [REPEATS]

Three ways, in alternation (load drift on a shared machine hits all alike), each a whole
`openral run` process; one untimed warm-up round first:
- plain: no --foxglove;
- live, no client: --foxglove on a free loopback port, nobody connects;
- live + layout: the test suite's own WebSocket client (tests/sim/test_foxglove.py)
  connects while the run builds and subscribes to what the layout
  docs/foxglove/openral-run.json shows (its panels' topics, /tf and /tf_static);
- live + everything: the same client subscribed to every channel advertised (the octree
  and voxel grid too, which Foxglove cannot draw: the most a viewer can cost).
Figures per way, medians: the process's wall time (what a user waits), its CPU time
(user + system: less sensitive than wall time to what else a shared machine runs), the
report's `timing.wall_s` (stepping only), and for the client the messages it received.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "sim"))

from test_foxglove import Client, free_port  # noqa: E402

COMMAND = ["openral", "run", "--robot", "panda_mobile", "--enable-octomap",
           "--no-enable-octomap-kernel-check", "--enable-object-detector", "--recall", "mug",
           "--format", "json"]


def layout_topics() -> tuple[str, ...]:
    """The topics the layout's panels show (visible ones), plus TF."""
    layout = json.loads((ROOT / "docs" / "foxglove" / "openral-run.json").read_text())
    topics = {"/tf", "/tf_static"}
    for panel in layout["configById"].values():
        image = panel.get("imageMode", {})
        topics |= {image[k] for k in ("imageTopic", "calibrationTopic") if k in image}
        topics |= {t for t, a in image.get("annotations", {}).items() if a.get("visible")}
        topics |= {t for t, c in panel.get("topics", {}).items() if c.get("visible")}
        if "topicPath" in panel:
            topics.add(panel["topicPath"].split(".")[0])
    return tuple(sorted(topics))


def _cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def once(way: str) -> tuple[float, float, float, int]:
    args, client = list(COMMAND), None
    if way != "plain":
        port = free_port()
        args += ["--foxglove", str(port)]
        if way == "live + layout":
            client = Client(port, layout_topics())
        elif way == "live + everything":
            client = Client(port, None)  # every channel
        if client is not None:
            client.start()
    t0, c0 = time.perf_counter(), _cpu()
    done = subprocess.run(args, capture_output=True, text=True, check=True, cwd=ROOT)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    received = 0
    if client is not None:
        client.join(timeout=30)
        received = len(client.data)
    return wall, cpu, json.loads(done.stdout)["timing"]["wall_s"], received


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    ways = ("plain", "live, no client", "live + layout", "live + everything")
    runs: dict[str, list[tuple[float, float, float, int]]] = {w: [] for w in ways}
    for i in range(repeats + 1):
        for way in ways:
            result = once(way)
            if i:
                runs[way].append(result)
    print(f"{' '.join(COMMAND)} [--foxglove PORT]; medians of {repeats} runs each; "
          f"{os.cpu_count()} cpus, load {os.getloadavg()}")
    base_wall, base_cpu = (statistics.median(r[i] for r in runs["plain"]) for i in (0, 1))
    for way in ways:
        wall, cpu, step, got = (statistics.median(r[i] for r in runs[way]) for i in range(4))
        print(f"{way:17s} wall {wall:6.2f} s ({wall / base_wall - 1:+6.1%})  cpu {cpu:5.2f} s "
              f"({cpu / base_cpu - 1:+6.1%})  stepping {step:5.2f} s"
              + (f"  client received {got:.0f} messages" if got else ""))


if __name__ == "__main__":
    main()
