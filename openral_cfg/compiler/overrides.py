"""Typed `--set component.param=value` overrides.

A value is parsed from the user's text as a YAML-1.2-style scalar (or a JSON list) and
then validated against the declared type of that field in the component's params model,
so `--set octomap_server.resolution=fast` is a compile error, never a runtime surprise.

What is overridable is deliberately narrow: top-level tunables only. Topics and frames
are the graph's wiring, and rewiring by flag could route the task controller's commands
around the safety kernel, so they are derived, never set. The safety kernel accepts only
its posture knobs, and those may only tighten (checked by posture.baseline_violations).
"""

from __future__ import annotations

import difflib
import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal, get_args, get_origin

from pydantic import BaseModel, TypeAdapter, ValidationError

from openral_cfg.contracts.options import Override
from openral_cfg.contracts.params import Params
from openral_cfg.description.loader import resolve_plain
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.kinds import BY_NAME, PARAMS_BY_KIND
from openral_cfg.kinds import safety_kernel as kernel_kind
from openral_cfg.safety.params import KernelPosture
from openral_cfg.safety.posture import KNOB_DIRECTION

KERNEL = kernel_kind.KIND.name

# Fields that look like scalars but are derived from robot.yaml or from another
# component; overriding them would make the plan disagree with its own description.
# Derived from the description, or (the voxel box) the kernel's field of view: a box moved
# off the arm would leave the voxel check looking at empty space while it reports "on".
DERIVED_FIELDS = frozenset(
    {"robot_mjcf", "scene", "base_body", "sensor_id", "max_cells", "box_min_base", "box_max_base"}
)

_SET_FLAG = re.compile(r"^(?P<component>[^.=\s]+)\.(?P<param>[^.=\s]+)=(?P<value>.*)$", re.S)


def parse_set_flag(text: str) -> Override:
    """`component.param=value` -> Override; ValueError (a usage error) otherwise."""
    match = _SET_FLAG.match(text)
    if match is None:
        raise ValueError(f"--set expects component.param=value, got {text!r}")
    return Override(**match.groupdict())


MAX_VALUE_CHARS = 1000


def _shown(value: str) -> str:
    """The user's value as quoted back in a message: bounded, so a huge value stays
    a readable one-line diagnostic."""
    return value if len(value) <= 60 else f"{value[:40]}...({len(value)} characters)"


def parse_scalar(text: str) -> Any:
    """A `--set` value: read exactly as robot.yaml reads a plain scalar (the loader's
    ``resolve_plain``, YAML 1.2's core schema: `on`/`yes` stay strings, `0x10` is 16),
    a JSON list, or else a plain string.

    Non-finite numbers (`.inf`, `.nan`, or a number too long to read) stay strings here,
    so the field's type refuses them: a flag has no business setting an infinite rate.
    """
    stripped = text.strip()
    if len(stripped) > MAX_VALUE_CHARS:
        return text  # no parameter takes a value this long; the field's type refuses it
    if stripped.startswith(("[", '"')):
        try:
            return json.loads(stripped, parse_constant=_reject_constant)
        except (ValueError, RecursionError):
            return text  # not JSON after all; let the field's type decide
    value = resolve_plain(stripped)
    if isinstance(value, float) and not math.isfinite(value):
        return text
    return value


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a finite number")


def _is_plain(annotation: Any) -> bool:
    """Scalars and tuples/lists of scalars: no models, no mappings."""
    origin = get_origin(annotation)
    if origin is Literal:
        return True
    if origin is Annotated:
        return _is_plain(get_args(annotation)[0])
    if origin in (dict, Mapping):
        return False
    if origin is not None:
        return all(_is_plain(a) for a in get_args(annotation) if a is not Ellipsis)
    return not (isinstance(annotation, type) and issubclass(annotation, BaseModel | dict))


def overridable_fields(kind: str) -> tuple[str, ...]:
    """The params an override may set for a component kind, in declaration order."""
    if kind == KERNEL:
        return tuple(KNOB_DIRECTION)
    model = PARAMS_BY_KIND[kind]
    return tuple(
        name
        for name, info in model.model_fields.items()
        if not name.endswith(("_topic", "_frame"))
        and name not in DERIVED_FIELDS
        and _is_plain(info.annotation)
    )


def _field_adapter(kind: str, param: str) -> TypeAdapter[Any]:
    model: type[BaseModel] = KernelPosture if kind == KERNEL else PARAMS_BY_KIND[kind]
    info = model.model_fields[param]
    # info.annotation has the constraints stripped; re-attach them so `gt=0` etc. hold.
    annotated = Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation
    return TypeAdapter(annotated)


@dataclass(frozen=True)
class ParsedOverrides:
    """Validated values: per component kind (params updates) and the kernel's knobs."""

    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    kernel_knobs: Mapping[str, Any] = field(default_factory=dict)
    diagnostics: tuple[Diagnostic, ...] = ()


def parse_overrides(
    overrides: Iterable[Override], present: frozenset[str], path: str
) -> ParsedOverrides:
    """Validate every override against this plan's components; collect every problem.

    A later override of the same param wins, like any repeated command-line flag.
    """
    params: dict[str, dict[str, Any]] = {}
    knobs: dict[str, Any] = {}
    found: list[Diagnostic] = []
    for o in overrides:
        problem = _unknown(o, present, path)
        if problem is not None:
            found.append(problem)
            continue
        value = parse_scalar(o.value)
        if o.component == KERNEL:
            knob, problem = _kernel_knob(o, value, path)
            if problem is not None:
                found.append(problem)
            else:
                knobs[o.param] = knob
            continue
        try:
            checked = _field_adapter(o.component, o.param).validate_python(value)
        except ValidationError as exc:
            reason = "; ".join(e["msg"] for e in exc.errors())
            found.append(
                diag(
                    "OR408",
                    f"--set {o.component}.{o.param}={_shown(o.value)}: {reason}",
                    path=path,
                    hint=f"give a value of type {_type_name(o.component, o.param)}",
                )
            )
            continue
        if isinstance(checked, float) and not math.isfinite(checked):
            found.append(diag("OR408", f"--set {o.component}.{o.param}: not finite", path=path))
            continue
        params.setdefault(o.component, {})[o.param] = checked
    return ParsedOverrides(params=params, kernel_knobs=knobs, diagnostics=tuple(found))


def _kernel_knob(o: Override, value: Any, path: str) -> tuple[Any, Diagnostic | None]:
    """A kernel knob: not a number is OR408; a number past the knob's bounds (a negative
    margin, a speed factor above 1, a deadline of 0 or infinity) is OR404, because those
    bounds are the floors below which the kernel would be weaker than its baseline (the
    cell budget's bounds are validity, not safety: OR408).
    Whether the value tightens robot.yaml's own setting is checked later, on the posture."""
    info = KernelPosture.model_fields[o.param]
    try:
        number = TypeAdapter(info.annotation).validate_python(value)
    except ValidationError:
        return None, diag(
            "OR408",
            f"--set {o.component}.{o.param}={_shown(o.value)}: not a number",
            path=path,
            hint=f"give a value of type {_type_name(o.component, o.param)}",
        )
    try:
        checked = _field_adapter(o.component, o.param).validate_python(number)
    except ValidationError as exc:
        reason = "; ".join(e["msg"] for e in exc.errors())
        if KNOB_DIRECTION[o.param] == "any":  # a work budget: invalid, but not a loosening
            return None, diag("OR408", f"--set {o.component}.{o.param}={_shown(o.value)}: {reason}",
                              path=path, hint=f"give a value of type "
                              f"{_type_name(o.component, o.param)}")
        return None, diag(
            "OR404",
            f"--set {o.component}.{o.param}={_shown(o.value)} would make the kernel weaker "
            f"than the baseline: {reason}",
            path=path,
            hint=f"{o.param} must be {_type_name(o.component, o.param)}, and may only tighten "
            "robot.yaml's safety block",
        )
    return checked, None


def _unknown(o: Override, present: frozenset[str], path: str) -> Diagnostic | None:
    flag = f"--set {o.component}.{o.param}"
    if o.component not in PARAMS_BY_KIND:
        return diag(
            "OR407",
            f"{flag}: no component kind {o.component!r}",
            path=path,
            hint=_did_you_mean(o.component, sorted(PARAMS_BY_KIND)),
        )
    if o.component not in present:
        return diag(
            "OR407",
            f"{flag}: {o.component} is not part of this plan",
            path=path,
            # Which flag (or robot.yaml block) brings it into a plan, as its kind declares.
            hint=f"{o.component} is added by {BY_NAME[o.component].added_by}",
        )
    allowed = overridable_fields(o.component)
    if o.param not in allowed:
        model = KernelPosture if o.component == KERNEL else PARAMS_BY_KIND[o.component]
        known = o.param in PARAMS_BY_KIND[o.component].model_fields or (
            o.param in model.model_fields
        )
        why = (
            "is set by the compiler (from robot.yaml and the plan's wiring), not by --set"
            if known
            else "is not a parameter"
        )
        listed = f"overridable: {', '.join(allowed)}"
        hint = _did_you_mean(o.param, list(allowed))
        return diag(
            "OR407",
            f"{flag}: {o.param} of {o.component} {why}",
            path=path,
            hint=f"{hint} {listed}" if hint else listed,
        )
    return None


def _did_you_mean(word: str, choices: list[str]) -> str | None:
    close = difflib.get_close_matches(word, choices, n=1)
    return f"did you mean {close[0]!r}?" if close else None


_BOUNDS = (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))


def _type_name(kind: str, param: str) -> str:
    """A readable type for the hint, e.g. `float (> 0, <= 1000)`."""
    model: type[BaseModel] = KernelPosture if kind == KERNEL else PARAMS_BY_KIND[kind]
    info = model.model_fields[param]
    bounds = [
        f"{symbol} {getattr(m, attr)}"
        for m in info.metadata
        for attr, symbol in _BOUNDS
        if getattr(m, attr, None) is not None
    ]
    base = getattr(info.annotation, "__name__", str(info.annotation))
    return f"{base} ({', '.join(bounds)})" if bounds else base


def apply_param_overrides(params: Params, updates: Mapping[str, Any]) -> Params:
    """Re-validate the whole model with the updates so nothing bypasses its checks."""
    if not updates:
        return params
    return type(params).model_validate({**params.model_dump(), **updates})
