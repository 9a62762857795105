"""Every case in tests/cases runs through lint_file and yields exactly its expected
(code, line) findings; every case that loads is also checked against the generated JSON
Schema, so the pydantic models and schemas/robot.schema.json cannot drift apart."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import jsonschema
import pytest

from openral_cfg.description.loader import load
from openral_cfg.diagnostics import CODES
from openral_cfg.lint.pipeline import lint_file

CASES = Path(__file__).parent / "cases"
SCHEMAS = Path(__file__).parent.parent / "schemas"
SCHEMA = SCHEMAS / "robot.schema.json"
UPSTREAM_SCHEMA = SCHEMAS / "robot-0.2.schema.json"
ANY_SCHEMA = SCHEMAS / "robot-any.schema.json"
INVALID = sorted(p for p in (CASES / "invalid").iterdir() if p.is_dir())
VALID = sorted(p for p in (CASES / "valid").iterdir() if p.is_dir())
# Schema-level codes the JSON Schema can express too. OR207 (model validators) cannot be
# written as JSON Schema, so a case whose only schema finding is OR207 may pass it.
SCHEMA_CODES = {"OR201", "OR202", "OR203", "OR204", "OR205", "OR206", "OR208"}
MARKER = Path("/tmp/openral_pwned_marker")  # what the python_tag case would create


def expected(case: Path) -> Counter[tuple[str | int, ...]]:
    """``CODE:LINE`` or ``CODE:LINE:COL`` per line; one form per file (with columns,
    every finding's column is compared too)."""
    pairs: Counter[tuple[str | int, ...]] = Counter()
    for raw in (case / "expected.txt").read_text().splitlines():
        if raw.strip() and not raw.startswith("#"):
            code, *where = raw.strip().split(":")
            pairs[(code, *(int(v) for v in where))] += 1
    assert len({len(k) for k in pairs}) <= 1, f"{case.name}: mixed CODE:LINE and CODE:LINE:COL"
    return pairs


def found(case: Path, with_col: bool = False) -> Counter[tuple[str | int, ...]]:
    return Counter((d.code, d.line, d.col) if with_col else (d.code, d.line)
                   for d in lint_file(case / "robot.yaml").diagnostics)


def _with_col(want: Counter[tuple[str | int, ...]]) -> bool:
    return any(len(k) == 3 for k in want)


class _BySchemaVersion:
    """Editors pick the schema by schema_version: 1 is format 1's, anything else (the
    string "0.2", or no key) the upstream format's. The picking is done by
    robot-any.schema.json itself; the two direct schemas must agree with it."""

    def __init__(self) -> None:
        self.format1 = jsonschema.Draft202012Validator(json.loads(SCHEMA.read_text()))
        self.upstream = jsonschema.Draft202012Validator(json.loads(UPSTREAM_SCHEMA.read_text()))
        self.any = jsonschema.Draft202012Validator(json.loads(ANY_SCHEMA.read_text()))

    def iter_errors(self, data: object) -> list[jsonschema.ValidationError]:
        version = data.get("schema_version") if isinstance(data, dict) else None
        upstream = version == "0.2" or (isinstance(data, dict) and "schema_version" not in data)
        direct = list((self.upstream if upstream else self.format1).iter_errors(data))
        assert bool(direct) == bool(list(self.any.iter_errors(data))), "robot-any disagrees"
        return direct


@pytest.fixture(scope="module")
def validator() -> _BySchemaVersion:
    return _BySchemaVersion()


def test_there_are_enough_cases() -> None:
    assert len(INVALID) >= 25
    assert len(VALID) >= 3


def test_cases_cover_every_lint_and_load_code() -> None:
    # Valid cases count too: OR209 (no schema_version) and OR210 (a key upstream drops)
    # are an info and a warning on files that load.
    covered = {code for case in INVALID + VALID for code, *_ in expected(case)}
    wanted = {c for c in CODES if c[:3] in ("OR1", "OR2", "OR3")}
    # OR110 (missing path) and OR318 (--strict) are CLI-level: see test_cli_lint.py;
    # OR101 (> 1 MiB) is generated in test_loader.py rather than committed.
    assert wanted - covered == {"OR101", "OR110", "OR318"}


@pytest.mark.parametrize("case", INVALID, ids=lambda p: p.name)
def test_invalid_case(case: Path) -> None:
    MARKER.unlink(missing_ok=True)
    want = expected(case)
    assert want, f"{case.name}: an invalid case needs expected findings"
    assert found(case, _with_col(want)) == want
    assert not MARKER.exists(), "a YAML tag was executed"


@pytest.mark.parametrize("case", VALID, ids=lambda p: p.name)
def test_valid_case(case: Path) -> None:
    result = lint_file(case / "robot.yaml")
    assert not [d for d in result.diagnostics if d.is_error]
    assert result.description is not None
    want = expected(case)
    assert found(case, _with_col(want)) == want  # warnings/infos a valid case may carry


@pytest.mark.parametrize("case", VALID, ids=lambda p: p.name)
def test_valid_case_passes_json_schema(
    case: Path, validator: _BySchemaVersion
) -> None:
    doc = load(case / "robot.yaml").doc
    assert doc is not None
    assert [e.message for e in validator.iter_errors(doc.data)] == []


@pytest.mark.parametrize(
    "case",
    [c for c in INVALID if {code for code, *_ in expected(c)} & SCHEMA_CODES],
    ids=lambda p: p.name,
)
def test_schema_invalid_case_fails_json_schema(
    case: Path, validator: _BySchemaVersion
) -> None:
    doc = load(case / "robot.yaml").doc
    assert doc is not None
    assert list(validator.iter_errors(doc.data)), "pydantic rejects it; so must the schema"


@pytest.mark.parametrize(
    "case",
    [c for c in INVALID if all(code[:3] == "OR3" for code, *_ in expected(c))],
    ids=lambda p: p.name,
)
def test_lint_only_case_passes_json_schema(
    case: Path, validator: _BySchemaVersion
) -> None:
    """Semantic findings are not schema findings: the schema accepts these files."""
    doc = load(case / "robot.yaml").doc
    assert doc is not None
    assert [e.message for e in validator.iter_errors(doc.data)] == []
