"""Rendering a compiled plan to every format."""

from __future__ import annotations

import ast
import json

import pytest
import yaml
from robot_fixtures import fixture_robot

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.compiler.plan import RuntimePlan, plan_to_json
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.render import FORMATS, dot_quote, mermaid_label, one_line, py_literal, render


def _plan(name: str = "twocam", **flags: object) -> RuntimePlan:
    description, mjcf = fixture_robot(name)
    if description.sim is None:
        flags.setdefault("scene", None)
    plan = compile_plan(description, mjcf, LaunchOptions(**flags), f"{name}/robot.yaml").plan
    assert plan is not None
    return plan


FULL = {"enable_octomap": True, "enable_object_detector": True}


def test_every_format_renders() -> None:
    plan = _plan(**FULL)
    for fmt in FORMATS:
        assert render(plan, fmt).endswith("\n")
    with pytest.raises(KeyError):
        render(plan, "html")


def test_json_and_yaml_are_the_plan() -> None:
    plan = _plan(**FULL)
    assert render(plan, "json") == plan_to_json(plan)
    assert yaml.safe_load(render(plan, "yaml")) == json.loads(plan_to_json(plan))
    assert RuntimePlan.model_validate_json(render(plan, "json")) == plan


def test_launch_file_starts_every_component() -> None:
    # Issue 13 changed this: each component is an `openral node KIND` process
    # (ExecuteProcess), and robot_state_publisher is the one launch_ros Node.
    plan = _plan(**FULL)
    text = render(plan, "launch")
    first = text.splitlines()[0]
    assert first == (
        f"# generated from robots/twocam/robot.yaml, plan {plan.plan_hash}; do not edit"
    )
    tree = ast.parse(text)

    def calls(name: str) -> list[ast.Call]:
        return [
            n
            for n in ast.walk(tree)
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == name
        ]

    processes = calls("ExecuteProcess")
    names = [next(k.value.value for k in n.keywords if k.arg == "name") for n in processes]
    # The sensor bridge runs inside the simulator's `openral node mujoco_sim` process
    # (issue 13, part 2: it renders that process's MuJoCo world), so it has no process.
    own = [c for c in plan.components if c.kind != "sim_sensor_bridge"]
    assert names == [c.name for c in own]
    cmds = [ast.unparse(next(k.value for k in n.keywords if k.arg == "cmd")) for n in processes]
    assert cmds == [
        f"['openral', 'node', {c.kind!r}, '--plan', plan, '--plan-hash', PLAN_HASH]"
        for c in own
    ]
    nodes = calls("Node")
    assert [ast.literal_eval(next(k.value for k in n.keywords if k.arg == "package"))
            for n in nodes] == ["robot_state_publisher"]
    assert f"PLAN_HASH = {plan.plan_hash!r}" in text
    assert "from launch import LaunchDescription" in text
    assert "from launch_ros.actions import Node" in text


def test_dot_and_mermaid_show_every_component_and_topic() -> None:
    plan = _plan(**FULL)
    dot, mermaid = render(plan, "dot"), render(plan, "mermaid")
    for c in plan.components:
        assert f'label="{c.name}"' in dot
        assert f'["{c.name}"]' in mermaid
    assert 'label="/openral/world_voxels"' in dot
    assert dot.startswith("// generated") and mermaid.startswith("%% generated")


def test_summary_explains_the_choice_and_the_posture() -> None:
    text = render(_plan(**FULL), "summary")
    assert "cam_north on /openral/cameras/cam_north/image" in text
    assert "first liftable RGB camera" in text
    assert "cam_south: liftable" in text
    assert "gripper_cam: framed_on_robot_link" in text
    assert "checks: envelope, self_collision + world_voxel" in text
    base = render(_plan(enable_octomap=True, enable_octomap_kernel_check=False), "summary")
    assert "checks: envelope, self_collision (= baseline)" in base
    assert "world voxel check: off" in base
    assert "object_detector" not in base


def test_summary_shows_warnings_and_external_topics() -> None:
    warned = render(_plan("bare_arm", enable_octomap=True), "summary")
    assert "OR406" in warned
    hw = render(_plan("hw_rover"), "summary")
    assert "external topics (hardware drivers must publish):" in hw
    assert "  /openral/joint_states" in hw


def test_py_literal_round_trips_plain_data() -> None:
    value = {"a": [1, 2.5, None, True], "b": ("x",), "c": {"d": 'it\'s "q"'}, "e": ()}
    assert ast.literal_eval(py_literal(value)) == value
    with pytest.raises(ValueError):
        py_literal(float("inf"))
    with pytest.raises(TypeError):
        py_literal(object())


def test_quoting_filters() -> None:
    assert dot_quote('a"b\\c\nd') == '"a\\"b\\\\c\\nd"'
    assert mermaid_label('a"b]\n') == '"a#34;b#93;#10;"'
    assert one_line("a\nb\rc\x1b[31m") == "a b c [31m"
