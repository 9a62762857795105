"""Where a plan's kernel model comes from when it runs: find its robot description (and the
key it must be signed by), then verify it (compiler/verify.py).

`openral run PLAN`, `openral node` and the DDS runner all come through ``verify_for_run``:
the robot description the plan names (``plan.robot.description_path``) is looked up in
the robots dir the caller resolved the way `openral plan` does (``--robots-dir``,
``./robots``, the bundled examples; resources.robots_dir_for_plan), loaded and validated
by the lint pipeline, hashed (description/digest.py), and the compiler re-derives the
plan from it. Without the description only a plan signed by the ``--require-signature``
key runs (OR532 otherwise, naming both).

This module sits above the compiler and lint (it composes them) and below the runner and
the transport (which call it); the compiler itself never reads a robot's files.
"""

from __future__ import annotations

from pathlib import Path

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.compiler.rederive import DescriptionBasis
from openral_cfg.compiler.verify import Basis, description_hash_problem, verify
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.lint.pipeline import lint_file
from openral_cfg.safety.verification import PlanVerification


def _missing(plan: RuntimePlan, robots_dir: Path, why: str, shown: str) -> Diagnostic:
    rel = plan.robot.description_path
    return diag("OR532", f"no robot description for plan robot {plan.robot.name}: {why}; "
                "without it only a signed plan runs", path=shown,
                hint=f"give --robots-dir DIR (a folder holding {rel}), or run a plan signed "
                "with `openral plan --sign KEYFILE` and pass --require-signature PUBKEY")


def find_description(plan: RuntimePlan, robots_dir: Path,
                     shown: str) -> DescriptionBasis | Diagnostic | None:
    """The plan's robot description loaded from ``robots_dir``; None when it is not there,
    a diagnostic when it is there but is not the one the plan was compiled from."""
    rel = plan.robot.description_path
    file = robots_dir / rel
    try:
        inside = file.resolve().is_relative_to(robots_dir.resolve())
        present = file.is_file()
    except OSError:
        inside, present = False, False
    if not inside:
        # A plan names its description relative to the robots dir; anything else is a
        # plan pointing the check at a file of its own choosing.
        return diag("OR532", f"the plan's robot.description_path {rel!r} leaves the robots "
                    f"dir {robots_dir}", path=shown, hint="recompile the plan with `openral plan`")
    if not present:
        return None
    where = str(file)
    linted = lint_file(file, robots_dir)
    changed = description_hash_problem(plan, linted.digest, where, shown) \
        if linted.digest else None
    if changed is not None:
        return changed
    if linted.description is None or not linted.digest:
        first = next((d for d in linted.diagnostics if d.is_error), None)
        reason = f"{first.code} {first.message}" if first is not None else "it does not load"
        return diag("OR531", f"{where} no longer loads as the description the plan was "
                    f"compiled from: {reason}", path=shown,
                    hint=f"run `openral lint {file}`, then recompile the plan")
    return DescriptionBasis(description=linted.description, mjcf=linted.mjcf,
                            digest=linted.digest, source_format=linted.source_format,
                            where=where)


def find_basis(plan: RuntimePlan, robots_dir: Path, require_signature: Path | None,
               shown: str) -> Basis | list[Diagnostic]:
    from openral_cfg.compiler.signing import load_public_key

    public_key = None
    if require_signature is not None:
        loaded = load_public_key(require_signature)
        if isinstance(loaded, Diagnostic):
            return [loaded]
        public_key = loaded
    found = find_description(plan, robots_dir, shown)
    if isinstance(found, Diagnostic):
        return [found]
    if found is None and public_key is None:
        return [_missing(plan, robots_dir, f"{robots_dir / plan.robot.description_path} does "
                         "not exist", shown)]
    return Basis(description=found, public_key=public_key)


def verify_for_run(plan: RuntimePlan, robots_dir: Path, require_signature: Path | None = None,
                   shown: str = "<plan>") -> PlanVerification | list[Diagnostic]:
    """The token the safety kernel needs, or every reason this plan may not run."""
    basis = find_basis(plan, robots_dir, require_signature, shown)
    if isinstance(basis, list):
        return basis
    return verify(plan, shown, basis=basis)
