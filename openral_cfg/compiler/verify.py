"""Plan verification: what the runtime checks before it builds anything from a plan file.

Order is the safety argument: the content hash (OR501); then, since a hash can be
recomputed by anyone, what the plan is checked against (its ``Basis``): the required
signature (OR533, OR534) and the robot description's content hash (OR531); then the
wiring re-derived from each node's typed params with the compiler's own graph checks,
the kernel's posture against the one the description and the options decide and against
the baseline (OR502), the topic table (OR508), and last the whole plan against the one
the compiler derives from the description (OR530, compiler/rederive.py). Only a plan that
passes gets the ``PlanVerification`` token the safety kernel needs to start.

Without a description (a signed plan run where the robot's files are not), the signature
is what vouches for the plan's kernel model: the required checks are then decided from
the signed plan's geometry, which the signer's compiler derived from the description.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import ValidationError

from openral_cfg.compiler.graph import check_graph, node_topics, topic_table
from openral_cfg.compiler.plan import ComponentNode, RuntimePlan, content_hash
from openral_cfg.compiler.rederive import DescriptionBasis, rederive_problems
from openral_cfg.contracts.params import Params
from openral_cfg.description.models import RobotDescription, has_capsules
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.kinds import PARAMS_BY_KIND, mujoco_sim
from openral_cfg.kinds.mujoco_sim import MujocoSimParams
from openral_cfg.kinds.task_controller import TaskControllerParams
from openral_cfg.safety.params import SafetyKernelParams
from openral_cfg.safety.posture import RUNTIME_FLOOR, decide_posture, hand_links, posture_problems
from openral_cfg.safety.verification import PlanVerification, issue
from openral_cfg.wording import plural

if TYPE_CHECKING:
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

MAX_PLAN_BYTES = 8 * 1024 * 1024


@dataclass(frozen=True)
class Basis:
    """What a plan is checked against: the robot description found for it, the public
    key it must be signed by, or both (openral_cfg/trust.py finds them). Never neither."""

    description: DescriptionBasis | None = None
    public_key: Ed25519PublicKey | None = None


def load_plan_file(path: Path) -> RuntimePlan | Diagnostic:
    """Parse a plan file; every failure is an OR503 diagnostic, never an exception."""
    shown = str(path)
    try:
        if not path.exists():
            return diag("OR503", "no such plan file", path=shown,
                        hint="write one with `openral plan --robot NAME --format json -o "
                        "FILE`, or run `openral run --robot NAME` directly")
        if not path.is_file():  # a FIFO or device would block or never end
            return diag("OR503", "the plan is not a regular file", path=shown,
                        hint="pass a file written by `openral plan --format json`")
        if path.stat().st_size > MAX_PLAN_BYTES:
            return diag("OR503", f"plan file exceeds {MAX_PLAN_BYTES} bytes", path=shown)
        text = path.read_text(encoding="utf-8")
        data = json.loads(text, parse_int=_plan_int)
    except _IntTooLong as exc:
        line, col = _position(text, exc.digits)
        return diag("OR503", f"an integer of {len(exc.digits.lstrip('-'))} digits (more than "
                    f"{MAX_INT_DIGITS}): no field of a plan holds such a number", path=shown,
                    line=line, col=col,
                    hint="pass a file written by `openral plan --format json`")
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        # ValueError: json.JSONDecodeError and any other refusal of the JSON reader.
        return diag("OR503", f"cannot read the plan: {exc}", path=shown,
                    hint="pass a file written by `openral plan --format json`")
    try:
        return RuntimePlan.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "(top level)"
        return diag("OR503", f"not a valid RuntimePlan: {where}: {first['msg']} "
                    f"({plural(exc.error_count(), 'error')})", path=shown,
                    hint="regenerate it with `openral plan --format json`")


# Python refuses int() of more than 4300 digits (sys.int_info.str_digits_check_threshold
# is the floor of that limit); json would raise a bare ValueError saying to raise the
# limit. No plan field wants such a number: refused with its position instead.
MAX_INT_DIGITS = 4300


class _IntTooLong(ValueError):
    def __init__(self, digits: str) -> None:
        super().__init__(f"integer of {len(digits)} characters")
        self.digits = digits


def _plan_int(digits: str) -> int:
    if len(digits.lstrip("-")) > MAX_INT_DIGITS:
        raise _IntTooLong(digits)
    return int(digits)


def _position(text: str, token: str) -> tuple[int, int]:
    """1-based line and column of the first occurrence of ``token`` in ``text``."""
    at = text.find(token)
    if at < 0:
        return 0, 0
    line = text.count("\n", 0, at) + 1
    return line, at - (text.rfind("\n", 0, at) + 1) + 1


def verify_plan(plan: RuntimePlan, basis: Basis, shown: str = "<plan>") -> list[Diagnostic]:
    """OR501 (hash), OR533/OR534 (signature), OR531 (description hash), OR502 (kernel
    weaker than decided or bypassable), OR508 (topics), OR530 (not the derived plan)."""
    found: list[Diagnostic] = []
    actual = content_hash(plan)
    if actual != plan.plan_hash:
        found.append(diag("OR501", f"plan_hash {plan.plan_hash[:16] or '(empty)'}... does not "
                          f"match the content ({actual[:16]}...): the plan was edited after "
                          "compile", path=shown, hint="recompile with `openral plan`"))
    found += basis_problems(plan, basis, shown)
    if any(d.code != "OR501" for d in found):
        return found  # nothing the plan says can be trusted: stop here
    description = basis.description.description if basis.description is not None else None
    for problem in kernel_wiring_problems(plan, description):
        found.append(diag("OR502", problem, path=shown,
                          hint="the baseline is {envelope, self_collision}; recompile the plan"))
    if not found:
        derived, _ = topic_table(plan.components, shown)
        if derived != plan.topics:
            found.append(diag("OR508", "the plan's topic table differs from the one its "
                              "components' params give", path=shown,
                              hint="recompile the plan with `openral plan`"))
    if not found and basis.description is not None:
        found += rederive_problems(plan, basis.description, shown)
    return found


def basis_problems(plan: RuntimePlan, basis: Basis, shown: str) -> list[Diagnostic]:
    """The signature the basis requires, and the description hash the plan records."""
    from openral_cfg.compiler.signing import signature_problem

    found: list[Diagnostic] = []
    if basis.description is None and basis.public_key is None:
        found.append(diag("OR532", "the plan has neither its robot description nor a "
                          "required signature to be checked against", path=shown,
                          hint="give --robots-dir DIR, or --require-signature PUBKEY"))
    if basis.public_key is not None:
        problem = signature_problem(plan, basis.public_key, shown)
        if problem is not None:
            found.append(problem)
    if basis.description is not None:
        problem = description_hash_problem(plan, basis.description.digest,
                                           basis.description.where, shown)
        if problem is not None:
            found.append(problem)
    return found


def description_hash_problem(plan: RuntimePlan, digest: str, where: str,
                             shown: str) -> Diagnostic | None:
    """OR531 unless ``digest`` (of the description found now) is the plan's."""
    recorded = plan.robot.description_hash
    if recorded == digest:
        return None
    if not recorded:
        return diag("OR531", f"the plan records no description hash to check {where} against "
                    "(a plan of an older openral)", path=shown,
                    hint="recompile the plan with `openral plan`")
    return diag("OR531", f"{where} has changed since the plan was compiled (description hash "
                f"{digest[:16]}..., the plan records {recorded[:16]}...)", path=shown,
                hint="recompile the plan from the description as it is now, or run it with "
                "the description it was compiled from (--robots-dir DIR)")


def verify(plan: RuntimePlan, shown: str = "<plan>", *,
           basis: Basis) -> PlanVerification | list[Diagnostic]:
    """``verify_plan``, and on success the token the safety kernel needs to start."""
    rejected = verify_plan(plan, basis, shown)
    return rejected if rejected else issue(plan.plan_hash)


def kernel_wiring_problems(plan: RuntimePlan,
                           description: RobotDescription | None) -> list[str]:
    """The kernel exists, its posture is the plan's, the one the description and the
    options decide, and not below baseline, and it is the only way a command reaches the
    simulator. ``description`` is the robot's as found on disk; None only for a plan
    whose signature was verified (its geometry is then the signer's compiler's).

    Wiring is re-derived from each node's typed params (what the component will really
    subscribe to and publish), never taken from the node's declared topic lists, and the
    compiler's graph checks run again on it: one publisher per topic means nothing but
    the kernel can feed the simulator's command topic."""
    problems: list[str] = []
    typed: list[tuple[ComponentNode, Params]] = []
    for node in plan.components:
        try:
            params = PARAMS_BY_KIND[node.kind].model_validate(node.params)
        except ValidationError as exc:
            return [f"{node.name} params invalid: {exc.errors()[0]['msg']}"]
        pubs, subs = node_topics(params)
        if pubs != node.publishes or subs != node.subscribes:
            problems.append(f"{node.name}'s declared topics differ from its params")
        typed.append((node.model_copy(update={"publishes": pubs, "subscribes": subs}), params))
    problems += [d.message for d in check_graph([n for n, _ in typed], plan.external_topics,
                                                "<plan>") if d.is_error]
    kernels = [p for n, p in typed if isinstance(p, SafetyKernelParams)]
    if len(kernels) != 1:
        return [*problems, f"the plan has {len(kernels)} safety_kernel components "
                "(exactly 1 required)"]
    kernel = kernels[0]
    problems += posture_problems(kernel)
    if kernel.posture != plan.kernel:
        problems.append("the safety_kernel's posture differs from the plan's kernel posture")
    # Which checks are required is the compiler's decision on the description and the
    # options, never the plan's own geometry: emptying the kernel's collision_geometry
    # must not argue the voxel check away.
    if description is not None:
        capsules, hand = description.has_capsules, hand_links(description.joints)
    else:
        capsules, hand = has_capsules(kernel.collision_geometry), hand_links(kernel.joints)
    decided = decide_posture(plan.options.enable_octomap, plan.options.enable_octomap_kernel_check,
                             capsules, RUNTIME_FLOOR,
                             grasp_requested=plan.options.grab is not None,
                             grasp_links=hand)
    if (decided.checks, decided.world_voxel_enabled) != (kernel.posture.checks,
                                                         kernel.posture.world_voxel_enabled):
        problems.append(f"the kernel runs {list(kernel.posture.checks)} but the robot "
                        f"description and the plan's options decide {list(decided.checks)}")
    if (decided.grasp_exclusion, decided.grasp_links, decided.grasp_lift_allowance_m) != (
            kernel.posture.grasp_exclusion, kernel.posture.grasp_links,
            kernel.posture.grasp_lift_allowance_m):
        problems.append("the kernel's grasp exclusion differs from the one the plan's options "
                        f"decide ({list(decided.grasp_links)} excluded links)")
    for node, params in typed:
        if isinstance(params, MujocoSimParams):
            if params.command_topic != kernel.command_out_topic:
                problems.append(f"{node.name} does not read the kernel's output topic")
            # One forwarded target per simulator step at most: a slower kernel would let
            # each target jump further than the speed limit allows per step.
            if kernel.rate_hz < params.rate_hz:
                problems.append(f"the kernel runs at {kernel.rate_hz} Hz, slower than "
                                f"{node.name} ({params.rate_hz} Hz)")
        if isinstance(params, TaskControllerParams) and \
                params.command_topic != kernel.command_in_topic:
            problems.append(f"{node.name} does not send its commands to the kernel")
    return problems


def simulator_missing(plan: RuntimePlan, shown: str = "<plan>") -> Diagnostic | None:
    """OR520: `openral run` runs plans on MuJoCo. A hardware plan (no mujoco_sim; every
    upstream-format robot, whose MJCF is a package reference) would start its kernel and
    perception against an empty world and report nothing true: refuse it instead."""
    if plan.component(mujoco_sim.KIND.name) is not None:
        return None
    return diag(
        "OR520",
        f"plan for robot '{plan.robot.name}' ({plan.robot.source_format}) has no simulator: "
        "`openral run` runs plans on MuJoCo, and this one targets hardware",
        path=shown,
        hint="render it for the robot instead (`openral plan --format launch`), or give the "
        "robot a format-1 sim: block with its MJCF",
    )
