"""Plan params as ROS 2 parameters, and the rule every rendered parameter set must obey.

launch_ros normalizes a Node's ``parameters`` when the Node is built, and rcl/rclcpp read
the params file it writes. What survives that is narrow (docs/ros2.md §1): after nested
dicts are flattened to dotted names, every value is a bool, an int64, a finite double, a
string, or a non-empty list whose items are all bools, all strings, all ints or all
numbers. Anything else either fails the whole launch file (None, a list of dicts) or is
silently mangled (a list of string lists is joined into one string per row).

``to_ros2_parameters`` maps the plan's JSON-shaped params onto that:

- a dict is a namespace (``intrinsics.fx``); its keys must be ROS name tokens;
- ``None`` is left out: the node declares its own typed default;
- an empty list is left out (ROS has no typed empty array);
- a list of records becomes a names array plus one keyed sub-namespace per record
  (``joints.names: [...]``, ``joints.panda_joint1.role: arm``); the key is the record's
  name field (not repeated inside), or ``item_<i>`` when the records have no unique name;
- a list of equal-length lists (pairs, rows) becomes parallel arrays, one per column
  (``allowed_collision_pairs.first`` / ``.second``; ``.col_<i>`` beyond two);
- a list of ints and floats becomes doubles.

Nothing is stringified: a value with no ROS 2 counterpart is a ``ValueError``, so a plan
that would render a parameter launch_ros rejects never renders at all.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

Ros2Scalar = bool | int | float | str
Ros2Value = Ros2Scalar | list[bool] | list[int] | list[float] | list[str]

# A parameter name token (rcl: alphanumerics and underscores, not starting with a digit).
TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
INT64 = (-(2**63), 2**63 - 1)
# Which field names a record, in order of preference. A field qualifies only when every
# record has it, all values are distinct name tokens.
RECORD_KEYS = ("name", "sensor", "sensor_id", "child", "link_name")
PAIR_COLUMNS = ("first", "second")


def _check_token(token: Any, where: str) -> str:
    if not isinstance(token, str) or not TOKEN.match(token):
        raise ValueError(f"{where}: {token!r} is not a ROS 2 parameter name token")
    return token


def _record_keys(records: Sequence[Mapping[str, Any]]) -> tuple[str | None, list[str]]:
    """The field that names each record (left out of its sub-namespace: the key says it),
    and the keys; ``item_<i>`` when no field names every record uniquely."""
    for field in RECORD_KEYS:
        values = [r.get(field) for r in records]
        if all(isinstance(v, str) and TOKEN.match(v) for v in values) and len(set(values)) == len(
            values
        ):
            return field, [str(v) for v in values]
    return None, [f"item_{i}" for i in range(len(records))]


def _scalar(value: Any, where: str) -> Ros2Scalar:
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        if not INT64[0] <= value <= INT64[1]:
            raise ValueError(f"{where}: {value} does not fit an int64 parameter")
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{where}: a non-finite double cannot be a launch parameter")
        return value
    raise ValueError(f"{where}: {type(value).__name__} has no ROS 2 parameter type")


def _scalar_list(items: Sequence[Any], where: str) -> Ros2Value:
    values = [_scalar(v, where) for v in items]
    kinds = {bool if isinstance(v, bool) else type(v) for v in values}
    if kinds <= {int, float} and float in kinds:
        return [float(v) for v in values]
    if len(kinds) != 1:
        names = sorted(k.__name__ for k in kinds)
        raise ValueError(f"{where}: a ROS 2 array holds one type, not {names}")
    return values  # type: ignore[return-value]


def _put(out: dict[str, Ros2Value], name: str, value: Ros2Value) -> None:
    if name in out:
        raise ValueError(f"{name}: two plan values flatten to the same parameter name")
    out[name] = value


def _flatten(value: Any, name: str, out: dict[str, Ros2Value]) -> None:
    if value is None:
        return
    if isinstance(value, Mapping):
        for key, item in value.items():
            token = _check_token(key, name or "parameters")
            _flatten(item, f"{name}.{token}" if name else token, out)
        return
    if isinstance(value, list | tuple):
        if not value:
            return
        if all(isinstance(v, Mapping) for v in value):
            field, keys = _record_keys(value)
            _put(out, f"{name}.names", keys)
            for key, record in zip(keys, value, strict=True):
                rest = {k: v for k, v in record.items() if k != field}
                _flatten(rest, f"{name}.{key}", out)
            return
        if all(isinstance(v, list | tuple) for v in value):
            width = len(value[0])
            if width == 0 or any(len(v) != width for v in value):
                raise ValueError(f"{name}: rows of a table must be non-empty and equally long")
            columns = PAIR_COLUMNS if width == 2 else tuple(f"col_{i}" for i in range(width))
            for i, column in enumerate(columns):
                _put(out, f"{name}.{column}", _scalar_list([row[i] for row in value], name))
            return
        _put(out, name, _scalar_list(value, name))
        return
    _put(out, name, _scalar(value, name))


def to_ros2_parameters(params: Mapping[str, Any]) -> dict[str, Ros2Value]:
    """Flat, sorted ROS 2 parameters for one node's plan params (see the module doc)."""
    out: dict[str, Ros2Value] = {}
    _flatten(params, "", out)
    return dict(sorted(out.items()))


def rule_violations(parameters: Mapping[str, Any]) -> list[str]:
    """Every way ``parameters`` (one Node's, as launch_ros gets them) breaks the rule.

    Independent of ``to_ros2_parameters`` on purpose: tests run it over what the renderers
    actually wrote, read back from the generated files.
    """
    found: list[str] = []

    def leaf(value: Any) -> str | None:
        if isinstance(value, bool | str):
            return None
        if isinstance(value, int):
            return None if INT64[0] <= value <= INT64[1] else "int outside int64"
        if isinstance(value, float):
            return None if math.isfinite(value) else "non-finite double"
        if value is None:
            return "None"
        return f"{type(value).__name__} value"

    def walk(value: Any, name: str) -> None:
        if isinstance(value, Mapping):
            for key, item in value.items():
                if not isinstance(key, str) or not all(TOKEN.match(t) for t in key.split(".")):
                    found.append(f"{name}: bad parameter name {key!r}")
                    continue
                walk(item, f"{name}.{key}" if name else key)
            return
        if isinstance(value, list | tuple):
            if not value:
                found.append(f"{name}: empty list")
                return
            problems = {leaf(v) for v in value} - {None}
            if problems:
                found.append(f"{name}: list with {sorted(str(p) for p in problems)}")
                return
            kinds = {bool if isinstance(v, bool) else type(v) for v in value}
            if len(kinds) > 1 and kinds != {int, float}:
                found.append(f"{name}: mixed list of {sorted(k.__name__ for k in kinds)}")
            return
        problem = leaf(value)
        if problem:
            found.append(f"{name}: {problem}")

    walk(parameters, "")
    return found
