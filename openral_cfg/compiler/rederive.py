"""The plan against its robot description: re-derived with the compiler's own function.

A plan hash can be recomputed by anyone, so a resealed plan could carry a kernel that no
compile of its robot would give (capsules shrunk, every pair allowed, limits widened,
the voxel check argued away by emptying the geometry). Here the plan's robot
description, as loaded from disk, is compiled again with the plan's own options
(``compile_plan``, exactly as `openral plan` does) and the result must equal the plan:
the kernel's posture first, then the kernel's params (joint limits, capsules, allowed
pairs, margins, speed factor, hand links), then everything else. The first field that
differs is named (OR530). Only the plan's findings (``diagnostics``: a scene clearance
prediction needs the scene, which is not the compiler's input), its hash, its signature
and the task controller's ``script`` are left out of the comparison. A script is the task's
input, not the kernel's model: a list of targets that reach the robot only as commands the
kernel judges like any other (``runner.inprocess.task_script_plan``, for tests and demos).

Pure: the caller loads the description (lint/pipeline.lint_file) and passes it in.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.description.models import MjcfFacts, RobotDescription, SourceFormat
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.kinds import safety_kernel, task_controller

NOT_COMPARED = frozenset({"diagnostics", "plan_hash", "signature"})
_SHOWN_CHARS = 60


@dataclass(frozen=True)
class DescriptionBasis:
    """A robot description as found on disk for a plan, ready for the compiler."""

    description: RobotDescription
    mjcf: MjcfFacts | None
    digest: str  # description/digest.py of the files read
    source_format: SourceFormat
    where: str  # the robot.yaml as the user knows it, for messages


def derived_plan(plan: RuntimePlan, basis: DescriptionBasis) -> RuntimePlan | list[Diagnostic]:
    """What `openral plan` gives for this description and the plan's options."""
    result = compile_plan(basis.description, basis.mjcf, plan.options,
                          plan.robot.description_path, source_format=basis.source_format,
                          robots_dir_origin=plan.robot.robots_dir_origin,
                          description_hash=basis.digest)
    if result.plan is None:
        return [d for d in result.diagnostics if d.is_error]
    return result.plan


def _shown(value: Any) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


def _label(items: list[Any], index: int) -> str:
    item = items[index]
    name = item.get("name") if isinstance(item, dict) else None
    return f"[{name}]" if isinstance(name, str) else f"[{index}]"


def first_difference(ours: Any, theirs: Any, where: str) -> str | None:
    """The first path at which two JSON values differ, with both values; None if equal.
    Keys are walked in the derived value's order (the model's field order)."""
    if isinstance(ours, dict) and isinstance(theirs, dict):
        for key in [*theirs, *(k for k in ours if k not in theirs)]:
            at = f"{where}.{key}" if where else key
            if key not in ours:
                return f"{at} is missing from the plan ({_shown(theirs[key])} from the description)"
            if key not in theirs:
                return (f"{at} is in the plan ({_shown(ours[key])}) but not derived from "
                        "the description")
            found = first_difference(ours[key], theirs[key], at)
            if found is not None:
                return found
        return None
    if isinstance(ours, list) and isinstance(theirs, list):
        # A count first: "36 allowed pairs, 8 from the description" says more than the
        # first pair that differs once the lists are out of step.
        if len(ours) != len(theirs):
            return (f"{where} has {len(ours)} items in the plan, {len(theirs)} from the "
                    "description")
        for i in range(len(ours)):
            found = first_difference(ours[i], theirs[i], where + _label(theirs, i))
            if found is not None:
                return found
        return None
    # type() too: True == 1 and 1 == 1.0 in Python, but not in a plan.
    if type(ours) is not type(theirs) or ours != theirs:
        return f"{where} is {_shown(ours)} in the plan, {_shown(theirs)} from the description"
    return None


def _kernel_node(data: dict[str, Any]) -> tuple[int, dict[str, Any]] | None:
    for i, node in enumerate(data.get("components", [])):
        if isinstance(node, dict) and node.get("kind") == safety_kernel.KIND.name:
            return i, node
    return None


def _without_script(data: dict[str, Any]) -> dict[str, Any]:
    for node in data.get("components", []):
        if isinstance(node, dict) and node.get("kind") == task_controller.KIND.name \
                and isinstance(node.get("params"), dict):
            node["params"].pop("script", None)
    return data


def plan_difference(plan: RuntimePlan, derived: RuntimePlan) -> str | None:
    """The kernel's safety inputs first (posture, then the kernel node), then the rest."""
    ours = _without_script(plan.model_dump(mode="json", exclude=set(NOT_COMPARED)))
    theirs = _without_script(derived.model_dump(mode="json", exclude=set(NOT_COMPARED)))
    found = first_difference(ours.get("kernel"), theirs.get("kernel"), "kernel")
    if found is not None:
        return found
    mine, derived_kernel = _kernel_node(ours), _kernel_node(theirs)
    if mine is not None and derived_kernel is not None:
        at = f"components[{derived_kernel[1].get('name')}]"
        found = first_difference(mine[1], derived_kernel[1], at)
        if found is not None:
            return found
    return first_difference(ours, theirs, "")


def rederive_problems(plan: RuntimePlan, basis: DescriptionBasis,
                      shown: str) -> list[Diagnostic]:
    """OR530 unless the plan is exactly what the compiler derives from ``basis``."""
    try:
        derived = derived_plan(plan, basis)
    except Exception as exc:  # a plan's options are input: fail closed, never a traceback
        return [diag("OR530", f"the plan cannot be re-derived from {basis.where}: "
                     f"{type(exc).__name__}: {exc}", path=shown,
                     hint="recompile the plan with `openral plan`")]
    if isinstance(derived, list):
        first = derived[0].message if derived else "no plan"
        return [diag("OR530", f"the plan's options no longer compile for {basis.where}: "
                     f"{derived[0].code if derived else ''} {first}", path=shown,
                     hint="recompile the plan with `openral plan`")]
    difference = plan_difference(plan, derived)
    if difference is None:
        return []
    return [diag("OR530", f"the plan differs from the one {basis.where} and the plan's options "
                 f"compile to: {difference}", path=shown,
                 hint="a plan runs only as `openral plan` wrote it for this description; "
                 "recompile it")]
