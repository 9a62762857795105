#!/usr/bin/env python3
"""Mutation testing of the safety kernel's decision, the posture and the grab referee
(issue 22), with mutmut 3.x.

    nice -n 5 python benchmarks/mutation.py            # the full run (all of TARGETS)
    nice -n 5 python benchmarks/mutation.py --fast     # CI subset: safety/decide + safety/posture
    python benchmarks/mutation.py --jobs 2 --keep DIR  # keep the work folder to inspect

Needs the ``mutation`` extra (``pip install -e '.[mutation]'``). The run happens in a
copy of the tracked files (``git ls-files``) in a temporary folder, never in the
checkout: mutmut writes its ``mutants/`` tree and its config there. Only the test files
listed beside each mutated file run, and mutmut runs, per mutant, only those of them that
execute the mutated function.

Every surviving mutant must be listed in ``EQUIVALENT`` with a one-line reason why no
test can tell it from the original (or, for the grab referee only, in ``OPEN``: not
equivalent, no test yet, why); any other survivor makes the script exit 1. The goal for
the kernel decision and posture is no survivor outside EQUIVALENT. Mutant
names carry a per-function counter, so an edit of a mutated function renumbers its
mutants: re-run, and re-check the list.

THE ONE PLACE where the mutated paths and their tests are named: ``TARGETS``. When files
move (issue 19's restructuring), edit only this table (and the names in EQUIVALENT).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# mutated file -> the unit tests that judge it (no sim tests: they are slow and add nothing
# the unit tests of these pure functions cannot see).
TARGETS: dict[str, tuple[str, ...]] = {
    "openral_cfg/safety/decide.py": (
        "tests/unit/test_kernel_core.py",
        "tests/unit/test_kernel_edges.py",
        "tests/unit/test_kernel_rules.py",
        "tests/unit/test_safety_kernel.py",
        "tests/unit/test_grasp_exclusion.py",
    ),
    "openral_cfg/safety/posture.py": (
        "tests/unit/test_posture.py",
        "tests/unit/test_safety_kernel.py",  # posture_problems, since issue 19 moved it here
        "tests/unit/test_kernel_edges.py",
        "tests/unit/test_grasp_exclusion.py",
    ),
    "openral_cfg/sim/grab_monitor.py": (
        "tests/unit/test_grab_monitor.py",
    ),
}
FAST = ("openral_cfg/safety/decide.py", "openral_cfg/safety/posture.py")

# Folders the tests read besides the package and tests/ (robot files, scenes, templates,
# schemas, the hazard log).
ALSO_COPY = ("robots", "scenes", "templates", "schemas", "docs")

# Surviving mutants no test can kill, with why (mutmut's names: module.x_function__mutmut_N).
_K = "openral_cfg.safety.decide.x\u01c1"  # mutmut's "ǁ" joins class and method
_G = "openral_cfg.sim.grab_monitor.x\u01c1GrabMonitor\u01c1"
_POSES = "link_poses(q, None) computes every link: the capsule links' poses are the same"
EQUIVALENT: dict[str, str] = {
    f"{_K}KernelModel\u01c1columns__mutmut_2": "the memo is a cache: a miss recomputes "
    "the same columns",
    f"{_K}KernelModel\u01c1columns__mutmut_17": "np.array of Python ints is int64 = np.intp "
    "on the 64-bit platforms we run",
    f"{_K}KernelModel\u01c1columns__mutmut_19": "same as _17 (the default dtype)",
    f"{_K}KernelModel\u01c1from_params__mutmut_20": "movable joints always carry a velocity "
    "limit (JointSpec's validator): the `or` default never applies",
    f"{_K}KernelModel\u01c1from_params__mutmut_39": _POSES,
    f"{_K}KernelModel\u01c1from_params__mutmut_83": "a list of bools becomes a bool array "
    "without dtype",
    f"{_K}KernelModel\u01c1from_params__mutmut_85": "same as _83",
    f"{_K}Memory\u01c1reset__mutmut_5": "the dropped argument is estop, whose default is "
    "None",
    f"{_K}_Decision\u01c1__init____mutmut_21": "run() sets measured_pending before any read",
    f"{_K}_Decision\u01c1__init____mutmut_22": "same as _21",
    f"{_K}_Decision\u01c1_check_geometry__mutmut_2": "with geometry off nothing in the loop "
    "checks anything, and with no capsules both return True",
    f"{_K}_Decision\u01c1_check_geometry__mutmut_9": _POSES,
    f"{_K}_Decision\u01c1_check_geometry__mutmut_11": _POSES,
    f"{_K}_Decision\u01c1_check_geometry__mutmut_35": "differs only at a clearance of "
    "exactly 0.0 m in float (no practical input: left as measure-zero)",
    f"{_K}_Decision\u01c1_envelope_ok__mutmut_31": "differs only at an excess of exactly "
    "1e-9 (the float tolerance itself)",
    f"{_K}_Decision\u01c1_world_ok__mutmut_5": "the measured-only check's result is "
    "ignored, and a command reaches _world_ok only with a sound grid (_grid_usable)",
    f"{_K}_Decision\u01c1_world_ok__mutmut_11": "same as _5 (no or non-finite TF)",
    f"{_K}_Decision\u01c1_world_ok__mutmut_7": "None still returns; a NaN transform makes "
    "NaN capsules, which hit no cell (empty AABB): the same no-finding",
    f"{_K}_Decision\u01c1run__mutmut_17": "counts is still empty at that line",
    f"{_K}_Decision\u01c1run__mutmut_43": "one label: only row 0 is judged",
    f"{_K}_Decision\u01c1_track_box__mutmut_21": "xyz is a float tuple: same array",
    f"{_K}_Decision\u01c1_track_box__mutmut_23": "same as _21",
    f"{_K}_Decision\u01c1_track_box__mutmut_25": "extent is a float tuple: same array",
    f"{_K}_Decision\u01c1_track_box__mutmut_27": "same as _25",
    f"{_K}_Decision\u01c1_handle__mutmut_71": "None is as falsy as False",
    f"{_K}_Decision\u01c1_handle__mutmut_75": "the one-row branch runs only with geometry "
    "off, where _check_geometry returns before it reads a label",
    f"{_K}_Decision\u01c1_handle__mutmut_76": "same as _75",
    f"{_K}_Decision\u01c1_split_check__mutmut_48": "grid.origin is a float array already",
    f"{_K}_Decision\u01c1_split_check__mutmut_50": "same as _48",
    "openral_cfg.safety.posture.x_hand_links__mutmut_15": "None is as falsy as False",
    f"{_G}__init____mutmut_12": "geom_label_ids == None is all False: the same empty set",
    f"{_G}_name__mutmut_11": "MuJoCo names body 0 \"world\": the fallback never applies",
    f"{_G}_name__mutmut_12": "same as _11",
    f"{_G}report__mutmut_15": "rest, final and low are None together (no object body)",
    f"{_G}report__mutmut_24": "5 x 1.01 still prints as 5 cm",
    f"{_G}tick__mutmut_8": "differs only for a sample exactly HOLD_S old in float",
}

# Survivors that are not equivalent but have no test yet (reported, do not fail the run).
OPEN: dict[str, str] = {
    f"{_G}__init____mutmut_29": "the base-with-floor rule: kitchen.xml has no base-floor "
    "contact to construct (the wheels do not touch the plane at rest)",
    f"{_G}__init____mutmut_33": "same as _29",
    f"{_G}tick__mutmut_32": "same as _29",
    f"{_G}tick__mutmut_20": "continue -> break: needs a non-robot contact ordered before a "
    "robot one in d.contact (MuJoCo's order)",
    f"{_G}tick__mutmut_25": "same as _20, for a pair already seen",
    f"{_G}report__mutmut_33": "bad[1]: needs a first tick with exactly one forbidden contact",
}


def _config(targets: list[str]) -> str:
    tests = sorted({t for f in targets for t in TARGETS[f] if (REPO / t).is_file()})
    lines = ["", "[tool.mutmut]", 'source_paths = ["openral_cfg/"]',
             f"only_mutate = {json.dumps(targets)}",
             f"also_copy = {json.dumps([f'{d}/' for d in ALSO_COPY])}",
             f"pytest_add_cli_args_test_selection = {json.dumps(tests)}",
             'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]',
             "use_git_change_detection = false"]
    return "\n".join(lines) + "\n"


def _copy_tracked(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, check=True,
                           capture_output=True).stdout.split(b"\0")
    for raw in files:
        if not raw:
            continue
        rel = Path(raw.decode())
        src = REPO / rel
        if not src.is_file():
            continue  # deleted in the work tree
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dest / rel)
    # Untracked new test files of this change must count too (a new test not yet added).
    for rel in {t for ts in TARGETS.values() for t in ts}:
        if (REPO / rel).is_file() and not (dest / rel).is_file():
            shutil.copy2(REPO / rel, dest / rel)


def _results(work: Path) -> dict[str, str]:
    """mutant name -> status, from mutmut's per-file metadata."""
    out: dict[str, str] = {}
    os.chdir(work)  # mutmut's modules read their config from the current folder
    for meta in (work / "mutants").rglob("*.meta"):
        data = json.loads(meta.read_text())
        for name, code in data.get("exit_code_by_key", {}).items():
            out[name] = _status(code)
    return out


def _status(code: int | None) -> str:
    from mutmut.stats import status_by_exit_code  # mutmut's own meaning of its exit codes

    return status_by_exit_code[code].replace(" ", "_")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fast", action="store_true",
                    help="kernel_core and posture only (the CI subset)")
    ap.add_argument("--jobs", type=int, default=2, help="parallel mutant workers (default 2)")
    ap.add_argument("--keep", type=Path, help="run in this folder and keep it")
    ap.add_argument("--json", type=Path, help="write the summary and survivors here")
    args = ap.parse_args(argv)
    targets = list(FAST if args.fast else TARGETS)

    work = args.keep or Path(tempfile.mkdtemp(prefix="openral-mutation-"))
    if args.keep and work.exists():
        if any(work.iterdir()) and not (work / "mutants").is_dir():
            print(f"{work} exists and is not an earlier mutation run: not touching it")
            return 2
        shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    try:
        _copy_tracked(work)
        with (work / "pyproject.toml").open("a", encoding="utf-8") as f:
            f.write(_config(targets))
        env = {**os.environ, "CI": "true", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        run = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children",
                              str(args.jobs)], cwd=work, env=env)
        results = _results(work)
        wall = time.monotonic() - started
        summary = _summarise(results, wall, targets)
        print(json.dumps(summary["counts"], indent=1))
        for name, why in summary["equivalent"].items():
            print(f"equivalent  {name}: {why}")
        for name, why in summary["open"].items():
            print(f"open        {name}: {why}")
        for name in summary["unexplained"]:
            print(f"SURVIVED    {name}")
        if summary["unexplained"]:
            print(f"(show one: cd {work} && python -m mutmut show NAME; pass --keep DIR)")
        print(f"wall time {wall:.0f} s, {args.jobs} jobs, targets {targets}")
        if args.json:
            args.json.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
        if run.returncode not in (0,) and not results:
            return 3
        return 1 if summary["unexplained"] else 0
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


def _summarise(results: dict[str, str], wall: float, targets: list[str]) -> dict:
    counts: dict[str, int] = {"mutants": len(results)}
    for status in results.values():
        counts[status] = counts.get(status, 0) + 1
    survived = sorted(n for n, s in results.items() if s == "survived")
    equivalent = {n: EQUIVALENT[n] for n in survived if n in EQUIVALENT}
    still_open = {n: OPEN[n] for n in survived if n in OPEN}
    counts["equivalent"], counts["open"] = len(equivalent), len(still_open)
    return {"counts": counts, "wall_s": round(wall, 1), "targets": targets,
            "equivalent": equivalent, "open": still_open,
            "unexplained": [n for n in survived if n not in EQUIVALENT and n not in OPEN],
            "other": sorted(n for n, s in results.items()
                            if s not in ("survived", "killed", "timeout", "segfault"))}


if __name__ == "__main__":
    raise SystemExit(main())
