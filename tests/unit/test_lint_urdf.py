"""OR340 and companions (OR344 judged limit, OR345 fold, OR346 name mapping): joints[]
against a file: URDF by FK of joint frames with fixed joints folded, numbers at print
precision. Each test is a text edit of one of the project's own upstream cases."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from openral_cfg.lint.pipeline import LintResult, lint_file
from openral_cfg.lint.urdf_check import find_mapping, same_number

CASES = Path(__file__).resolve().parent.parent / "cases"
FOLD = CASES / "valid" / "up_urdf_fold"  # UR-style, base_link_inertia folded (OR345)
ARM = CASES / "valid" / "up_arm"  # two joints, a fixed hand, a gripper channel


def lint_edited(tmp_path: Path, base: Path, *edits: tuple[str, str],
                urdf: tuple[tuple[str, str], ...] = ()) -> LintResult:
    """Copy a case (named as its folder, so OR337 stays quiet), edit robot.yaml and the
    URDF by text replacement, lint it."""
    robot = tmp_path / base.name
    shutil.copytree(base, robot)
    text = (robot / "robot.yaml").read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    (robot / "robot.yaml").write_text(text)
    (path,) = robot.glob("*.urdf")
    xml = path.read_text()
    for old, new in urdf:
        assert old in xml, old
        xml = xml.replace(old, new)
    path.write_text(xml)
    return lint_file(robot / "robot.yaml", tmp_path)


def found(result: LintResult) -> list[tuple[str, int, int]]:
    return sorted((d.code, d.line, d.col) for d in result.diagnostics)


# --- numbers at print precision ---------------------------------------------------------


@pytest.mark.parametrize(("a", "b", "absolute", "same"), [
    (2.88, 2.8798, 1e-3, True),  # 0.2 mrad
    (3.142, 3.14159, 1e-3, True),  # 0.41 mrad (and 0.013 %)
    (2.09, 2.0, 1e-3, False),
    (0.2, 0.19991, 1e-4, True),  # 0.09 mm
    (0.2, 0.19989, 1e-4, False),  # 0.11 mm
    (150.07, 150.0, 0.0, True),  # 0.047 %
    (150.08, 150.0, 0.0, False),  # 0.053 %
    (12.0, 12.005, 1e-3, True),  # 0.05 % of 12 (6 mrad/s) is looser than 1 mrad/s
])
def test_same_number_is_the_looser_of_absolute_and_0_05_percent(
        a: float, b: float, absolute: float, same: bool) -> None:
    assert same_number(a, b, absolute) is same
    assert same_number(b, a, absolute) is same


# --- name mapping -----------------------------------------------------------------------


def test_a_suffix_on_robot_yaml_names_is_one_mapping() -> None:
    known = frozenset({"base", "link1", "link2", "j1", "j2"})
    m = find_mapping(["base_r", "link1_r", "link2_r", "j1_r"], ["base_r", "link1_r", "link2_r",
                                                              "j1_r", "gripper_r"], known)
    assert m is not None
    assert (m.kind, m.side, m.affix) == ("suffix", "robot.yaml", "_r")
    assert m.pairs == (("base_r", "base"), ("link1_r", "link1"), ("link2_r", "link2"),
                       ("j1_r", "j1"))
    assert m("gripper_r") == "gripper_r"  # not a URDF name: left alone


def test_a_prefix_on_the_urdf_names_is_found_too() -> None:
    known = frozenset({"ur_base", "ur_link1", "ur_link2"})
    m = find_mapping(["base", "link1", "link2"], ["base", "link1", "link2"], known)
    assert m is not None and (m.kind, m.side, m.affix) == ("prefix", "URDF", "ur_")
    assert m("link2") == "ur_link2"


def test_one_odd_name_is_no_mapping() -> None:
    # A typo or a single renamed link is its own finding, not a "consistent" mapping.
    known = frozenset({"base_link", "link1", "hand_link"})
    assert find_mapping(["base_link", "link1", "hand"], ["hand"], known) is None
    # Two names explained out of five the URDF lacks is not "all the names" either.
    assert find_mapping(["x_a", "x_b", "c1", "d1", "e1"], [], frozenset({"a", "b", "z"})) is None


def test_prefixed_joint_and_link_names_are_one_warning(tmp_path: Path) -> None:
    edits = [(f'name: "{n}"', f'name: "left_{n}"') for n in ("joint1", "joint2", "hand_joint")]
    edits += [(f'{k}: "{n}"', f'{k}: "left_{n}"') for k, n in (
        ("parent_link", "base_link"), ("child_link", "link1"), ("parent_link", "link1"),
        ("child_link", "link2"), ("parent_link", "link2"), ("child_link", "hand"),
        ("parent_link", "hand"))]
    edits.append(('base_frame: "base_link"', 'base_frame: "left_base_link"'))
    # The pairs and capsules follow the renamed links (they are not what is tested here).
    text = (ARM / "robot.yaml").read_text()
    tail = text[text.index("sensors:"):]
    renamed = tail.replace('"base_link"', '"left_base_link"').replace(
        "link_name: \"link1\"", "link_name: \"left_link1\"").replace(
        "link_name: \"link2\"", "link_name: \"left_link2\"").replace(
        "link_name: \"hand\"", "link_name: \"left_hand\"").replace(
        "[link1, link2]", "[left_link1, left_link2]").replace(
        "[link2, hand]", "[left_link2, left_hand]").replace('frame_id: "hand"',
                                                            'frame_id: "left_hand"')
    edits.append((tail, renamed))
    edits.append(('  srdf: "file:up_arm.srdf"\n', ""))
    result = lint_edited(tmp_path, ARM, *edits)
    (d,) = result.diagnostics
    assert (d.code, d.severity, d.line, d.col) == ("OR346", "warning", 5, 1)
    assert "prefix 'left_'" in d.message and "(7 names:" in d.message
    assert "left_joint1 -> joint1" in d.message and "left_hand -> hand" in d.message


def test_a_mapping_does_not_hide_a_real_difference(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, CASES / "valid" / "up_urdf_prefix",
                         ("    origin_xyz: [0, 0, 0.3]\n", "    origin_xyz: [0, 0, 0.32]\n"))
    assert found(result) == [("OR340", 26, 5), ("OR346", 7, 1)]
    (err,) = [d for d in result.diagnostics if d.code == "OR340"]
    assert "20.00 mm" in err.message and "posed from 'link1'" in err.message


def test_allowed_pairs_are_read_through_the_mapping_too(tmp_path: Path) -> None:
    # [left_link1, left_hand] is the SRDF's [link1, hand]: no OR341 for the prefix; a pair
    # the SRDF does not disable is still one.
    result = lint_edited(tmp_path, CASES / "valid" / "up_urdf_prefix",
                         ("  - [left_link1, left_hand]\n",
                          "  - [left_link1, left_hand]\n  - [left_base_link, left_hand]\n"))
    assert found(result) == [("OR341", 82, 5), ("OR346", 7, 1)]
    assert "[left_base_link, left_hand]" in result.diagnostics[1].message


# --- the chain by FK --------------------------------------------------------------------


def test_the_unfolded_chain_agrees_without_any_finding(tmp_path: Path) -> None:
    # joints[] carrying the URDF's fixed joint itself: the same chain, nothing to say.
    unfolded = ('  - name: "shoulder_pan_joint"\n    joint_type: "revolute"\n'
                '    parent_link: "base_link"\n    child_link: "shoulder_link"\n'
                '    origin_xyz: [0, 0, 0.1625]\n    origin_rpy: [0, 0, 3.1415927]\n',
                '  - name: "base_link_inertia_joint"\n    joint_type: "fixed"\n'
                '    parent_link: "base_link"\n    child_link: "base_link_inertia"\n'
                '    origin_rpy: [0, 0, 3.1415927]\n'
                '  - name: "shoulder_pan_joint"\n    joint_type: "revolute"\n'
                '    parent_link: "base_link_inertia"\n    child_link: "shoulder_link"\n'
                '    origin_xyz: [0, 0, 0.1625]\n')
    result = lint_edited(tmp_path, FOLD, unfolded,
                         urdf=(("base_link-base_link_inertia", "base_link_inertia_joint"),))
    assert found(result) == []


def test_a_fold_without_the_yaw_is_one_error_on_origin_rpy(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, FOLD, ("    origin_rpy: [0, 0, 3.1415927]\n", ""))
    (d,) = result.diagnostics
    assert (d.code, d.line, d.col) == ("OR340", 16, 5)  # origin_xyz: no origin_rpy key
    assert "0.00 mm / 3141.59 mrad" in d.message
    assert "parent_link 'base_link' where the URDF says 'base_link_inertia'" in d.message
    assert d.hint is not None and "origin_rpy: [0, 0, 3.14159]" in d.hint
    # Its children are compared against their own anchors: not reported again.
    assert d.message.startswith("joint 'shoulder_pan_joint'")


def test_a_rotated_frame_is_reported_on_origin_rpy(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, FOLD, ("    origin_rpy: [1.5708, 0, 0]\n",
                                          "    origin_rpy: [1.5808, 0, 0]\n"))
    (d,) = result.diagnostics[1:]  # after the fold info
    assert (d.code, d.line, d.col) == ("OR340", 26, 5)
    assert "0.00 mm / 10.00 mrad" in d.message


@pytest.mark.parametrize(("edit", "code", "line"), [
    (("    origin_xyz: [-0.425, 0, 0]\n", "    origin_xyz: [-0.4255, 0, 0]\n"), "OR344", 35),
    (("    origin_xyz: [-0.425, 0, 0]\n", "    origin_xyz: [-0.4262, 0, 0]\n"), "OR340", 35),
    (("    origin_rpy: [1.5708, 0, 0]\n", "    origin_rpy: [1.5708, 0, 0.0016]\n"), "OR344", 26),
    (("    origin_rpy: [1.5708, 0, 0]\n", "    origin_rpy: [1.5708, 0, 0.002]\n"), "OR340", 26),
])
def test_frames_beyond_print_precision_within_1_mm_or_0_1_deg_are_judged(
        tmp_path: Path, edit: tuple[str, str], code: str, line: int) -> None:
    # 0.5 mm and 1.6 mrad (what 3.14 for pi is) are warnings; 1.2 mm and 2 mrad errors.
    result = lint_edited(tmp_path, FOLD, edit)
    assert [(d.code, d.line) for d in result.diagnostics[1:]] == [(code, line)]


def test_two_affixes_explaining_as_many_names_are_no_mapping() -> None:
    # A bimanual URDF (left_ and right_) against an unprefixed single arm: ambiguous.
    known = frozenset({"left_a", "left_b", "right_a", "right_b"})
    assert find_mapping(["a", "b"], ["a", "b"], known) is None


def test_rotations_within_one_mrad_are_the_same(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, FOLD, ("    origin_rpy: [1.5708, 0, 0]\n",
                                          "    origin_rpy: [1.5716, 0, 0]\n"))
    assert [d.code for d in result.diagnostics] == ["OR345"]  # 0.8 mrad


def test_a_gripper_channel_is_posed_by_its_child_link(tmp_path: Path) -> None:
    # up_urdf_fk: the channel 'gripper' drives the URDF's finger_link; at the URDF's
    # origin it agrees, and its synthetic [0, 1] range is not compared with 0..0.04 m.
    base = CASES / "invalid" / "up_urdf_fk"
    text = (base / "robot.yaml").read_text()
    anchor = '    child_link: "finger_link"\n'
    result = lint_edited(tmp_path, base, ("name: \"up_urdf_fk\"", "name: \"up_urdf_fk\""),
                         (anchor, anchor + "    origin_xyz: [0, 0, 0.05]\n"))
    assert "finger_link" in text
    assert found(result) == []


def test_a_joint_on_another_movable_link_is_an_error_on_parent_link(tmp_path: Path) -> None:
    # hand hangs off link1 here, off link2 (after joint2) in the URDF.
    result = lint_edited(tmp_path, ARM, ('    parent_link: "link2"\n    child_link: "hand"\n',
                                         '    parent_link: "link1"\n    child_link: "hand"\n'))
    (d,) = result.diagnostics
    assert (d.code, d.line, d.col) == ("OR340", 37, 5)
    assert "after the joint producing 'link1' here but after the joint producing 'link2'" \
        in d.message


def test_a_mount_folded_into_joint1_is_the_same_chain(tmp_path: Path) -> None:
    # The URDF is rooted at arm_base, which upstream mounts 0.05 m above base_link; joints[]
    # starts joint1 at base_link with the mount folded in (0.05 + 0.1).
    result = lint_edited(
        tmp_path, ARM,
        ('    ref: "file:up_arm.urdf"\n', '    ref: "file:up_arm.urdf"\n    root_frame: '
         '"arm_base"\n    base_to_root_xyz_rpy: [0, 0, 0.05, 0, 0, 0]\n'),
        ("    origin_xyz: [0, 0, 0.1]\n", "    origin_xyz: [0, 0, 0.15]\n"),
        ('  srdf: "file:up_arm.srdf"\n', ""),
        urdf=(('link name="base_link"', 'link name="arm_base"'),
              ('parent link="base_link"', 'parent link="arm_base"')))
    assert [(d.code, d.line) for d in result.diagnostics] == [("OR342", 9), ("OR345", 14)]
    assert "'base_link -> arm_base (base_to_root_xyz_rpy)' is folded" in \
        result.diagnostics[1].message


# --- limits -----------------------------------------------------------------------------


@pytest.mark.parametrize(("velocity", "code"), [
    ("1.9", None),  # tighter: conservative, nothing to say
    ("2.0005", None),  # 0.5 mrad/s: print precision
    ("2.3", "OR344"),  # 15 % exactly: a person judges
    ("2.32", "OR340"),  # 16 %: a real difference
])
def test_velocity_limit_bands(tmp_path: Path, velocity: str, code: str | None) -> None:
    result = lint_edited(tmp_path, ARM, ("    velocity_limit: 2.0\n",
                                         f"    velocity_limit: {velocity}\n"))
    assert [(d.code, d.line) for d in result.diagnostics] == ([(code, 17)] if code else [])


def test_position_limits_are_judged_against_the_half_range(tmp_path: Path) -> None:
    # [-2.5, 2.5]: half-range 2.5; 2.8 is 12 % beyond (a warning), 2.9 is 16 % (an error),
    # and the worse bound decides.
    warn = lint_edited(tmp_path / "a", ARM, ("[-2.5, 2.5]", "[-2.5, 2.8]"))
    err = lint_edited(tmp_path / "b", ARM, ("[-2.5, 2.5]", "[-2.6, 2.9]"))
    assert [(d.code, d.severity, d.line) for d in warn.diagnostics] == [("OR344", "warning", 16)]
    assert [(d.code, d.severity, d.line) for d in err.diagnostics] == [("OR340", "error", 16)]
    assert "by 16% of its half-range" in err.diagnostics[0].message


def test_effort_limit_is_compared_too(tmp_path: Path) -> None:
    result = lint_edited(tmp_path, ARM, ("    effort_limit: 10.0\n", "    effort_limit: 12.5\n"))
    (d,) = result.diagnostics
    assert (d.code, d.line) == ("OR340", 18)
    assert "effort_limit 12.5 is looser than the URDF's 10 N·m by 25%" in d.message


def test_the_hinted_rpy_is_the_rotation_including_gimbal_lock() -> None:
    # The OR340 hint prints the origin_rpy that poses the URDF's frame: _rpy must invert
    # rpy_to_matrix everywhere, pitch = ±pi/2 included.
    import math

    import numpy as np

    from openral_cfg.geometry import rpy_to_matrix
    from openral_cfg.lint.urdf_check import _angle, _rpy

    rng = np.random.default_rng(1)
    for k in range(400):
        rpy = rng.uniform(-math.pi, math.pi, 3)
        if k % 4 == 0:
            rpy[1] = math.copysign(math.pi / 2, rpy[1])
        r = rpy_to_matrix(rpy)
        assert _angle(r.T @ rpy_to_matrix(_rpy(r))) < 1e-9
    assert _angle(rpy_to_matrix((0.0, 0.0, 1e-6))) == pytest.approx(1e-6, rel=1e-6)
