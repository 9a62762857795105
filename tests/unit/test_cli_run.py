"""`openral run`: usage errors, plan-file rejections (OR501/502/503) start nothing."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.compiler.plan import RuntimePlan, plan_to_json, seal
from openral_cfg.compiler.verify import Basis, kernel_wiring_problems, verify_plan
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.trust import find_basis

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
runner = CliRunner()


@pytest.fixture(scope="module")
def plan() -> RuntimePlan:
    compiled = compile_robot("panda_mobile", ROBOTS, LaunchOptions(enable_octomap=True))
    assert compiled.plan is not None, compiled.diagnostics
    return compiled.plan


def _weaken(plan: RuntimePlan) -> RuntimePlan:
    """Drop self_collision by hand, in the plan and in the kernel node, and reseal."""
    checks = ("envelope",)
    kernel = plan.kernel.model_copy(update={"checks": checks})
    comps = []
    for c in plan.components:
        if c.kind == "safety_kernel":
            params = {**c.params, "posture": {**c.params["posture"], "checks": list(checks)}}
            c = c.model_copy(update={"params": params})
        comps.append(c)
    return seal(plan.model_copy(update={"kernel": kernel, "components": tuple(comps)}))


def _run(*args: str) -> Any:
    return runner.invoke(app, ["run", *args], catch_exceptions=False)


def test_hash_mismatch_is_or501_and_starts_nothing(tmp_path: Path, plan: RuntimePlan,
                                                   nothing_built: list[str]) -> None:
    data = json.loads(plan_to_json(plan))
    data["components"][-1]["params"]["rate_hz"] = 10.0  # edited after compile
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(data))
    result = _run(str(path), "--robots-dir", str(ROBOTS))
    assert result.exit_code == 1
    assert "OR501" in result.output and "Traceback" not in result.output
    assert nothing_built == []


def test_posture_below_baseline_is_or502_even_with_a_good_hash(
        tmp_path: Path, plan: RuntimePlan, nothing_built: list[str]) -> None:
    weak = _weaken(plan)
    path = tmp_path / "plan.json"
    path.write_text(plan_to_json(weak))
    result = _run(str(path), "--robots-dir", str(ROBOTS), "--format", "json")
    assert result.exit_code == 1
    payload = json.loads(result.stdout)
    codes = {d["code"] for d in payload["diagnostics"]}
    assert codes == {"OR502"}
    assert nothing_built == []


def test_kernel_bypass_is_or502(plan: RuntimePlan) -> None:
    comps = []
    for c in plan.components:
        if c.kind == "mujoco_sim":
            c = c.model_copy(update={"params": {**c.params,
                                                "command_topic": "/openral/task/joint_command"}})
        comps.append(c)
    bypass = seal(plan.model_copy(update={"components": tuple(comps)}))
    assert any("does not read" in p for p in kernel_wiring_problems(bypass, _described(bypass)))
    assert {d.code for d in verify_plan(bypass, _basis(bypass))} == {"OR502"}


def _basis(plan: RuntimePlan) -> Basis:
    """What `openral run` checks the plan against: its description in ROBOTS."""
    basis = find_basis(plan, ROBOTS, None, "<plan>")
    assert not isinstance(basis, list), basis
    return basis


def _described(plan: RuntimePlan) -> Any:
    described = _basis(plan).description
    assert described is not None
    return described.description


def _edited(plan: RuntimePlan, kind: str, params: dict[str, Any] | None = None,
            **node: Any) -> RuntimePlan:
    """The plan with one node changed and the hash recomputed: a deliberate edit that the
    hash alone cannot catch."""
    comps = []
    for c in plan.components:
        if c.kind == kind:
            update = dict(node)
            if params is not None:
                update["params"] = {**c.params, **params}
            c = c.model_copy(update=update)
        comps.append(c)
    return seal(plan.model_copy(update={"components": tuple(comps)}))


KERNEL_OUT = "/openral/kernel/joint_command"


@pytest.mark.parametrize(
    ("kind", "params", "node"),
    [
        # The controller talks straight to the simulator; its declared topics left alone.
        ("task_controller", {"command_topic": KERNEL_OUT}, {}),
        # ... and also declares it, under the kernel's name, so a name check would pass.
        ("task_controller", {"command_topic": KERNEL_OUT},
         {"name": "safety_kernel", "publishes": (KERNEL_OUT,)}),
        # The kernel listens where nobody talks; the controller feeds the simulator.
        ("safety_kernel", {"command_in_topic": "/openral/nothing"}, {}),
        # A kernel slower than the simulator lets each target jump further per step.
        ("safety_kernel", {"rate_hz": 1.0}, {}),
    ],
)
def test_resealed_bypasses_are_or502(plan: RuntimePlan, kind: str, params: dict[str, Any],
                                     node: dict[str, Any]) -> None:
    edited = _edited(plan, kind, params, **node)
    assert kernel_wiring_problems(edited, _described(edited))
    assert {d.code for d in verify_plan(edited, _basis(edited))} == {"OR502"}


def test_world_voxel_dropped_against_the_options_is_or502(plan: RuntimePlan) -> None:
    assert plan.kernel.world_voxel_enabled  # --enable-octomap, check on, capsules
    weaker = plan.kernel.model_copy(update={"checks": ("envelope", "self_collision"),
                                            "world_voxel_enabled": False})
    comps = tuple(
        c.model_copy(update={"params": {**c.params, "posture": weaker.model_dump(mode="json"),
                                        "voxels_topic": None},
                             "subscribes": tuple(t for t in c.subscribes
                                                 if t != "/openral/world_voxels")})
        if c.kind == "safety_kernel" else c
        for c in plan.components
    )
    edited = seal(plan.model_copy(update={"kernel": weaker, "components": comps}))
    problems = kernel_wiring_problems(edited, _described(edited))
    assert any("options decide" in p for p in problems), problems
    assert {d.code for d in verify_plan(edited, _basis(edited))} == {"OR502"}


def test_compiled_plan_verifies(plan: RuntimePlan) -> None:
    assert verify_plan(plan, _basis(plan)) == []


@pytest.mark.parametrize("content", ["{not json", "[]", '{"plan_version": 1}', ""])
def test_invalid_plan_file_is_or503(tmp_path: Path, content: str,
                                    nothing_built: list[str]) -> None:
    path = tmp_path / "plan.json"
    path.write_text(content)
    result = _run(str(path))
    assert result.exit_code == 1
    assert "OR503" in result.output and "Traceback" not in result.output
    assert nothing_built == []


def test_missing_plan_file_is_or503(tmp_path: Path, nothing_built: list[str]) -> None:
    result = _run(str(tmp_path / "nope.json"))
    assert result.exit_code == 1 and "OR503" in result.output


@pytest.mark.parametrize("args", [
    [],  # neither a plan file nor --robot
    ["plan.json", "--robot", "panda_mobile"],  # both
    ["plan.json", "--enable-octomap"],  # plan flags with a plan file
    ["--robot", "panda_mobile", "--set", "nonsense"],
    ["--robot", "panda_mobile", "--duration", "-1"],
])
def test_usage_errors_exit_2(args: list[str], nothing_built: list[str]) -> None:
    result = runner.invoke(app, ["run", *args])
    assert result.exit_code == 2, result.output
    assert nothing_built == []


def test_unknown_robot_is_rejected(nothing_built: list[str]) -> None:
    result = _run("--robot", "no_such_robot", "--robots-dir", str(ROBOTS))
    assert result.exit_code == 1 and "OR413" in result.output


def test_robot_path_escaping_robots_dir_is_rejected(nothing_built: list[str]) -> None:
    result = _run("--robot", "../robots/panda_mobile", "--robots-dir", str(ROBOTS))
    assert result.exit_code == 1 and "OR413" in result.output


def test_compile_rejection_is_reported(nothing_built: list[str]) -> None:
    # The detector without a voxel map has nothing to lift against: OR401 at compile.
    result = _run("--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                  "--enable-object-detector")
    assert result.exit_code == 1 and "OR401" in result.output


def test_committed_report_schema_matches_the_model() -> None:
    from openral_cfg.commands.schema import SCHEMAS

    committed = json.loads((ROOT / "schemas" / "report.schema.json").read_text())
    assert committed == SCHEMAS["report.schema.json"]()


def test_a_missing_scene_is_or415_before_anything_runs(tmp_path: Path,
                                                       nothing_built: list[str]) -> None:
    result = runner.invoke(app, ["run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                                 "--scene", "nope"])
    assert result.exit_code == 1 and "OR415" in result.output
    result = runner.invoke(app, ["run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                                 "--scenes-dir", str(tmp_path)])
    assert result.exit_code == 1 and "OR415" in result.output
    assert nothing_built == []


# -- --out is checked before anything runs (issue 18): OR525, exit 1 --------------------

def _read_only(folder: Path) -> bool:
    """Make FOLDER unwritable for this process, really: mode bits do not stop root, so
    as root it is also made immutable (chattr +i). False if neither holds."""
    import subprocess
    import tempfile

    folder.chmod(0o555)
    if os.geteuid() == 0:
        subprocess.run(["chattr", "+i", str(folder)], capture_output=True, check=False)
    try:
        fd, probe = tempfile.mkstemp(dir=folder)
    except OSError:
        return True
    os.close(fd)
    os.unlink(probe)
    return False


def _writable_again(folder: Path) -> None:
    import subprocess

    if os.geteuid() == 0:
        subprocess.run(["chattr", "-i", str(folder)], capture_output=True, check=False)
    folder.chmod(0o755)


def test_an_unwritable_out_is_or525_before_anything_runs(tmp_path: Path,
                                                         nothing_built: list[str]) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    try:
        if not _read_only(locked):
            pytest.skip("no way to make a folder read-only for this user here")
        result = _run("--robot", "panda_mobile", "--robots-dir", str(ROBOTS), "--out",
                      str(locked))
        also_new = _run("--robot", "panda_mobile", "--robots-dir", str(ROBOTS), "--out",
                        str(locked / "new" / "deeper"))
    finally:
        _writable_again(locked)
    assert result.exit_code == 1, result.output
    assert f"{locked}: OR525 error: cannot write in {locked}" in result.output
    assert also_new.exit_code == 1 and f"OR525 error: cannot write in {locked}" in \
        also_new.output
    assert nothing_built == []


@pytest.mark.parametrize("where", ["file", "under_file"])
def test_an_out_that_is_no_folder_is_or525(tmp_path: Path, where: str,
                                           nothing_built: list[str]) -> None:
    a_file = tmp_path / "report.txt"
    a_file.write_text("x")
    out = a_file if where == "file" else a_file / "out"
    result = _run("--robot", "panda_mobile", "--robots-dir", str(ROBOTS), "--out", str(out))
    assert result.exit_code == 1, result.output
    expected = (f"{out} exists and is not a folder" if where == "file"
                else f"{a_file} is not a folder, so {out} cannot be made")
    assert f"{out}: OR525 error: {expected}" in result.output
    assert a_file.read_text() == "x" and nothing_built == []
