"""Validate a SourceDoc against RobotDescription, mapping every pydantic error to a
Diagnostic at the offending key's file:line:col, all in one pass.

Validation runs in pydantic's strict JSON mode: YAML data is JSON-shaped, and strict
JSON mode accepts exactly what the generated JSON Schema accepts (no ``"30"`` for a
number, no ``true`` for an integer), so the models and the schema cannot disagree.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import types
import typing
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError

from openral_cfg.description.loader import PathKey, SourceDoc
from openral_cfg.description.models import ROS_NAME_PATTERN, RobotDescription, SourceFormat
from openral_cfg.description.upstream import DROPPED_KEYS, UPSTREAM_SCHEMA_VERSION, UpstreamRobot
from openral_cfg.diagnostics import Diagnostic, diag

FORMAT_1: SourceFormat = "openral-cfg/1"
FORMAT_UPSTREAM: SourceFormat = "openral/0.2"


@dataclass(frozen=True)
class ValidateResult:
    """``view`` is the description's data as a SourceDoc (for an upstream file: the
    converted data with the upstream file's positions), what lint reports against;
    ``upstream`` the typed upstream model, for the rules only that format has."""

    description: RobotDescription | None
    diagnostics: tuple[Diagnostic, ...] = ()
    source_format: SourceFormat = FORMAT_1
    view: SourceDoc | None = None
    upstream: UpstreamRobot | None = None


_TYPE_ERRORS = frozenset(
    {
        "dict_type",
        "model_type",
        "model_attributes_type",
        "string_type",
        "int_type",
        "int_parsing",
        "int_from_float",
        "float_type",
        "float_parsing",
        "bool_type",
        "tuple_type",
        "list_type",
        "too_short",
        "too_long",
        "is_instance_of",
    }
)
_RANGE_ERRORS = frozenset(
    {
        "greater_than",
        "greater_than_equal",
        "less_than",
        "less_than_equal",
        "finite_number",
        "string_too_long",
        "string_too_short",
    }
)
_CHOICE_ERRORS = frozenset({"literal_error", "enum", "union_tag_invalid", "union_tag_not_found"})


# Results by the sha256 of the robot.yaml bytes (paths blanked): identical copies of a
# description validate once. Descriptions are frozen, so sharing one is safe.
_RESULTS: dict[str, ValidateResult] = {}
_RESULTS_MAX = 1024


def validate(doc: SourceDoc) -> ValidateResult:
    """``RobotDescription`` for the doc, or every reason it is not one."""
    cached = _RESULTS.get(doc.sha256) if doc.sha256 else None
    if cached is None:
        cached = _validate(dataclasses.replace(doc, display=""))
        if doc.sha256 and len(_RESULTS) < _RESULTS_MAX:
            _RESULTS[doc.sha256] = cached
    found = tuple(d.model_copy(update={"path": doc.display}) for d in cached.diagnostics)
    view = cached.view
    if view is not None:
        view = dataclasses.replace(view, path=doc.path, display=doc.display)
    return ValidateResult(cached.description, found, cached.source_format, view, cached.upstream)


_ABSENT = object()


def _validate(doc: SourceDoc) -> ValidateResult:
    """``schema_version`` picks the reader: 1 is format 1, "0.2" (or no key, as upstream
    defaults it) the upstream format; anything else is format 1's OR208."""
    version = doc.data.get("schema_version", _ABSENT)
    if version is _ABSENT or version == UPSTREAM_SCHEMA_VERSION:
        return _validate_upstream(doc, assumed=version is _ABSENT)
    if version != 1 or isinstance(version, bool):
        # An unknown version says nothing about which fields to expect: checking the
        # rest against either model would only bury the one finding that matters.
        hint = ("quote it: schema_version: '0.2' (upstream OpenRAL)" if version == 0.2
                else "this openral reads schema_version: 1 (openral-cfg) or '0.2' (upstream "
                "OpenRAL)")
        found = diag("OR208", f"schema_version {_short(version)} is not supported", hint=hint,
                     **doc.at(("schema_version",)))
        return ValidateResult(None, (found,), FORMAT_1)
    description, found = _validate_model(doc, RobotDescription)
    ordered = tuple(sorted(found, key=Diagnostic.sort_key))
    return ValidateResult(None if ordered else description, ordered, FORMAT_1, doc)


def _validate_model(doc: SourceDoc, model: type[Any]) -> tuple[Any, list[Diagnostic]]:
    try:
        text = json.dumps(doc.data, allow_nan=True)
        return model.model_validate_json(text, strict=True), []
    except ValidationError as err:
        return None, [_to_diagnostic(doc, e, model) for e in err.errors(include_url=False)]


def _validate_upstream(doc: SourceDoc, assumed: bool) -> ValidateResult:
    found: list[Diagnostic] = []
    if assumed:
        found.append(
            diag(
                "OR209",
                "no schema_version: read as the upstream OpenRAL format \"0.2\" (upstream's "
                "default)",
                hint="write schema_version: '0.2' (upstream) or schema_version: 1 (openral-cfg)",
                **doc.at(()),
            )
        )
    robot, errors = _validate_model(doc, UpstreamRobot)
    found.extend(errors)
    if robot is None:
        return ValidateResult(None, _ordered(found), FORMAT_UPSTREAM)
    found.extend(_dropped_keys(doc))
    # numpy (for the capsule and root_frame geometry) loads only for an upstream file.
    from openral_cfg.description.upstream_convert import convert

    converted = convert(robot, doc)
    found.extend(converted.diagnostics)
    view = converted.view(doc)
    description, errors = _validate_model(view, RobotDescription)
    found.extend(errors)
    ordered = _ordered(found)
    if any(d.is_error for d in ordered):
        description = None
    return ValidateResult(description, ordered, FORMAT_UPSTREAM, view, robot)


def _ordered(found: list[Diagnostic]) -> tuple[Diagnostic, ...]:
    return tuple(sorted(found, key=Diagnostic.sort_key))


def _dropped_keys(doc: SourceDoc) -> list[Diagnostic]:
    """OR210 for each key upstream's models lack and silently drop (DROPPED_KEYS)."""
    out = []
    heads = {k[0] for k in DROPPED_KEYS}
    for key in doc.positions:
        if not key or key[0] not in heads or len(key) > 3:
            continue
        pattern = tuple("*" if isinstance(p, int) else p for p in key)
        what = DROPPED_KEYS.get(pattern)
        if what is not None:
            out.append(
                diag(
                    "OR210",
                    f"{dotted(key)} is not an upstream field: {what}",
                    hint="remove it, or move the value to the field upstream reads",
                    **doc.at(key),
                )
            )
    return out


def _data_path(data: Any, loc: Iterable[str | int]) -> PathKey:
    """The part of pydantic's ``loc`` that exists in the data: union tags (``'capsule'``)
    and missing keys are not in the source, so they are skipped."""
    path: list[str | int] = []
    node = data
    for part in loc:
        in_dict = isinstance(node, dict) and isinstance(part, str) and part in node
        in_list = isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)
        if in_dict or in_list:
            node = node[part]
            path.append(part)
    return tuple(path)


def dotted(path: PathKey) -> str:
    """``("sensors", 0, "frame_id")`` -> ``sensors[0].frame_id``, as users read it."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out or "top level"


def _to_diagnostic(doc: SourceDoc, error: Any, root: type[Any] = RobotDescription) -> Diagnostic:
    loc: tuple[str | int, ...] = tuple(error["loc"])
    kind: str = error["type"]
    path = _data_path(doc.data, loc)
    where = doc.at(path)
    code, message, hint = _classify(kind, loc, path, error, root)
    return diag(code, message, hint=hint, **where)


def _classify(
    kind: str, loc: tuple[str | int, ...], path: PathKey, error: Any, root: type[Any]
) -> tuple[str, str, str | None]:
    ctx = error.get("ctx") or {}
    name = dotted(path)
    if kind == "extra_forbidden":
        key = str(loc[-1])
        parent = dotted(path[:-1])
        return "OR201", f"unknown key '{key}' in {parent}", _did_you_mean(key, loc[:-1], root)
    if kind == "missing":
        field = loc[-1]
        if isinstance(field, int):  # a tuple with too few items reports its index as missing
            return "OR202", f"{name} has too few items", "see the field's shape in the schema"
        return "OR203", f"{name} is missing required field '{field}'", None
    if loc[:1] == ("schema_version",):
        return (
            "OR208",
            f"schema_version {_short(error.get('input'))} is not supported",
            "this openral reads schema_version: 1 (openral-cfg) or '0.2' (upstream OpenRAL)",
        )
    if kind == "string_pattern_mismatch":
        return (
            "OR205",
            f"{name}: {_short(error.get('input'))} is not a valid ROS name",
            f"names match {ROS_NAME_PATTERN}: a letter, then letters, digits or '_'",
        )
    if kind in _CHOICE_ERRORS:
        choices = ctx.get("expected") or ctx.get("expected_tags") or ""
        got = ctx.get("tag", error.get("input"))
        return "OR206", f"{name}: {_short(got)} is not an allowed choice", f"one of: {choices}"
    if kind in _RANGE_ERRORS:
        return "OR204", f"{name}: {error['msg'].lower()} (got {_short(error.get('input'))})", None
    if kind == "value_error":
        reason = str(ctx.get("error", error["msg"]))
        return "OR207", f"{name}: {reason}", None
    if kind in _TYPE_ERRORS:
        got = type(error.get("input")).__name__.replace("NoneType", "null")
        return "OR202", f"{name}: {error['msg'].lower()} (got {got})", None
    return "OR207", f"{name}: {error['msg']}", None


def _short(value: Any, limit: int = 40) -> str:
    """A value as quoted in a message: a pasted blob must not flood the report."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _did_you_mean(key: str, parent_loc: tuple[str | int, ...], root: type[Any]) -> str | None:
    fields = sorted(_fields_at(parent_loc, root))
    if not fields:
        return None
    close = difflib.get_close_matches(key, fields, n=1, cutoff=0.6)
    if close:
        return f"did you mean '{close[0]}'?"
    return "allowed keys: " + ", ".join(fields)


def _fields_at(loc: tuple[str | int, ...], root: type[Any]) -> set[str]:
    """Field names of the model(s) found by following ``loc`` through the annotations."""
    current: list[Any] = [root]
    for part in loc:
        nxt: list[Any] = []
        for tp in _flatten(current):
            nxt.extend(_step(tp, part))
        # A union tag such as 'capsule' is not a field: stay on the union's models.
        current = nxt or current
    names: set[str] = set()
    for tp in _flatten(current):
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            names.update(tp.model_fields)
    return names


def _flatten(types_: list[Any]) -> list[Any]:
    out: list[Any] = []
    for tp in types_:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            out.extend(_flatten([typing.get_args(tp)[0]]))
        elif origin in (typing.Union, types.UnionType):
            out.extend(_flatten(list(typing.get_args(tp))))
        else:
            out.append(tp)
    return out


def _step(tp: Any, part: str | int) -> list[Any]:
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        field = tp.model_fields.get(str(part))
        return [field.annotation] if field is not None else []
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is tuple and isinstance(part, int) and args:
        if len(args) == 2 and args[1] is Ellipsis:
            return [args[0]]
        return [args[part]] if part < len(args) else []
    if origin is dict and args:
        return [args[1]]
    return []
