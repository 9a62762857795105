"""`--set component.param=value`: parsing, typing, the narrow overridable surface."""

from __future__ import annotations

from typing import get_args

import pytest
from robot_fixtures import fixture_robot

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.compiler.overrides import overridable_fields, parse_scalar, parse_set_flag
from openral_cfg.contracts.options import LaunchOptions, Override
from openral_cfg.kinds import ComponentKind
from openral_cfg.kinds.octomap_server import OctomapServerParams
from openral_cfg.kinds.voxel_bridge import VoxelBridgeParams


def _compile(*sets: str, **flags: bool):
    description, mjcf = fixture_robot("twocam")
    options = LaunchOptions(overrides=tuple(parse_set_flag(s) for s in sets), **flags)
    return compile_plan(description, mjcf, options, "twocam/robot.yaml")


@pytest.mark.parametrize(
    "text,value",
    [
        ("true", True),
        ("False", False),
        ("on", "on"),  # YAML 1.2: not a boolean
        ("yes", "yes"),
        ("~", None),
        ("12", 12),
        ("-3", -3),
        ("0.25", 0.25),
        ("1e-3", 0.001),
        (".5", 0.5),
        ("[1, 2.5, 3]", [1, 2.5, 3]),
        ('"quoted"', "quoted"),
        ("plain words", "plain words"),
        ("[not json", "[not json"),
        ("[NaN]", "[NaN]"),  # non-finite numbers are not numbers
    ],
)
def test_parse_scalar(text: str, value: object) -> None:
    assert parse_scalar(text) == value


def test_parse_set_flag() -> None:
    assert parse_set_flag("octomap_server.resolution=0.1") == Override(
        component="octomap_server", param="resolution", value="0.1"
    )
    assert parse_set_flag("a.b=x=y").value == "x=y"
    for bad in ("resolution=0.1", "a.b", "a.b.c=1", ".b=1", "a.=1"):
        with pytest.raises(ValueError):
            parse_set_flag(bad)


def test_a_valid_override_lands_in_the_node() -> None:
    result = _compile(
        "octomap_server.resolution=0.1",
        "octomap_server.speckle_filter=false",
        "voxel_bridge.rate_hz=2",
        enable_octomap=True,
    )
    assert result.plan is not None
    octomap = result.plan.component("octomap_server")
    voxels = result.plan.component("voxel_bridge")
    assert octomap is not None and voxels is not None
    params = octomap.typed(OctomapServerParams)
    assert params.resolution == 0.1 and params.speckle_filter is False
    assert voxels.typed(VoxelBridgeParams).rate_hz == 2.0
    assert result.plan.options.overrides[0].value == "0.1"  # recorded as typed by the user


def test_the_last_of_repeated_overrides_wins() -> None:
    result = _compile(
        "octomap_server.resolution=0.1", "octomap_server.resolution=0.2", enable_octomap=True
    )
    assert result.plan is not None
    octomap = result.plan.component("octomap_server")
    assert octomap is not None and octomap.params["resolution"] == 0.2


def test_unknown_component_and_param_suggest_a_name() -> None:
    result = _compile("octomap_sever.resolution=0.1", "mujoco_sim.rate_hzz=10")
    assert [d.code for d in result.diagnostics] == ["OR407", "OR407"]
    hints = [d.hint or "" for d in result.diagnostics]
    assert any("did you mean 'octomap_server'" in h for h in hints)
    assert any("did you mean 'rate_hz'" in h for h in hints)


@pytest.mark.parametrize(
    "component,flag",
    [
        ("octomap_server", "--enable-octomap"),
        ("voxel_bridge", "--enable-octomap"),
        ("object_detector", "--enable-object-detector"),
        ("world_state", "--enable-object-detector"),
    ],
)
def test_override_of_a_component_not_in_the_plan_names_the_flag(component: str, flag: str) -> None:
    result = _compile(f"{component}.rate_hz=2")
    assert [d.code for d in result.diagnostics] == ["OR407"]
    assert "not part of this plan" in result.diagnostics[0].message
    assert flag in (result.diagnostics[0].hint or "")


@pytest.mark.parametrize(
    "setting",
    [
        "octomap_server.resolution=fast",
        "octomap_server.resolution=9",  # above the model's bound
        "octomap_server.speckle_filter=maybe",
        "mujoco_sim.rate_hz=[1]",
        "safety_kernel.world_voxel_max_cells=-5",  # a budget, not a safety floor
        "safety_kernel.world_voxel_margin_m=wide",
    ],
)
def test_values_failing_the_model_are_or408(setting: str) -> None:
    result = _compile(setting, enable_octomap=True)
    assert result.plan is None
    assert [d.code for d in result.diagnostics] == ["OR408"]


@pytest.mark.parametrize(
    "setting",
    [
        "safety_kernel.world_voxel_margin_m=-0.01",  # a negative margin
        "safety_kernel.max_joint_speed_factor=2",  # a speed factor above 1
        "safety_kernel.world_voxel_deadline_s=0",  # a staleness deadline of 0 ...
        "safety_kernel.world_voxel_deadline_s=inf",  # ... or infinity
        "safety_kernel.world_voxel_margin_m=nan",
    ],
)
def test_kernel_knobs_past_their_floor_are_or404(setting: str) -> None:
    result = _compile(setting, enable_octomap=True)
    assert result.plan is None
    assert [d.code for d in result.diagnostics] == ["OR404"]
    assert "weaker than the baseline" in result.diagnostics[0].message


@pytest.mark.parametrize(
    "setting",
    [
        "mujoco_sim.command_topic=/openral/task/joint_command",  # would bypass the kernel
        "task_controller.command_topic=/openral/kernel/joint_command",
        "safety_kernel.command_in_topic=/x",
        "safety_kernel.rate_hz=1",
        # The voxel box is the kernel's field of view: moved off the arm, the voxel check
        # would look at empty space while the plan says it is on.
        "voxel_bridge.box_min_base=[-0.4, -1.2, 1.3]",
        "mujoco_sim.robot_mjcf=other.xml",
        "voxel_bridge.max_cells=99999999",  # the kernel's budget, set via safety_kernel
        "octomap_server.sensor_frame=base_link",
        "sim_sensor_bridge.cameras=[]",
        "task_controller.home_joint_positions={}",
    ],
)
def test_wiring_and_derived_fields_are_not_overridable(setting: str) -> None:
    result = _compile(setting, enable_octomap=True)
    assert result.plan is None
    assert [d.code for d in result.diagnostics] == ["OR407"]
    assert "set by the compiler" in result.diagnostics[0].message


def test_overridable_surface_is_small_and_topic_free() -> None:
    assert overridable_fields("safety_kernel") == (
        "max_joint_speed_factor",
        "world_voxel_deadline_s",
        "world_voxel_margin_m",
        "world_voxel_max_cells",
    )
    for kind in get_args(ComponentKind):
        fields = overridable_fields(kind)
        assert not any(f.endswith(("_topic", "_frame")) for f in fields), kind
    assert "cameras" not in overridable_fields("sim_sensor_bridge")


def test_kernel_max_cells_override_reaches_the_voxel_bridge() -> None:
    result = _compile("safety_kernel.world_voxel_max_cells=1000", enable_octomap=True)
    assert result.plan is not None
    assert result.plan.kernel.world_voxel_max_cells == 1000
    voxels = result.plan.component("voxel_bridge")
    assert voxels is not None and voxels.params["max_cells"] == 1000
