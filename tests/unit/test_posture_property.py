"""Property test: for generated robots x every flag combination, the compiler's posture,
camera choice and rejection codes follow DESIGN §3/§4, independently re-derived here."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.contracts.options import LaunchOptions, Override
from openral_cfg.description.models import MjcfCamera, MjcfFacts, RobotDescription, SafetySpec
from openral_cfg.safety.params import BASELINE_CHECKS, SafetyKernelParams
from openral_cfg.safety.posture import baseline_violations, decide_posture

LINKS = ("base_link", "upper_link", "hand_link")
INTRINSICS = {"width": 64, "height": 48, "fx": 58.0, "fy": 58.0, "cx": 32.0, "cy": 24.0}

# Camera archetypes: (modality, frame style, metadata style). The oracle below decides
# liftability from these tags alone, not from the compiler's code.
KINDS = (
    ("rgb", "link", "mjcf_ok"),  # eye-in-hand: never liftable, even with an MJCF camera
    ("rgb", "optical", "mjcf_ok"),  # liftable
    ("rgb", "optical", "mjcf_none"),  # liftable only without a sim
    ("rgb", "optical", "mjcf_gone"),  # liftable only without a sim
    ("rgb", "plain", "mjcf_ok"),  # no optical frame
    ("depth", "optical", "mjcf_ok"),
    ("depth", "optical", "mjcf_none"),
    ("lidar_2d", "plain", "mjcf_none"),
)


@dataclass(frozen=True)
class Case:
    description: RobotDescription
    mjcf: MjcfFacts | None
    kinds: tuple[tuple[str, str, str], ...]


def _sensor(i: int, kind: tuple[str, str, str]) -> dict[str, object]:
    modality, frame, meta = kind
    name = f"s{i}_{modality}"
    frame_id = {"link": LINKS[2], "optical": f"{name}_optical_frame", "plain": f"{name}_mount"}
    sensor: dict[str, object] = {
        "name": name,
        "modality": modality,
        "frame_id": frame_id[frame],
        "rate_hz": 10.0,
    }
    if modality in ("rgb", "depth"):
        sensor["intrinsics"] = INTRINSICS
    if modality in ("depth", "lidar_2d"):
        sensor |= {"range_min_m": 0.1, "range_max_m": 4.0}
    if meta != "mjcf_none":
        sensor["metadata"] = {"mjcf_camera": f"{name}_cam" if meta == "mjcf_ok" else "gone_cam"}
    return sensor


@st.composite
def cases(draw: st.DrawFn) -> Case:
    kinds = tuple(draw(st.lists(st.sampled_from(KINDS), max_size=6)))
    capsules = draw(st.booleans())
    sim = draw(st.booleans())
    sensors = [_sensor(i, k) for i, k in enumerate(kinds)]
    shape = (
        {"shape": "capsule", "radius_m": 0.05, "length_m": 0.2}
        if capsules
        else {
            "shape": "sphere",
            "radius_m": 0.05,
        }
    )
    data: dict[str, object] = {
        "schema_version": 1,
        "name": "gen_robot",
        "embodiment_kind": "fixed_manipulator",
        "joints": [
            {
                "name": f"j{i}",
                "joint_type": "revolute",
                "parent_link": LINKS[i],
                "child_link": LINKS[i + 1],
                "position_limits": [-1.0, 1.0],
                "velocity_limit": 1.0,
                "sim_joint_name": f"j{i}",
            }
            for i in range(2)
        ],
        "sensors": sensors,
        "collision_geometry": [{"link_name": "upper_link", "shape": shape}],
        "safety": {
            "max_joint_speed_factor": draw(st.floats(0.05, 1.0)),
            "world_voxel_margin_m": draw(st.floats(0.0, 0.5)),
        },
    }
    if sim:
        data["sim"] = {"mjcf": "gen.xml", "base_body": "base_link"}
    mjcf = (
        MjcfFacts(
            path="gen/gen.xml",
            cameras=tuple(
                MjcfCamera(name=f"{s['name']}_cam", fovy_deg=45.0, body="base_link")
                for s in sensors
            ),
            joints=("j0", "j1"),
            bodies=LINKS,
        )
        if sim
        else None
    )
    return Case(RobotDescription.model_validate(data), mjcf, kinds)


def _liftable(case: Case) -> list[str]:
    sim = case.description.sim is not None
    return [
        s.name
        for s, (modality, frame, meta) in zip(case.description.sensors, case.kinds, strict=True)
        if modality == "rgb" and frame == "optical" and (not sim or meta == "mjcf_ok")
    ]


def _has_cloud(case: Case) -> bool:
    sim = case.description.sim is not None
    return any(m == "depth" and (not sim or meta == "mjcf_ok") for m, _f, meta in case.kinds)


def expected_errors(case: Case, o: LaunchOptions) -> set[str]:
    capsules = case.description.has_capsules
    rules = {
        "OR401": o.enable_object_detector and not o.enable_octomap,
        "OR402": o.enable_object_detector and not _liftable(case),
        "OR403": o.enable_octomap and not _has_cloud(case),
        "OR405": o.enable_octomap
        and o.enable_octomap_kernel_check
        and o.octomap_kernel_check_explicit
        and not capsules,
        "OR415": o.scene is not None and case.description.sim is None,
    }
    return {code for code, hit in rules.items() if hit}


flags = st.builds(
    LaunchOptions,
    enable_octomap=st.booleans(),
    enable_octomap_kernel_check=st.booleans(),
    octomap_kernel_check_explicit=st.booleans(),
    enable_object_detector=st.booleans(),
    scene=st.sampled_from([None, "kitchen"]),
)


@settings(max_examples=300, deadline=None)
@given(case=cases(), options=flags)
def test_compiled_plans_keep_the_invariants(case: Case, options: LaunchOptions) -> None:
    result = compile_plan(case.description, case.mjcf, options, "gen/robot.yaml")
    errors = {d.code for d in result.diagnostics if d.is_error}
    assert errors == expected_errors(case, options)
    if errors:
        assert result.plan is None
        return
    plan = result.plan
    assert plan is not None
    kernel = plan.kernel
    # posture ⊇ baseline, world_voxel ⇔ octomap ∧ check ∧ capsules, nothing below floors
    assert set(BASELINE_CHECKS) <= set(kernel.checks)
    want_voxel = (
        options.enable_octomap
        and options.enable_octomap_kernel_check
        and case.description.has_capsules
    )
    assert kernel.world_voxel_enabled == want_voxel
    assert ("world_voxel" in kernel.checks) == want_voxel
    assert baseline_violations(kernel, case.description.safety) == []
    node = plan.component("safety_kernel")
    assert node is not None
    assert (node.typed(SafetyKernelParams).voxels_topic is not None) == want_voxel
    if not options.enable_octomap_kernel_check:
        assert kernel == decide_posture(
            False, True, case.description.has_capsules, case.description.safety
        )
    # the detection camera is the first liftable RGB camera, or none
    liftable = _liftable(case)
    assert plan.liftable_cameras == tuple(liftable)
    chosen = plan.detection_camera.sensor_id if plan.detection_camera else None
    assert chosen == (liftable[0] if liftable else None)
    if options.enable_object_detector:
        assert chosen in liftable
    # never a broadcast for a link-framed camera
    assert all(t.child not in case.description.links for t in plan.tf_broadcasts)
    # the OR406 warning exactly when the default-on check cannot run
    warned = any(d.code == "OR406" for d in plan.diagnostics)
    assert warned == (
        options.enable_octomap
        and options.enable_octomap_kernel_check
        and not options.octomap_kernel_check_explicit
        and not case.description.has_capsules
    )


def test_decide_posture_never_drops_the_baseline() -> None:
    @given(st.booleans(), st.booleans(), st.booleans())
    def check(octomap: bool, kernel_check: bool, capsules: bool) -> None:
        posture = decide_posture(octomap, kernel_check, capsules, SafetySpec())
        assert posture.checks[: len(BASELINE_CHECKS)] == BASELINE_CHECKS

    check()


KNOBS = st.sampled_from(
    [
        "max_joint_speed_factor",
        "world_voxel_margin_m",
        "world_voxel_deadline_s",
        "world_voxel_max_cells",
    ]
)


@settings(max_examples=200, deadline=None)
@given(case=cases(), knob=KNOBS, value=st.floats(-1.0, 3.0), octomap=st.booleans())
def test_kernel_overrides_only_tighten(case: Case, knob: str, value: float, octomap: bool) -> None:
    """An override compiles iff it is a valid value that does not loosen robot.yaml."""
    text = str(int(value * 1000)) if knob == "world_voxel_max_cells" else repr(value)
    options = LaunchOptions(
        enable_octomap=octomap and _has_cloud(case),
        scene="kitchen" if case.description.sim else None,
        overrides=(Override(component="safety_kernel", param=knob, value=text),),
    )
    result = compile_plan(case.description, case.mjcf, options, "gen/robot.yaml")
    floor = getattr(case.description.safety, knob)
    number = float(text)
    bounds = {
        "max_joint_speed_factor": 0 < number <= 1,
        "world_voxel_margin_m": 0 <= number <= 0.5,
        "world_voxel_deadline_s": 0 < number <= 5,
        "world_voxel_max_cells": number > 0,
    }
    tighter = {
        "max_joint_speed_factor": number <= floor,
        "world_voxel_margin_m": number >= floor,
        "world_voxel_deadline_s": number <= floor,
        "world_voxel_max_cells": True,
    }
    codes = {d.code for d in result.diagnostics if d.is_error}
    if not bounds[knob]:
        # Past a safety floor is a weaker kernel (OR404); the cell budget's bounds are
        # only validity (OR408).
        assert codes == ({"OR408"} if knob == "world_voxel_max_cells" else {"OR404"})
    elif not tighter[knob]:
        assert codes == {"OR404"}
    else:
        assert result.plan is not None
        assert getattr(result.plan.kernel, knob) == pytest.approx(number)
        assert set(BASELINE_CHECKS) <= set(result.plan.kernel.checks)
        assert baseline_violations(result.plan.kernel, case.description.safety) == []
