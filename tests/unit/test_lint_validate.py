"""validate(): every pydantic error becomes a Diagnostic at its key, in one pass."""

from __future__ import annotations

from pathlib import Path

import pytest

from openral_cfg.description.loader import load
from openral_cfg.description.validate import dotted, validate
from openral_cfg.diagnostics import Diagnostic

HEAD = "schema_version: 1\nname: r\nembodiment_kind: other\n"


def check(tmp_path: Path, body: str, head: str = HEAD) -> list[Diagnostic]:
    path = tmp_path / "robot.yaml"
    path.write_text(head + body)
    doc = load(path).doc
    assert doc is not None
    result = validate(doc)
    assert (result.description is None) == bool(result.diagnostics)
    return list(result.diagnostics)


def brief(found: list[Diagnostic]) -> list[tuple[str, int, int]]:
    return [(d.code, d.line, d.col) for d in found]


def test_minimal_description_validates(tmp_path: Path) -> None:
    assert check(tmp_path, "") == []


def test_unknown_key_in_a_tagged_union_gets_did_you_mean(tmp_path: Path) -> None:
    found = check(
        tmp_path,
        "collision_geometry:\n  - link_name: base_link\n"
        "    shape: {shape: capsule, radius_m: 0.1, lenght_m: 0.2}\n",
    )
    assert [d.code for d in found] == ["OR203", "OR201"]  # the real key missing, and the typo
    unknown = found[1]
    assert (unknown.line, unknown.col) == (6, 44)
    assert unknown.hint == "did you mean 'length_m'?"


def test_unknown_key_without_a_close_match_lists_the_keys(tmp_path: Path) -> None:
    (d,) = check(tmp_path, "safety: {colour: red}\n")
    assert d.code == "OR201" and d.hint is not None and d.hint.startswith("allowed keys: ")
    assert "max_joint_speed_factor" in d.hint


def test_missing_field_points_at_the_parent(tmp_path: Path) -> None:
    found = check(tmp_path, "sensors:\n  - name: cam\n    frame_id: f\n    rate_hz: 5.0\n")
    assert brief(found) == [("OR203", 5, 5)]
    assert "modality" in found[0].message


def test_missing_top_level_field(tmp_path: Path) -> None:
    assert brief(check(tmp_path, "", head="schema_version: 1\nname: r\n")) == [("OR203", 1, 1)]


@pytest.mark.parametrize(
    ("body", "code"),
    [
        ("base_frame: 3\n", "OR202"),
        ('safety: {max_joint_speed_factor: "0.5"}\n', "OR202"),  # strict: no text numbers
        ("safety: {world_voxel_max_cells: true}\n", "OR202"),  # strict: no bool for int
        ("safety: {world_voxel_max_cells: 1.5}\n", "OR202"),
        ("safety: {max_joint_speed_factor: 0}\n", "OR204"),
        ("safety: {world_voxel_deadline_s: .inf}\n", "OR204"),
        ("base_frame: base-link\n", "OR205"),
        ("sim: {mjcf: m.xml, base_body: b, home_joint_positions: {bad-name: 0.0}}\n", "OR205"),
        ("embodiment_kind_x: 1\n", "OR201"),
        ("joints: {}\n", "OR202"),
        ("sim: {mjcf: m.urdf, base_body: b}\n", "OR207"),
    ],
)
def test_error_kinds(tmp_path: Path, body: str, code: str) -> None:
    found = check(tmp_path, body)
    assert [d.code for d in found] == [code]
    assert found[0].line == 4


def test_choices_are_listed(tmp_path: Path) -> None:
    (d,) = check(tmp_path, "", head="schema_version: 1\nname: r\nembodiment_kind: robot\n")
    assert d.code == "OR206" and d.line == 3
    assert d.hint is not None and "'mobile_manipulator'" in d.hint


def test_schema_version(tmp_path: Path) -> None:
    for version in ("2", '"1"', "true", "[1]"):
        found = check(
            tmp_path, "", head=f"schema_version: {version}\nname: r\nembodiment_kind: other\n"
        )
        assert brief(found) == [("OR208", 1, 1)]


def test_short_tuple_is_a_type_error(tmp_path: Path) -> None:
    found = check(
        tmp_path,
        "joints:\n  - {name: j, joint_type: fixed, parent_link: a, "
        "child_link: b, origin_xyz: [1, 2]}\n",
    )
    assert [(d.code, d.line) for d in found] == [("OR202", 5)]


def test_all_errors_in_one_pass(tmp_path: Path) -> None:
    found = check(
        tmp_path,
        "base_frame: 1x\nsafety: {max_joint_speed_factor: 2}\nfoo: 1\n"
        "sensors: [{name: c, modality: sonar, frame_id: f, rate_hz: 1.0}]\n",
    )
    assert sorted(d.code for d in found) == ["OR201", "OR204", "OR205", "OR206"]


def test_float_schema_version_is_one_like_json_schema_says(tmp_path: Path) -> None:
    assert check(tmp_path, "", head="schema_version: 1.0\nname: r\nembodiment_kind: other\n") == []


def test_dotted() -> None:
    assert dotted(("sensors", 0, "intrinsics", "fx")) == "sensors[0].intrinsics.fx"
    assert dotted(()) == "top level"
