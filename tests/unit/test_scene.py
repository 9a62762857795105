"""Scene files: the model, the loader's errors, the committed schema, composition errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from openral_cfg.commands.schema import SCHEMAS, render
from openral_cfg.description.scene import SceneError, load_scene, scene_json_schema
from openral_cfg.sim.world import SimCompositionError, compose

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "tests" / "fixtures" / "two_cam_sim"
ROBOT_XML = FIXTURE / "robots" / "two_cam_sim" / "two_cam_sim.xml"


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_kitchen_yaml_validates() -> None:
    scene = load_scene(ROOT / "scenes" / "kitchen.yaml")
    assert scene.name == "kitchen" and scene.mjcf == "kitchen.xml"
    assert scene.objects and len({o.label for o in scene.objects}) == len(scene.objects)
    assert scene.start_for("some_other_robot") == scene.robot_start


def test_committed_schema_matches_the_model() -> None:
    assert SCHEMAS["scene.schema.json"]() == scene_json_schema()
    committed = (ROOT / "schemas" / "scene.schema.json").read_text(encoding="utf-8")
    assert committed == render(scene_json_schema())
    assert json.loads(committed)["additionalProperties"] is False


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("schema_version: 1\nname: k\nmjcf: k.xml\nobjekts: []\n", "objekts"),
        ("schema_version: 2\nname: k\nmjcf: k.xml\n", "schema_version"),
        ("schema_version: 1\nname: k\nmjcf: ../robots/x.xml\n", "mjcf"),
        ("schema_version: 1\nname: k\nmjcf: k.xml\nobjects:\n  - {label: a, body: b}\n"
         "  - {label: a, body: c}\n", "duplicate object labels: a"),
        ("schema_version: 1\nname: k\nmjcf: k.xml\nrobot_start: {xyz: [0, 0], yaw_deg: 0}\n",
         "robot_start.xyz"),
        ("schema_version: 1\nname: [k\n", "not valid YAML"),
        ("- a\n- b\n", "mapping"),
        ("!!python/object/apply:os.system [echo hi]\n", "not valid YAML"),
    ],
)
def test_bad_scene_files_name_the_file_and_the_problem(
    tmp_path: Path, text: str, needle: str
) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert str(err.value).startswith(str(path)) and needle in str(err.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(tmp_path / "none.yaml")


def test_mujoco_errors_name_the_offending_file(tmp_path: Path) -> None:
    bad_xml = _write(tmp_path, "<mujoco><worldbody><geom type='box'/></worldbody></mujoco>",
                     "broken.xml")
    scene = _write(tmp_path, "schema_version: 1\nname: s\nmjcf: broken.xml\n")
    with pytest.raises(SimCompositionError, match=r"broken\.xml.*scene"):
        compose(scene, ROBOT_XML, "two_cam_sim")
    with pytest.raises(SimCompositionError, match=r"broken\.xml.*robot"):
        compose(None, bad_xml, "x")


def test_object_body_must_exist(tmp_path: Path) -> None:
    (tmp_path / "room.xml").write_text("<mujoco><worldbody/></mujoco>", encoding="utf-8")
    scene = _write(tmp_path, "schema_version: 1\nname: s\nmjcf: room.xml\n"
                             "objects: [{label: cup, body: obj_cup}]\n")
    with pytest.raises(SimCompositionError, match="obj_cup"):
        compose(scene, ROBOT_XML, "two_cam_sim")


def test_name_clash_attaches_with_prefix_and_lookups_use_own_names(tmp_path: Path) -> None:
    (tmp_path / "room.xml").write_text(
        "<mujoco><worldbody><body name='chassis' pos='3 0 0'><geom size='0.1'/></body>"
        "</worldbody></mujoco>", encoding="utf-8")
    scene = _write(tmp_path, "schema_version: 1\nname: s\nmjcf: room.xml\n"
                             "objects: [{label: thing, body: chassis}]\n"
                             "robot_start: {xyz: [0.5, 0, 0], yaw_deg: 90}\n")
    world = compose(scene, ROBOT_XML, "two_cam_sim")
    assert world.robot_prefix == "two_cam_sim/"
    assert world.model.body(world.body_id("chassis")).name == "two_cam_sim/chassis"
    assert world.objects["thing"] != world.body_id("chassis")  # the scene's own chassis
    assert world.model.camera(world.camera_id("cam_north")).name == "two_cam_sim/cam_north"
    with pytest.raises(KeyError, match="no joint named 'nope'"):
        world.joint_id("nope")
    # The start pose is applied through the attachment frame.
    xpos = world.data.xpos[world.body_id("chassis")]
    assert xpos == pytest.approx([0.5, 0.0, 0.15])
    assert world.data.xmat[world.body_id("chassis")].reshape(3, 3)[1, 0] == pytest.approx(1.0)
    assert world.position_actuator(world.joint_id("lift")) is not None
    assert set(world.robot_geom_ids) == {
        g for g in range(world.model.ngeom) if world.robot_body_mask[world.model.geom_bodyid[g]]
    }
    assert not world.robot_body_mask[world.objects["thing"]]


def test_robot_alone_without_a_scene() -> None:
    world = compose(None, ROBOT_XML, "two_cam_sim", physics_dt=0.001)
    assert world.scene is None and world.objects == {} and world.ground_truth() == {}
    assert world.robot_prefix == "" and world.model.opt.timestep == 0.001
    assert world.robot_geom_ids.size == world.model.ngeom  # everything is robot


def test_intrinsics_scaling_and_the_mjcf_camera_check() -> None:
    from openral_cfg.components.sim_sensor_bridge import (
        CameraMismatchError,
        check_intrinsics,
        ray_grid,
        scale_intrinsics,
    )
    from openral_cfg.description.models import Intrinsics
    from openral_cfg.kinds.sim_sensor_bridge import BridgeCamera

    k = Intrinsics(width=320, height=240, fx=207.8461, fy=207.8461, cx=160.0, cy=120.0)
    half = scale_intrinsics(k, 0.5)
    assert (half.width, half.height, half.fx, half.cx, half.cy) == (160, 120, 207.8461 / 2,
                                                                   80.0, 60.0)
    cam = BridgeCamera(sensor="c", modality="rgb", mjcf_camera="m", frame_id="c_optical_frame",
                       intrinsics=k, rate_hz=10.0)
    check_intrinsics(cam, half, 60.0)  # fovy 60 deg: f = 60 / tan(30 deg) at 120 px
    with pytest.raises(CameraMismatchError, match="fovy 75"):
        check_intrinsics(cam, half, 75.0)
    x, y = ray_grid(half)
    assert x.shape == y.shape == (120, 160)
    assert x[0, 79] == pytest.approx(-0.5 / half.fx) and x[0, 80] == pytest.approx(0.5 / half.fx)
