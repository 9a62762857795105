"""Issue 18 part 1: a plan's kernel model comes from the robot description, never only
from the plan. Each tampering is resealed (compiler.plan.seal) so the hash check passes,
and is refused with its code by `openral run PLAN` (and `openral node`) before anything
is built; a description edited after planning, a missing description, and signatures."""

from __future__ import annotations

import json
import shutil
import stat
from itertools import combinations
from pathlib import Path
from typing import Any

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.compiler.plan import RuntimePlan, content_hash, plan_to_json, seal
from openral_cfg.compiler.signing import (
    PRIVATE_KEY_FILE,
    PUBLIC_KEY_FILE,
    load_private_key,
    sign_plan,
)
from openral_cfg.compiler.verify import kernel_wiring_problems
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.safety.verification import PlanVerification
from openral_cfg.trust import find_basis, verify_for_run

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
KERNEL = "safety_kernel"
runner = CliRunner()


@pytest.fixture(scope="module")
def plan() -> RuntimePlan:
    """--enable-octomap on panda_mobile: the voxel check on, capsules, a grasp-free kernel."""
    compiled = compile_robot("panda_mobile", ROBOTS, LaunchOptions(enable_octomap=True))
    assert compiled.plan is not None, compiled.diagnostics
    assert compiled.plan.kernel.world_voxel_enabled
    return compiled.plan


def _with_kernel(plan: RuntimePlan, params: dict[str, Any], subscribes: Any = None,
                 kernel: Any = None) -> RuntimePlan:
    """The plan with the kernel node's params replaced, resealed: the hash is right."""
    comps = []
    for c in plan.components:
        if c.kind == KERNEL:
            update: dict[str, Any] = {"params": params}
            if subscribes is not None:
                update["subscribes"] = subscribes
            c = c.model_copy(update=update)
        comps.append(c)
    update = {"components": tuple(comps)}
    if kernel is not None:
        update["kernel"] = kernel
    edited = seal(plan.model_copy(update=update))
    assert edited.plan_hash == content_hash(edited)
    return edited


def _kernel_params(plan: RuntimePlan) -> dict[str, Any]:
    node = plan.component(KERNEL)
    assert node is not None
    return json.loads(json.dumps(node.params))


def blinded(plan: RuntimePlan) -> RuntimePlan:
    """(a) No collision geometry, and world_voxel dropped to match what that geometry
    would decide."""
    weaker = plan.kernel.model_copy(update={"checks": ("envelope", "self_collision"),
                                            "world_voxel_enabled": False})
    params = {**_kernel_params(plan), "collision_geometry": [], "allowed_collision_pairs": [],
              "voxels_topic": None, "posture": weaker.model_dump(mode="json")}
    node = plan.component(KERNEL)
    assert node is not None
    subs = tuple(t for t in node.subscribes if t != "/openral/world_voxels")
    return _with_kernel(plan, params, subs, weaker)


def shrunk(plan: RuntimePlan) -> RuntimePlan:
    """(b) Every capsule (and sphere) 1 mm thick."""
    params = _kernel_params(plan)
    for g in params["collision_geometry"]:
        g["shape"]["radius_m"] = 0.001
    return _with_kernel(plan, params)


def all_pairs_allowed(plan: RuntimePlan) -> RuntimePlan:
    """(c) Every pair of collision links allowed: the self-collision check tests nothing."""
    params = _kernel_params(plan)
    links = sorted({g["link_name"] for g in params["collision_geometry"]})
    params["allowed_collision_pairs"] = [list(p) for p in combinations(links, 2)]
    return _with_kernel(plan, params)


def widened(plan: RuntimePlan) -> RuntimePlan:
    """(d) Every joint's position limits widened by 1 rad (or m)."""
    params = _kernel_params(plan)
    for j in params["joints"]:
        if j.get("position_limits") is not None:
            lo, hi = j["position_limits"]
            j["position_limits"] = [lo - 1.0, hi + 1.0]
    return _with_kernel(plan, params)


def faster(plan: RuntimePlan) -> RuntimePlan:
    """(e) The speed factor raised to 1.0 in the kernel and in the plan's posture alike."""
    posture = plan.kernel.model_copy(update={"max_joint_speed_factor": 1.0})
    params = {**_kernel_params(plan), "posture": posture.model_dump(mode="json")}
    return _with_kernel(plan, params, kernel=posture)


def _run(*args: str) -> Any:
    return runner.invoke(app, ["run", *args], catch_exceptions=False)


def _run_file(tmp_path: Path, plan: RuntimePlan, *args: str) -> tuple[int, list[dict[str, Any]]]:
    path = tmp_path / "plan.json"
    path.write_text(plan_to_json(plan), encoding="utf-8")
    result = _run(str(path), "--format", "json", *args)
    return result.exit_code, json.loads(result.stdout)["diagnostics"]


# --- the tamperings ----------------------------------------------------------------------


def test_the_untouched_plan_verifies(plan: RuntimePlan) -> None:
    assert isinstance(verify_for_run(plan, ROBOTS), PlanVerification)


def test_emptied_geometry_cannot_argue_the_voxel_check_away(
        tmp_path: Path, plan: RuntimePlan, nothing_built: list[str]) -> None:
    tampered = blinded(plan)
    basis = find_basis(tampered, ROBOTS, None, "<plan>")
    assert not isinstance(basis, list) and basis.description is not None
    # From the plan's own geometry the check would not be required; from the description it is.
    assert not any("decide" in p for p in kernel_wiring_problems(tampered, None))
    problems = kernel_wiring_problems(tampered, basis.description.description)
    assert any("decide ['envelope', 'self_collision', 'world_voxel']" in p for p in problems)
    code, found = _run_file(tmp_path, tampered, "--robots-dir", str(ROBOTS))
    assert code == 1
    assert {d["code"] for d in found} == {"OR502"}
    assert nothing_built == []


def _first_capsule(plan: RuntimePlan) -> str:
    radius = _kernel_params(plan)["collision_geometry"][0]["shape"]["radius_m"]
    return (f"components[safety_kernel].params.collision_geometry[0].shape.radius_m is 0.001 "
            f"in the plan, {radius} from the description")


def _first_limit(plan: RuntimePlan) -> str:
    joint = next(j for j in _kernel_params(plan)["joints"] if j.get("position_limits"))
    lo = joint["position_limits"][0]
    return (f"components[safety_kernel].params.joints[{joint['name']}].position_limits[0] is "
            f"{lo - 1.0} in the plan, {lo} from the description")


def _pair_count(plan: RuntimePlan) -> str:
    ours = _kernel_params(all_pairs_allowed(plan))["allowed_collision_pairs"]
    theirs = _kernel_params(plan)["allowed_collision_pairs"]
    assert len(ours) > len(theirs)
    return (f"components[safety_kernel].params.allowed_collision_pairs has {len(ours)} items "
            f"in the plan, {len(theirs)} from the description")


@pytest.mark.parametrize(("tamper", "field"), [
    (shrunk, _first_capsule),
    (all_pairs_allowed, _pair_count),
    (widened, _first_limit),
    (faster, lambda plan: "kernel.max_joint_speed_factor is 1.0 in the plan, "
                          f"{plan.kernel.max_joint_speed_factor} from the description"),
])
def test_resealed_kernel_tampering_is_or530_naming_the_field(
        tmp_path: Path, plan: RuntimePlan, nothing_built: list[str], tamper: Any,
        field: Any) -> None:
    tampered = tamper(plan)
    code, found = _run_file(tmp_path, tampered, "--robots-dir", str(ROBOTS))
    assert code == 1
    assert [d["code"] for d in found] == ["OR530"]
    assert field(plan) in found[0]["message"], found[0]["message"]
    assert nothing_built == []


def test_node_refuses_a_tampered_plan_before_any_dds(tmp_path: Path, plan: RuntimePlan) -> None:
    path = tmp_path / "plan.json"
    path.write_text(plan_to_json(shrunk(plan)), encoding="utf-8")
    result = runner.invoke(app, ["node", KERNEL, "--plan", str(path), "--robots-dir",
                                 str(ROBOTS), "--match-timeout", "0.1"],
                           catch_exceptions=False)
    assert result.exit_code == 1
    assert "OR530" in result.output and "radius_m" in result.output


# --- the description: edited after planning, absent ---------------------------------------


@pytest.fixture
def own_robots(tmp_path: Path) -> Path:
    """A robots dir of our own, to edit."""
    robots = tmp_path / "robots"
    robots.mkdir()
    shutil.copytree(ROBOTS / "panda_mobile", robots / "panda_mobile")
    return robots


def _compiled(robots: Path) -> RuntimePlan:
    compiled = compile_robot("panda_mobile", robots, LaunchOptions())
    assert compiled.plan is not None, compiled.diagnostics
    return compiled.plan


@pytest.mark.parametrize("edited", ["robot.yaml", "panda_mobile.xml"])
def test_description_edited_after_planning_is_or531(
        tmp_path: Path, own_robots: Path, nothing_built: list[str], edited: str) -> None:
    plan = _compiled(own_robots)
    assert isinstance(verify_for_run(plan, own_robots), PlanVerification)
    target = own_robots / "panda_mobile" / edited
    # A comment only: every byte of the description counts, the MJCF's too.
    target.write_text(target.read_text(encoding="utf-8") + "\n<!-- edited -->\n"
                      if edited.endswith(".xml") else
                      target.read_text(encoding="utf-8") + "\n# edited\n", encoding="utf-8")
    code, found = _run_file(tmp_path, plan, "--robots-dir", str(own_robots))
    assert code == 1
    assert [d["code"] for d in found] == ["OR531"]
    assert "has changed since the plan was compiled" in found[0]["message"]
    assert nothing_built == []


def test_no_description_and_unsigned_names_both_ways(tmp_path: Path, own_robots: Path,
                                                      nothing_built: list[str]) -> None:
    plan = _compiled(own_robots)
    empty = tmp_path / "elsewhere"
    empty.mkdir()
    code, found = _run_file(tmp_path, plan, "--robots-dir", str(empty))
    assert code == 1
    assert [d["code"] for d in found] == ["OR532"]
    assert "--robots-dir" in found[0]["hint"] and "--require-signature" in found[0]["hint"]
    path = tmp_path / "plan.json"
    node = runner.invoke(app, ["node", KERNEL, "--plan", str(path), "--robots-dir", str(empty)],
                         catch_exceptions=False)
    assert node.exit_code == 1 and "OR532" in node.output
    # A launch file's command line is fixed: the folder comes from the environment then.
    from_env = runner.invoke(app, ["node", KERNEL, "--plan", str(path)],
                             env={"OPENRAL_ROBOTS_DIR": str(empty)}, catch_exceptions=False)
    assert from_env.exit_code == 1 and "elsewhere/panda_mobile/robot.yaml" in from_env.output
    assert nothing_built == []


def test_a_plan_of_an_older_openral_is_or531(tmp_path: Path, plan: RuntimePlan) -> None:
    old = seal(plan.model_copy(update={"robot": plan.robot.model_copy(
        update={"description_hash": ""})}))
    found = verify_for_run(old, ROBOTS)
    assert isinstance(found, list) and [d.code for d in found] == ["OR531"]
    assert "records no description hash" in found[0].message


# --- signatures ---------------------------------------------------------------------------


@pytest.fixture
def keys(tmp_path: Path) -> tuple[Path, Path]:
    result = runner.invoke(app, ["keys", "generate", str(tmp_path / "keys")],
                           catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return tmp_path / "keys" / PRIVATE_KEY_FILE, tmp_path / "keys" / PUBLIC_KEY_FILE


def test_keys_generate_writes_0600_and_never_overwrites(tmp_path: Path,
                                                         keys: tuple[Path, Path]) -> None:
    private, public = keys
    assert stat.S_IMODE(private.stat().st_mode) == 0o600
    assert b"BEGIN PRIVATE KEY" in private.read_bytes()
    assert b"BEGIN PUBLIC KEY" in public.read_bytes()
    before = private.read_bytes(), public.read_bytes()
    again = runner.invoke(app, ["keys", "generate", str(private.parent)],
                          catch_exceptions=False)
    assert again.exit_code == 1 and "already there" in again.output
    assert (private.read_bytes(), public.read_bytes()) == before


def _signed_file(tmp_path: Path, robots: Path, key: Path) -> Path:
    out = tmp_path / "signed.json"
    result = runner.invoke(app, ["plan", "--robot", "panda_mobile", "--robots-dir", str(robots),
                                 "--format", "json", "--sign", str(key), "-o", str(out)],
                           catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return out


def test_signed_plan_runs_without_its_description(tmp_path: Path, own_robots: Path,
                                                  keys: tuple[Path, Path]) -> None:
    private, public = keys
    signed = RuntimePlan.model_validate_json(_signed_file(tmp_path, own_robots, private)
                                             .read_text(encoding="utf-8"))
    assert signed.signature is not None
    # Signing leaves the plan hash (and a launch file's --plan-hash) as it was.
    assert signed.plan_hash == content_hash(signed) == _compiled(own_robots).plan_hash
    empty = tmp_path / "elsewhere"
    empty.mkdir()
    assert isinstance(verify_for_run(signed, empty, public), PlanVerification)
    # With the description present too, both are checked.
    assert isinstance(verify_for_run(signed, own_robots, public), PlanVerification)


def test_wrong_key_unsigned_and_edited_after_signing_are_refused(
        tmp_path: Path, own_robots: Path, keys: tuple[Path, Path]) -> None:
    private, public = keys
    signed = RuntimePlan.model_validate_json(_signed_file(tmp_path, own_robots, private)
                                             .read_text(encoding="utf-8"))
    other = runner.invoke(app, ["keys", "generate", str(tmp_path / "other")],
                          catch_exceptions=False)
    assert other.exit_code == 0
    empty = tmp_path / "elsewhere"
    empty.mkdir()

    def codes(p: RuntimePlan, key: Path) -> list[str]:
        found = verify_for_run(p, empty, key)
        assert isinstance(found, list)
        return [d.code for d in found]

    assert codes(signed, tmp_path / "other" / PUBLIC_KEY_FILE) == ["OR534"]
    assert codes(signed.model_copy(update={"signature": None}), public) == ["OR533"]
    # Resealed after signing: the hash holds, the signature does not.
    assert codes(shrunk(signed), public) == ["OR534"]
    key = load_private_key(private)
    assert isinstance(key, Ed25519PrivateKey)
    # Signed again by the right key, a tampered plan verifies where the description is
    # absent (the signer vouches) and is refused where it is (the description decides).
    resigned = sign_plan(shrunk(_compiled(own_robots)), key)
    assert isinstance(verify_for_run(resigned, empty, public), PlanVerification)
    found = verify_for_run(resigned, own_robots, public)
    assert isinstance(found, list) and [d.code for d in found] == ["OR530"]


def test_require_signature_on_the_command_line(tmp_path: Path, own_robots: Path,
                                               keys: tuple[Path, Path]) -> None:
    private, public = keys
    unsigned = tmp_path / "unsigned.json"
    unsigned.write_text(plan_to_json(_compiled(own_robots)), encoding="utf-8")
    refused = _run(str(unsigned), "--robots-dir", str(own_robots), "--require-signature",
                   str(public))
    assert refused.exit_code == 1 and "OR533" in refused.output
    wrong_kind = runner.invoke(app, ["plan", "--robot", "panda_mobile", "--robots-dir",
                                     str(own_robots), "--format", "json", "--sign", str(public)],
                               catch_exceptions=False)
    assert wrong_kind.exit_code == 1 and "OR535" in wrong_kind.output
    # The one short in-process run: signed, the key required, the description present.
    signed = _signed_file(tmp_path, own_robots, private)
    ran = _run(str(signed), "--robots-dir", str(own_robots), "--require-signature",
               str(public), "--duration", "0.1", "--format", "json")
    assert ran.exit_code == 0, ran.output
    assert json.loads(ran.stdout)["completed"] is True


def test_a_scripted_task_is_input_but_a_tampered_kernel_beside_it_is_still_or530(
        plan: RuntimePlan) -> None:
    """The task controller's script is the only field left out of the re-derivation (its
    targets reach the robot only as commands the kernel judges); a script does not cover
    a kernel changed in the same plan."""
    from openral_cfg.runner.inprocess import task_script_plan
    from openral_cfg.safety.params import SafetyKernelParams

    kernel = plan.component(KERNEL)
    assert kernel is not None
    joint = next(j.name for j in kernel.typed(SafetyKernelParams).joints if j.movable)
    scripted = task_script_plan(plan, [{"t": 0.1, "positions": {joint: 0.0}}])
    assert verify_for_run(scripted, ROBOTS).__class__ is PlanVerification
    refused = verify_for_run(task_script_plan(widened(plan), [{"t": 0.1, "positions":
                                                              {joint: 0.0}}]), ROBOTS)
    assert isinstance(refused, list) and [d.code for d in refused] == ["OR530"]
    assert "position_limits" in refused[0].message
