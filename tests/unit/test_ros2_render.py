"""The ROS 2 formats: the launch parameter rule over every snapshot plan, the URDF's
kinematics against robot.yaml's, the real octomap_server's names, the params file."""

from __future__ import annotations

import ast
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions, Override
from openral_cfg.lint.pipeline import lint_file
from openral_cfg.model.kinematics import KinematicTree
from openral_cfg.render import render
from openral_cfg.ros2.params import rule_violations, to_ros2_parameters
from openral_cfg.ros2.urdf import tree_below

ROOT = Path(__file__).resolve().parents[2]
SNAPSHOTS = sorted((ROOT / "tests" / "snapshots" / "plans").glob("*.json"))
ROBOTS_DIR = ROOT / "robots"


def _snapshot_plans() -> list[tuple[str, RuntimePlan]]:
    plans = []
    for path in SNAPSHOTS:
        data = json.loads(path.read_text(encoding="utf-8"))
        if "rejected" not in data:
            plans.append((path.stem, RuntimePlan.model_validate(data)))
    return plans


def _with_ros2_octomap(plan: RuntimePlan) -> RuntimePlan:
    options = plan.options.model_copy(
        update={"overrides": (Override(component="octomap_server", param="implementation",
                                       value="ros2"),)}
    )
    compiled = compile_robot(plan.robot.name, ROBOTS_DIR, options)
    assert compiled.plan is not None
    return compiled.plan


def all_plans() -> list[tuple[str, RuntimePlan]]:
    """Every snapshot combination, and each octomap-on one again with the real server."""
    plans = _snapshot_plans()
    extra = [
        (f"{name}__ros2-octomap", _with_ros2_octomap(plan))
        for name, plan in plans
        if plan.component("octomap_server") is not None
    ]
    # Today 8 of the 16 snapshot combinations compile (the rest are rejections) and 4 of
    # those have OctoMap; more robots only add to both.
    assert len(plans) >= 8 and len(extra) >= 4
    return plans + extra


PLANS = all_plans()


def launch_nodes(text: str) -> list[dict[str, Any]]:
    """The keyword arguments of every launch_ros Node in a rendered launch file, read back
    from the file itself (literal_eval: the file never runs here)."""
    tree = ast.parse(text)
    nodes = []
    for call in ast.walk(tree):
        is_node = isinstance(call, ast.Call) and isinstance(call.func, ast.Name)
        if is_node and call.func.id == "Node":
            nodes.append({k.arg: ast.literal_eval(k.value) for k in call.keywords})
    return nodes


# --- the rule itself ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("parameters", "problem"),
    [
        ({"a": None}, "a: None"),
        ({"joints": [{"name": "j1"}]}, "joints: list with ['dict value']"),
        ({"script": []}, "script: empty list"),
        ({"pairs": [["a", "b"], ["c", "d"]]}, "pairs: list with ['list value']"),
        ({"x": [1, "a"]}, "x: mixed list of ['int', 'str']"),
        ({"x": [True, 1]}, "x: mixed list of ['bool', 'int']"),
        ({"x": float("nan")}, "x: non-finite double"),
        ({"x": 2**63}, "x: int outside int64"),
        ({"bad-name": 1}, ": bad parameter name 'bad-name'"),
    ],
)
def test_rule_names_each_violation(parameters: dict[str, Any], problem: str) -> None:
    assert rule_violations(parameters) == [problem]


def test_rule_accepts_what_launch_ros_accepts() -> None:
    ok = {"a": True, "b": 3, "c": 0.5, "d": "s", "e": [1, 2.5], "f": ["x"], "g.h": [False],
          "nested": {"i": 1}}
    assert rule_violations(ok) == []


def test_records_pairs_and_numbers_follow_the_rule() -> None:
    params = {
        "joints": [{"name": "j1", "role": "arm", "limits": None}, {"name": "j2", "role": "base"}],
        "pairs": [["l1", "l2"], ["l3", "l4"]],
        "xyz": [0, 0.5, 1],
        "script": [],
        "geometry": [{"link_name": "l1", "r": 1.0}, {"link_name": "l1", "r": 2.0}],
        "unset": None,
    }
    assert to_ros2_parameters(params) == {
        "geometry.item_0.link_name": "l1",
        "geometry.item_0.r": 1.0,
        "geometry.item_1.link_name": "l1",
        "geometry.item_1.r": 2.0,
        "geometry.names": ["item_0", "item_1"],
        "joints.j1.role": "arm",
        "joints.j2.role": "base",
        "joints.names": ["j1", "j2"],
        "pairs.first": ["l1", "l3"],
        "pairs.second": ["l2", "l4"],
        "xyz": [0.0, 0.5, 1.0],
    }


@pytest.mark.parametrize(
    "params", [{"x": [1, "a"]}, {"x": [[1], [1, 2]]}, {"x y": 1}, {"x": float("inf")}, {"x": b"b"}]
)
def test_values_without_a_ros2_form_are_refused(params: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        to_ros2_parameters(params)


# --- the checker over every rendered plan ----------------------------------------------------


@pytest.mark.parametrize(("name", "plan"), PLANS, ids=[n for n, _ in PLANS])
def test_every_rendered_plan_obeys_the_rule(name: str, plan: RuntimePlan) -> None:
    nodes = launch_nodes(render(plan, "launch"))
    assert nodes, name
    for node in nodes:
        for parameters in node["parameters"]:
            assert rule_violations(parameters) == [], (name, node["name"])
    params_file = yaml.safe_load(render(plan, "ros2-params"))
    for node_name, block in params_file.items():
        assert set(block) == {"ros__parameters"}
        assert rule_violations(block["ros__parameters"]) == [], (name, node_name)
    assert set(params_file) == {c.name for c in plan.components} | {"robot_state_publisher"}


def test_real_octomap_server_gets_its_own_names() -> None:
    plan = dict(PLANS)[
        "panda_mobile__octomap-on__kernel-check-off__detector-on__ros2-octomap"
    ]
    octomap = plan.component("octomap_server")
    assert octomap is not None and octomap.params["implementation"] == "ros2"
    text = render(plan, "launch")
    node = next(n for n in launch_nodes(text) if n["package"] == "octomap_server")
    assert node["executable"] == "octomap_server_node"
    assert node["remappings"] == [
        ("cloud_in", "/openral/cameras/front_depth/points"),
        ("octomap_binary", "/openral/octomap/octree"),
        ("projected_map", "/openral/octomap/projected_map"),
    ]
    assert node["parameters"] == [{
        "frame_id": "map", "base_frame_id": "base_link", "resolution": 0.05,
        "sensor_model.max_range": 4.0, "sensor_model.hit": 0.7, "sensor_model.miss": 0.4,
        "sensor_model.min": 0.12, "sensor_model.max": 0.97, "filter_speckles": True,
        "occupancy_min_z": 0.06, "occupancy_max_z": 1.55,
    }]
    # the project's own map process is not started beside it
    assert "'octomap_server', '--plan'" not in text
    assert "'voxel_bridge', '--plan'" in text
    assert {d.code for d in plan.diagnostics} == {"OR462"}


# --- URDF ---------------------------------------------------------------------------------


def _load_urdf(text: str) -> Any:
    yourdfpy = pytest.importorskip("yourdfpy")
    return yourdfpy.URDF.load(
        io.StringIO(text), load_meshes=False, load_collision_meshes=False,
        build_collision_scene_graph=False,
    )


@pytest.mark.parametrize("robot", ["panda_mobile", "franka_panda"])
def test_urdf_forward_kinematics_match_robot_yaml(robot: str) -> None:
    compiled = compile_robot(robot, ROBOTS_DIR, LaunchOptions())
    plan = compiled.plan
    assert plan is not None
    kernel = plan.component("safety_kernel")
    assert kernel is not None
    urdf = _load_urdf(render(plan, "urdf"))
    base = plan.robot.base_frame
    # robot.yaml's own kinematics: every joint of the description, walked from base_frame
    # (links above it, the planar base chain, come out too and are not in the URDF).
    linted = lint_file(ROBOTS_DIR / robot / "robot.yaml", ROBOTS_DIR)
    assert linted.description is not None
    tree = KinematicTree(linted.description.joints, base)
    below = {j["child_link"] for j in tree_below(kernel.params["joints"], base)} | {base}
    assert set(urdf.link_map) == below and len(below) >= 10
    assert set(urdf.actuated_joint_names) == {
        j.name for j in linted.description.joints if j.movable and j.role != "base"
    }
    rng = np.random.default_rng(13)
    for _ in range(20):
        q = {}
        for j in linted.description.joints:
            if j.movable:
                lo, hi = j.position_limits or (-np.pi, np.pi)
                q[j.name] = float(rng.uniform(lo, hi))
        urdf.update_cfg({n: q[n] for n in urdf.actuated_joint_names})
        poses = tree.link_poses(np.array([[q[n] for n in tree.movable_names]]))[0]
        for link in below:
            expected = poses[tree.link_index[link]]
            got = urdf.get_transform(frame_to=link, frame_from=base)
            assert np.abs(got[:3, 3] - expected[:3, 3]).max() < 1e-3, (robot, link)
            assert np.abs(got[:3, :3] - expected[:3, :3]).max() < 1e-6, (robot, link)


def test_urdf_limits_and_capsules() -> None:
    plan = compile_robot("panda_mobile", ROBOTS_DIR, LaunchOptions()).plan
    assert plan is not None
    urdf = _load_urdf(render(plan, "urdf"))
    j4 = urdf.joint_map["panda_joint4"]
    assert (j4.type, j4.limit.lower, j4.limit.upper) == ("revolute", -3.0718, -0.0698)
    assert (j4.limit.velocity, j4.limit.effort) == (2.175, 87.0)
    # the base joints above base_link belong to odometry, not to this tree
    assert "mobilebase0_joint_mobile_yaw" not in urdf.joint_map
    # panda_link1's capsule: r 0.075, centres at z=-0.2 and z=-0.01 of the link
    shapes = urdf.link_map["panda_link1"].collisions
    assert [c.name for c in shapes] == [
        "panda_link1_collision_0_cylinder", "panda_link1_collision_0_start",
        "panda_link1_collision_0_end",
    ]
    cylinder, start, end = shapes
    assert cylinder.geometry.cylinder.radius == 0.075 and cylinder.geometry.cylinder.length == 0.19
    assert np.allclose(cylinder.origin[:3, 3], [0, 0, -0.105])
    assert np.allclose(start.origin[:3, 3], [0, 0, -0.2]) and start.geometry.sphere.radius == 0.075
    assert np.allclose(end.origin[:3, 3], [0, 0, -0.01])


def test_launch_feeds_robot_state_publisher_the_urdf() -> None:
    plan = compile_robot("panda_mobile", ROBOTS_DIR, LaunchOptions()).plan
    assert plan is not None
    rsp = next(n for n in launch_nodes(render(plan, "launch"))
               if n["package"] == "robot_state_publisher")
    assert rsp["parameters"] == [{"robot_description": render(plan, "urdf")}]
    assert rsp["remappings"] == [("joint_states", "/openral/joint_states")]


# --- CLI -------------------------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["urdf", "ros2-params"])
def test_cli_writes_ros2_formats(fmt: str, tmp_path: Path) -> None:
    out = tmp_path / f"out.{fmt}"
    result = CliRunner().invoke(
        app, ["plan", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS_DIR),
              "--format", fmt, "-o", str(out)],
    )
    assert result.exit_code == 0, result.output
    assert out.read_text(encoding="utf-8").startswith(("<?xml", "# generated from"))


def test_cli_warns_about_the_real_octomap_threshold() -> None:
    result = CliRunner().invoke(
        app, ["plan", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS_DIR),
              "--enable-octomap", "--set", "octomap_server.implementation=ros2"],
    )
    assert result.exit_code == 0
    assert "panda_mobile/robot.yaml: OR462 warning" in result.output


def test_every_compiled_snapshot_is_checked() -> None:
    compiled = {
        p.stem for p in SNAPSHOTS if "rejected" not in json.loads(p.read_text(encoding="utf-8"))
    }
    assert {n for n, _ in PLANS} == compiled | {f"{n}__ros2-octomap" for n in compiled
                                                  if "octomap-on" in n}
