"""Each lint rule on a one-line edit of the tiny_arm case (tests/cases/valid/tiny_arm)."""

from __future__ import annotations

import copy
import shutil
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from openral_cfg.description.loader import load
from openral_cfg.description.models import RobotDescription
from openral_cfg.diagnostics import CODES
from openral_cfg.lint.cameras import is_liftable
from openral_cfg.lint.pipeline import LintResult, find_robot_files, lint_file
from openral_cfg.lint.rules import RULES

BASE = Path(__file__).resolve().parent.parent / "cases" / "valid" / "tiny_arm"


def lint_edited(
    tmp_path: Path, *edits: tuple[str, str], xml: tuple[str, str] | None = None
) -> LintResult:
    """Copy tiny_arm into tmp_path, apply text replacements, lint it."""
    robot = tmp_path / "tiny_arm"
    shutil.copytree(BASE, robot)
    text = (robot / "robot.yaml").read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    (robot / "robot.yaml").write_text(text)
    if xml is not None:
        mjcf = (robot / "tiny_arm.xml").read_text()
        assert xml[0] in mjcf, xml[0]
        (robot / "tiny_arm.xml").write_text(mjcf.replace(xml[0], xml[1], 1))
    return lint_file(robot / "robot.yaml", tmp_path)


def codes(result: LintResult) -> list[str]:
    return [d.code for d in result.diagnostics]


def test_base_case_is_clean_and_has_facts(tmp_path: Path) -> None:
    result = lint_edited(tmp_path)
    assert result.diagnostics == ()
    assert isinstance(result.description, RobotDescription)
    assert result.mjcf is not None
    assert result.mjcf.path == "tiny_arm/tiny_arm.xml"  # relative to the robots dir
    assert {c.name for c in result.mjcf.cameras} == {"front", "depth_cam", "wrist_cam"}
    assert result.mjcf.camera("front") is not None
    assert result.mjcf.camera("front").fovy_deg == 45.0  # type: ignore[union-attr]
    assert result.mjcf.camera("wrist_cam").body == "tool"  # type: ignore[union-attr]
    assert {"j1", "j2"} <= set(result.mjcf.joints)
    assert {"base", "arm_link1", "arm_link2", "tool"} <= set(result.mjcf.bodies)


def test_every_rule_has_a_known_code() -> None:
    assert set(RULES) <= set(CODES)


def test_findings_carry_position_and_hint(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, ("      mjcf_camera: front\n", "      mjcf_camera: fron\n"))
    (d,) = [d for d in result.diagnostics if d.code == "OR306"]
    assert d.path.endswith("tiny_arm/robot.yaml")
    assert (d.line, d.col) == (49, 7)
    assert d.hint == "cameras in the MJCF: depth_cam, front, wrist_cam"


def test_depth_sensor_names_a_missing_camera_too(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, ("{mjcf_camera: depth_cam}", "{mjcf_camera: nope}"))
    assert codes(result) == ["OR306"]


def test_fovy_within_one_percent_is_fine(tmp_path: Path) -> None:
    # 579.4113 * 1.009 = 584.63: inside the 1 % tolerance
    assert codes(lint_edited(tmp_path, ("      fy: 579.4113\n", "      fy: 584.63\n"))) == []


def test_fx_is_held_to_square_pixels(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, ("      fx: 579.4113\n", "      fx: 700.0\n"))
    assert [(d.code, d.line) for d in result.diagnostics] == [("OR307", 43)]


def test_principal_point_on_the_edge_is_inside(tmp_path: Path) -> None:
    assert codes(lint_edited(tmp_path, ("      cx: 320.0\n", "      cx: 640.0\n"))) == []


def test_optical_rgb_without_mjcf_camera_is_fine_on_real_hardware(tmp_path: Path) -> None:
    text = (BASE / "robot.yaml").read_text()
    text = text[: text.index("sim:")].replace("    metadata:\n      mjcf_camera: front\n", "")
    path = tmp_path / "real" / "robot.yaml"
    path.parent.mkdir()
    path.write_text(text.replace("    sim_joint_name:", "    # sim_joint_name:"))
    result = lint_file(path)
    assert codes(result) == []
    assert result.description is not None
    camera = result.description.sensors[0]
    assert is_liftable(camera, result.description, None)


def test_eye_in_hand_camera_on_a_link_is_valid_but_not_liftable(tmp_path: Path) -> None:
    result = lint_edited(
        tmp_path, ("    frame_id: front_camera_optical_frame\n", "    frame_id: tool\n")
    )
    assert codes(result) == ["OR314"]
    assert result.diagnostics[0].severity == "warning"


def test_map_frame_name_is_global_too(tmp_path: Path) -> None:
    result = lint_edited(
        tmp_path,
        ("base_frame: base_link\n", "base_frame: base_link\nmap_frame: earth\n"),
        ("    frame_id: front_depth_optical_frame\n", "    frame_id: earth\n"),
    )
    assert codes(result) == ["OR304"]


def test_mjcf_rules_skip_without_mjcf(tmp_path: Path) -> None:
    # The MJCF does not compile: OR316 only, not a cascade of OR306/OR309/OR313/OR314.
    result = lint_edited(tmp_path, xml=("</mujoco>", "</mujoc>"))
    assert codes(result) == ["OR316"]
    assert result.mjcf is None and result.description is not None


def test_compile_error_names_the_file(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, xml=('type="hinge"', 'type="hing"'))
    (d,) = result.diagnostics
    assert "tiny_arm/tiny_arm.xml" in d.message and "hing" in d.message


def test_two_copies_share_one_compile(tmp_path: Path) -> None:
    from openral_cfg.description import mjcf

    before = len(mjcf._CACHE)
    for name in ("a", "b", "c"):
        shutil.copytree(BASE, tmp_path / name)
    found = [lint_file(p, tmp_path) for p in find_robot_files([tmp_path])]
    assert len(found) == 3 and all(r.diagnostics == () for r in found)
    assert len(mjcf._CACHE) - before <= 1
    assert [r.mjcf.path for r in found if r.mjcf] == [
        "a/tiny_arm.xml",
        "b/tiny_arm.xml",
        "c/tiny_arm.xml",
    ]


def test_find_robot_files(tmp_path: Path) -> None:
    (tmp_path / "x" / "y").mkdir(parents=True)
    (tmp_path / "x" / "y" / "robot.yaml").write_text("")
    (tmp_path / "x" / "other.yaml").write_text("")
    given = tmp_path / "missing.yaml"
    assert find_robot_files([tmp_path, given, tmp_path]) == [
        tmp_path / "x" / "y" / "robot.yaml",
        given,
    ]


def test_sim_joint_hint_suggests_close_name(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, ("    sim_joint_name: j1\n", "    sim_joint_name: j11\n"))
    (d,) = result.diagnostics
    assert d.code == "OR309" and d.hint == "did you mean 'j1'?"


def test_allowed_pair_reports_each_unknown_name(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, ("  - [link1, link2]\n", "  - [lnk1, lnk2]\n"))
    assert [(d.code, d.col) for d in result.diagnostics] == [("OR312", 6), ("OR312", 12)]


_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from(["base_link", "link1", "tool", "front", "j1", "world", "x_optical_frame"])
    | st.text(max_size=10),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=8,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_pipeline_never_raises_on_mutated_descriptions(
    tmp_path_factory: pytest.TempPathFactory, data: st.DataObject
) -> None:
    doc = load(BASE / "robot.yaml").doc
    assert doc is not None
    tree = copy.deepcopy(doc.data)
    where = data.draw(st.sampled_from(sorted((p for p in doc.positions if p), key=repr)))
    node = tree
    for part in where[:-1]:
        node = node[part]
    node[where[-1]] = data.draw(_VALUES)
    folder = tmp_path_factory.mktemp("mutant")
    shutil.copy(BASE / "tiny_arm.xml", folder / "tiny_arm.xml")
    (folder / "robot.yaml").write_text(yaml.safe_dump(tree, sort_keys=False))
    result = lint_file(folder / "robot.yaml")
    assert all(d.code in CODES for d in result.diagnostics)
