"""Print the depth geometry's size and axis errors per kitchen object (issue 17 part 3).

    MUJOCO_GL=egl python tests/sim/geometry_table.py [seconds]

The same runs as test_object_sizes.py: the kitchen, and a copy with the bottle lying
at 60 degrees, each for ``seconds`` of sim time (default 3) from the start pose."""

from __future__ import annotations

import math
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

from conftest import start_harness  # noqa: E402
from test_object_sizes import LYING_YAW, lying_bottle_scenes, table  # noqa: E402
from test_perception import ROBOTS, SCENES, lift_plan  # noqa: E402


def main(seconds: float) -> None:
    print("| object | size est. (cm) | truth (cm) | error (cm) | axis est. | axis error |")
    print("|---|---|---|---|---|---|")
    runs = [("", SCENES, None),
            ("bottle lying", lying_bottle_scenes(Path(tempfile.mkdtemp())),
             {"bottle": LYING_YAW})]
    for tag, scenes, yaws in runs:
        h = start_harness(lift_plan(), ROBOTS, scenes)
        result = h.executor.run(seconds)
        assert result.ok, result.fault
        for label, (err, axis, truth, obj) in sorted(table(h, yaws).items()):
            if tag and label != "bottle":
                continue
            name = tag or label
            round_ = abs(truth[0] - truth[1]) < 1e-3  # no axis to find
            axis_err = "n/a (round)" if round_ else f"{axis:.1f} deg"
            fmt = " x ".join
            print(f"| {name} | {fmt(f'{v * 100:.1f}' for v in obj.extent)} | "
                  f"{fmt(f'{v * 100:.1f}' for v in truth)} | "
                  f"{fmt(f'{v * 100:+.1f}' for v in err)} | "
                  f"{math.degrees(obj.yaw):.1f} deg | {axis_err} |")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 3.0)
