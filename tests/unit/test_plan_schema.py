"""schemas/plan.schema.json: committed file == generated from RuntimePlan, and every
snapshot plan validates against it (so tools reading plan files can rely on the schema)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator

from openral_cfg.commands.schema import SCHEMAS, render

ROOT = Path(__file__).resolve().parents[2]
SCHEMA_FILE = ROOT / "schemas" / "plan.schema.json"
# Compiled plans only: a rejected combination is stored as {"rejected": [codes], ...}.
PLANS = [
    p
    for p in sorted((ROOT / "tests" / "snapshots" / "plans").glob("*.json"))
    if "rejected" not in json.loads(p.read_text(encoding="utf-8"))
]


def test_committed_plan_schema_is_generated() -> None:
    assert SCHEMA_FILE.read_text(encoding="utf-8") == render(SCHEMAS["plan.schema.json"]()), (
        "schemas/plan.schema.json is out of date; regenerate with `openral schema`"
    )


def test_plan_schema_is_a_valid_schema() -> None:
    Draft202012Validator.check_schema(json.loads(SCHEMA_FILE.read_text(encoding="utf-8")))


def test_there_are_plans_to_validate() -> None:
    assert len(PLANS) >= 4


@pytest.mark.parametrize("path", PLANS, ids=lambda p: p.stem)
def test_snapshot_plans_validate(path: Path) -> None:
    data = json.loads(path.read_text(encoding="utf-8"))
    validator = Draft202012Validator(json.loads(SCHEMA_FILE.read_text(encoding="utf-8")))
    errors = [e.message for e in validator.iter_errors(data)]
    assert errors == []


def test_schema_rejects_an_unknown_field() -> None:
    plan = json.loads(PLANS[0].read_text(encoding="utf-8"))
    plan["kernel"]["skip_checks"] = True
    validator = Draft202012Validator(json.loads(SCHEMA_FILE.read_text(encoding="utf-8")))
    assert list(validator.iter_errors(plan))
