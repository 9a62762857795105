"""Hostile strings: refused at validation, and harmless even if a plan carries them.

(a) every user-controllable name is a RosName, so validation and compile refuse them;
(b) a plan built with model_construct (no validation at all) still renders to Python that
parses and calls only what the template calls, and to DOT/Mermaid with no injected line.
"""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from typing import Any

import pytest
import yaml
from pydantic import ValidationError
from robot_fixtures import fixture_robot

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.compiler.plan import ComponentNode, RobotRef, RuntimePlan
from openral_cfg.contracts.options import LaunchOptions, Override
from openral_cfg.description.models import RobotDescription
from openral_cfg.diagnostics import Diagnostic
from openral_cfg.kinds.cameras import DetectionCamera, RejectedCamera, TfBroadcast
from openral_cfg.render import render
from openral_cfg.ros2.urdf import Ros2RenderError

HOSTILE = (
    "evil'\"\n\"\"\"\n{{ 7*7 }}{% if 1 %}x{% endif %}__import__('os').system('id')"
    '# c \\ \\n\r\n\x0c\u2028\u202e]--> t0\n}\n-> "c0";\n  c9["pwn"]'
)



# --- (a) validation refuses hostile names -------------------------------------------------


@pytest.mark.parametrize(
    "where",
    [
        ("name",),
        ("base_frame",),
        ("sensors", 1, "name"),
        ("sensors", 1, "frame_id"),
        ("sensors", 1, "metadata", "mjcf_camera"),
        ("joints", 0, "name"),
        ("joints", 0, "child_link"),
        ("collision_geometry", 0, "link_name"),
        ("sim", "base_body"),
    ],
)
def test_descriptions_refuse_hostile_names(where: tuple[Any, ...]) -> None:
    description, _ = fixture_robot("twocam")
    data = description.model_dump()
    target = data
    for key in where[:-1]:
        target = target[key]
    target[where[-1]] = HOSTILE
    with pytest.raises(ValidationError):
        RobotDescription.model_validate(data)


def test_options_and_overrides_refuse_hostile_values() -> None:
    with pytest.raises(ValidationError):
        LaunchOptions(scene=HOSTILE)
    description, mjcf = fixture_robot("twocam")
    for override in (
        Override(component=HOSTILE, param="rate_hz", value="1"),
        Override(component="mujoco_sim", param=HOSTILE, value="1"),
        Override(component="mujoco_sim", param="rate_hz", value=HOSTILE),
    ):
        result = compile_plan(
            description, mjcf, LaunchOptions(overrides=(override,)), "twocam/robot.yaml"
        )
        assert result.plan is None
        assert {d.code for d in result.diagnostics} <= {"OR407", "OR408"}


# --- (b) the renderer is safe on a plan nobody validated ------------------------------------


def _hostile_params() -> dict[str, Any]:
    return {HOSTILE: HOSTILE, "nested": {HOSTILE: [HOSTILE, 1.5, None, True]}, "t_topic": HOSTILE}


def _values_only(params: dict[str, Any]) -> dict[str, Any]:
    # Hostile text where a ROS 2 format has a place for it (string values); keys and
    # types stay ones a ROS 2 rendering accepts, so the renderers must quote, not refuse.
    return {**params, "t_topic": HOSTILE, "nested": {"label": HOSTILE, "xs": [HOSTILE, "b"]}}


def hostile_plan(*, ros2_renderable: bool = False) -> RuntimePlan:
    """Hostile text everywhere; with ``ros2_renderable`` only where a ROS 2 rendering can
    hold text at all (the robot name and the joint tree stay ROS names: a URDF refuses)."""
    description, mjcf = fixture_robot("twocam")
    options = LaunchOptions(
        enable_octomap=True,
        enable_object_detector=True,
        overrides=(Override(component="octomap_server", param="implementation", value="ros2"),)
        if ros2_renderable
        else (),
    )
    plan = compile_plan(description, mjcf, options, "twocam/robot.yaml").plan
    assert plan is not None
    components = tuple(
        ComponentNode.model_construct(
            name=f"{c.name}{HOSTILE}",
            kind=c.kind,
            params=_values_only({**c.params, "cloud_topic": HOSTILE} if c.kind == "octomap_server"
                                else c.params)
            if ros2_renderable
            else {**c.params, **_hostile_params()},
            publishes=(*c.publishes, HOSTILE),
            subscribes=(*c.subscribes, f"/{HOSTILE}"),
        )
        for c in plan.components
    )
    det = plan.detection_camera
    assert det is not None
    return RuntimePlan.model_construct(
        **{
            **dict(plan),
            "robot": RobotRef.model_construct(
                **{
                    **dict(plan.robot),
                    "name": plan.robot.name if ros2_renderable else HOSTILE,
                    "description_path": HOSTILE,
                }
            ),
            "options": LaunchOptions.model_construct(
                **{
                    **dict(plan.options),
                    "overrides": (
                        Override.model_construct(component=HOSTILE, param=HOSTILE, value=HOSTILE),
                    ),
                }
            ),
            "scene": HOSTILE,
            "detection_camera": DetectionCamera.model_construct(
                **{**dict(det), "sensor_id": HOSTILE, "image_topic": HOSTILE, "frame_id": HOSTILE}
            ),
            "rejected_cameras": (
                RejectedCamera.model_construct(sensor=HOSTILE, reason=HOSTILE, detail=HOSTILE),
            ),
            "liftable_cameras": (HOSTILE,),
            "tf_broadcasts": (
                TfBroadcast.model_construct(
                    parent=HOSTILE, child=HOSTILE, sensor=HOSTILE, mjcf_camera=HOSTILE
                ),
            ),
            "components": components,
            "external_topics": (HOSTILE,),
            "diagnostics": (
                Diagnostic.model_construct(
                    code=HOSTILE, severity="warning", path=HOSTILE, message=HOSTILE, hint=HOSTILE
                ),
            ),
            "plan_hash": HOSTILE,
        }
    )


def test_ros2_formats_refuse_what_they_cannot_hold() -> None:
    # A hostile robot name, hostile parameter names and mixed lists have no ROS 2 form:
    # refused with a code (the CLI prints it, writes nothing), never stringified.
    plan = hostile_plan()
    for fmt in ("launch", "urdf", "ros2-params"):
        with pytest.raises(Ros2RenderError) as caught:
            render(plan, fmt)
        assert caught.value.code == "OR460"


def test_launch_file_parses_and_calls_only_the_template_calls() -> None:
    plan = hostile_plan(ros2_renderable=True)
    text = render(plan, "launch")
    tree = ast.parse(text)
    calls = {
        n.func.id if isinstance(n.func, ast.Name) else ast.dump(n.func)
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
    }
    assert calls == {
        "LaunchDescription", "DeclareLaunchArgument", "LaunchConfiguration", "ExecuteProcess",
        "Node",
    }
    imports = [ast.unparse(n) for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom)]
    assert imports == [
        "from launch import LaunchDescription",
        "from launch.actions import DeclareLaunchArgument, ExecuteProcess",
        "from launch.substitutions import LaunchConfiguration",
        "from launch_ros.actions import Node",
    ]
    functions = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert len(tree.body) == 6 and [f.name for f in functions] == ["generate_launch_description"]
    # the header comment stays one line: line 2 is the template's own second comment
    assert text.splitlines()[1].startswith("# Regenerate with")
    # every hostile value survives as data, exactly
    names = [
        ast.literal_eval(k.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
        for k in n.keywords
        if k.arg == "name" and not isinstance(k.value, ast.Name)
    ]
    ros2_octomap = [c.name for c in plan.components if c.kind == "octomap_server"]
    assert names == [
        # (the sensor bridge runs in the simulator's process: no launch action of its own)
        *(c.name for c in plan.components
          if c.kind not in ("octomap_server", "sim_sensor_bridge")),
        *ros2_octomap,
        "robot_state_publisher",
    ]
    remaps = [
        ast.literal_eval(k.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
        for k in n.keywords
        if k.arg == "remappings"
    ]
    assert ("cloud_in", HOSTILE) in remaps[0]


def test_params_file_keeps_hostile_text_as_yaml_data() -> None:
    plan = hostile_plan(ros2_renderable=True)
    text = render(plan, "ros2-params")
    lines = text.splitlines()
    assert lines[0].startswith("# generated from") and not lines[1].startswith("#")
    data = yaml.safe_load(text)
    expected = {c.name for c in plan.components} | {"robot_state_publisher"}
    assert set(data) == expected
    detector = next(c.name for c in plan.components if c.kind == "object_detector")
    params = data[detector]["ros__parameters"]
    assert params["t_topic"] == HOSTILE and params["nested.xs"] == [HOSTILE, "b"]


URDF_TAGS = {
    "robot", "link", "joint", "collision", "origin", "geometry", "cylinder", "sphere",
    "parent", "child", "axis", "limit",
}


def test_urdf_holds_no_hostile_text() -> None:
    plan = hostile_plan(ros2_renderable=True)
    text = render(plan, "urdf")
    root = ET.fromstring(text)
    assert {e.tag for e in root.iter()} <= URDF_TAGS
    comment = text.splitlines()[1]
    assert comment.startswith("<!-- generated from") and comment.endswith(" -->")
    assert comment.count("--") == 2


_Q = r'"(?:[^"\\\n]|\\.)*"'
DOT_LINE = re.compile(
    rf"^(// generated from a RuntimePlan; do not edit|digraph plan \{{|  label={_Q};"
    r"|  rankdir=LR;|  node \[fontname=\"Helvetica\"\];"
    rf"|  {_Q} \[shape=(box|ellipse)(, style=dashed)?, label={_Q}\];|  {_Q} -> {_Q};|\}})$"
)
MERMAID_LINE = re.compile(
    r"^(%% generated from a RuntimePlan; do not edit|flowchart LR|  %% .*"
    r'|  (c\d+|ext)\["[A-Za-z0-9 _./:#;-]*"\]|  t\d+\(\["[A-Za-z0-9 _./:#;-]*"\]\)'
    r"|  (c\d+|t\d+|ext) --> (c\d+|t\d+))$"
)


def _expected_graph_lines(plan: RuntimePlan, header: int) -> int:
    topics = {
        *plan.external_topics,
        *(t for c in plan.components for t in (*c.publishes, *c.subscribes)),
    }
    edges = sum(len(c.publishes) + len(c.subscribes) for c in plan.components)
    edges += len(plan.external_topics)
    return header + len(plan.components) + 1 + len(topics) + edges


def test_dot_has_no_injected_line() -> None:
    plan = hostile_plan()
    lines = render(plan, "dot").splitlines()
    assert all(DOT_LINE.match(line) for line in lines), [
        line for line in lines if not DOT_LINE.match(line)
    ]
    assert len(lines) == _expected_graph_lines(plan, header=5) + 1  # + closing brace


def test_mermaid_has_no_injected_line() -> None:
    plan = hostile_plan()
    lines = render(plan, "mermaid").splitlines()
    assert all(MERMAID_LINE.match(line) for line in lines), [
        line for line in lines if not MERMAID_LINE.match(line)
    ]
    assert len(lines) == _expected_graph_lines(plan, header=3)


def test_summary_keeps_hostile_text_on_its_line() -> None:
    text = render(hostile_plan(), "summary")
    assert "\r" not in text and "\x0c" not in text and "\u2028" not in text
    assert not any(line.startswith(("}", "-> ", "  c9")) for line in text.splitlines())
