"""The start-pose clearances behind OR455, against MuJoCo's own distance (mj_geomDistance).

Two comparisons, both with real MuJoCo:
- every primitive kind (box, cylinder, sphere, capsule, plane; rotated) against 150
  seeded random capsules: each pair's clearance within TOLERANCE_M of MuJoCo's, and an
  overlap (negative) wherever MuJoCo's is negative;
- panda_mobile in the kitchen at the default start and at `clear`: the robot composed
  by the simulator's own code (runtime/sim_world.py), set to home, its kernel capsules
  placed on the MJCF bodies and measured against every rendered kitchen geom. That
  checks the placement (start pose, base body, FK) as well as the distances.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from panda_mobile_model import LINK_TO_BODY

from openral_cfg import facts_cache
from openral_cfg.compiler.start_check import SceneClearance
from openral_cfg.description import mjcf
from openral_cfg.description.mjcf_geometry import extract
from openral_cfg.description.models import MjcfFacts, RobotDescription
from openral_cfg.geometry import rpy_to_matrix
from openral_cfg.lint import kinematics
from openral_cfg.lint.pipeline import lint_file
from openral_cfg.model.capsule_distance import capsule_clearances
from openral_cfg.sim.world import compose
from openral_cfg.start_clearance import measure

ROOT = Path(__file__).resolve().parents[2]
ROBOTS, SCENES = ROOT / "robots", ROOT / "scenes"
# MuJoCo's analytic pairs agree to ~1e-12 m, its GJK (capsule-cylinder) to ~1e-9 m here;
# 0.01 mm is far below anything the warning's 1 mm printout or a 5 cm voxel resolves.
TOLERANCE_M = 1e-5
DISTMAX_M = 0.5

PRIMITIVES = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" pos="0 0 -0.3"/>
    <geom name="box" type="box" size="0.2 0.05 0.1" pos="0.4 0 0.2" euler="0.3 0.5 0.7"/>
    <geom name="cyl" type="cylinder" size="0.08 0.15" pos="-0.4 0.1 0.2" euler="1.0 0.2 0"/>
    <geom name="ball" type="sphere" size="0.1" pos="0 0.5 0.3"/>
    <geom name="rod" type="capsule" size="0.03" fromto="-0.2 -0.5 0.1 0.3 -0.4 0.4"/>
  </worldbody>
</mujoco>
"""


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    root = tmp_path / "cache"
    monkeypatch.setenv(facts_cache.ENV_DIR, str(root))
    monkeypatch.setattr(mjcf, "_CACHE", {})
    monkeypatch.setattr(kinematics, "_RESULTS", {})
    return root


def _with_capsules(spec: mujoco.MjSpec, segments: list[tuple[np.ndarray, np.ndarray, float]]
                   ) -> tuple[mujoco.MjModel, mujoco.MjData, int]:
    """The spec plus one capsule geom per segment, in a body of its own (so they come
    after every existing geom); the model, its data at qpos0 and the first capsule id."""
    first = spec.compile().ngeom
    body = spec.worldbody.add_body(name="kernel_capsules")
    for i, (a, b, r) in enumerate(segments):
        body.add_geom(name=f"capsule{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                      fromto=[*a, *b], size=[r, 0, 0], contype=0, conaffinity=0, group=5)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, first


def test_every_primitive_kind_matches_mj_geomDistance() -> None:
    rng = np.random.default_rng(7)
    segments = []
    for _ in range(150):
        a = rng.uniform(-0.7, 0.7, 3)
        b = a + rng.normal(size=3) * rng.uniform(0.0, 0.3)
        segments.append((a, b, float(rng.uniform(0.01, 0.1))))
    model, data, first = _with_capsules(mujoco.MjSpec.from_string(PRIMITIVES), segments)
    geoms, _ = extract(mujoco, mujoco.MjModel.from_xml_string(PRIMITIVES))
    assert {g.kind for g in geoms} == {"plane", "box", "cylinder", "sphere", "capsule"}
    mine = capsule_clearances(np.array([s[0] for s in segments]),
                              np.array([s[1] for s in segments]),
                              np.array([s[2] for s in segments]), geoms)
    compared = overlaps = 0
    for c in range(len(segments)):
        for g in range(len(geoms)):
            truth = mujoco.mj_geomDistance(model, data, first + c, g, DISTMAX_M, None)
            if truth < 0:
                overlaps += 1
                assert mine[c, g] < 0, (geoms[g].name, c, truth, mine[c, g])
            elif truth < DISTMAX_M:
                compared += 1
                assert mine[c, g] == pytest.approx(truth, abs=TOLERANCE_M), (geoms[g].name, c)
    assert compared > 200 and overlaps > 20  # both branches really ran


def _panda(home: dict[str, float] | None = None) -> tuple[RobotDescription, MjcfFacts]:
    linted = lint_file(ROBOTS / "panda_mobile" / "robot.yaml", ROBOTS)
    description, facts = linted.description, linted.mjcf
    assert description is not None and description.sim is not None and facts is not None
    if home:
        sim = description.sim.model_copy(update={"home_joint_positions": {
            **description.sim.home_joint_positions, **home}})
        description = description.model_copy(update={"sim": sim})
    return description, facts


def _ground_truth(start: str | None, home: dict[str, float] | None = None
                  ) -> dict[str, tuple[float, str]]:
    """Per kernel link: least MuJoCo distance to a rendered kitchen geom, and its name."""
    description, _ = _panda(home)
    assert description.sim is not None
    world = compose(SCENES / "kitchen.yaml", ROBOTS / "panda_mobile" / "panda_mobile.xml",
                    "panda_mobile", start_name=start)
    by_name = {j.name: j for j in description.joints}
    for name, value in description.sim.home_joint_positions.items():
        sim_joint = by_name[name].sim_joint_name
        assert sim_joint is not None
        world.data.qpos[world.model.jnt_qposadr[world.joint_id(sim_joint)]] = value
    mujoco.mj_forward(world.model, world.data)
    segments, links = [], []
    for g in description.collision_geometry:
        # The MJCF body of a link is the one its parent joint's sim joint moves (OR313);
        # the hand hangs off fixed joints, so its body is named (robot.yaml's header: link
        # frames equal the MJCF body frames), not found through a joint.
        joint = next(j for j in description.joints if j.child_link == g.link_name)
        if joint.joint_type == "fixed":
            body = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY,
                                     LINK_TO_BODY[g.link_name])
            assert body >= 0, g.link_name
        else:
            assert joint.sim_joint_name is not None
            body = world.model.jnt_bodyid[world.joint_id(joint.sim_joint_name)]
        rot, pos = world.data.xmat[body].reshape(3, 3), world.data.xpos[body]
        xyz = np.array(g.origin_xyz_rpy[:3])
        axis = rpy_to_matrix(g.origin_xyz_rpy[3:])[:, 2]
        length = g.shape.length_m if g.shape.shape == "capsule" else 0.0
        segments.append((pos + rot @ xyz, pos + rot @ (xyz + axis * length), g.shape.radius_m))
        links.append(g.link_name)
    model, data, first = _with_capsules(mujoco.MjSpec.from_file(str(SCENES / "kitchen.xml")),
                                        segments)
    rendered = [i for i in range(first) if model.geom_group[i] <= 2]
    best: dict[str, tuple[float, str]] = {}
    for c, link in enumerate(links):
        for g in rendered:
            d = mujoco.mj_geomDistance(model, data, first + c, g, 2.0, None)
            if link not in best or d < best[link][0]:
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
                best[link] = (d, name)
    return best


@pytest.fixture(scope="module")
def truth() -> dict[str | None, dict[str, tuple[float, str]]]:
    return {start: _ground_truth(start) for start in (None, "clear")}


def _measured(home: dict[str, float] | None = None) -> SceneClearance:
    description, facts = _panda(home)
    found = measure(description, facts, ROBOTS, "panda_mobile/robot.yaml", "kitchen", SCENES)
    assert found is not None
    return found


@pytest.mark.parametrize("start", [None, "clear"])
def test_kitchen_clearances_match_mujoco(cache: Path, truth: dict, start: str | None) -> None:
    here = _measured().at(start)
    assert here is not None
    expected = truth[start]
    assert [c.link for c in here.capsules] == list(expected)  # one entry per link, in order
    for c in here.capsules:
        d, name = expected[c.link]
        assert c.clearance_m == pytest.approx(d, abs=TOLERANCE_M), c.link
        assert c.nearest == name, c.link


def test_home_values_of_base_joints_move_the_base(cache: Path) -> None:
    """A home that drives the base (28 cm back, turned 0.3 rad) is where the simulator
    puts it: robot.yaml's base chain moves the base body from its qpos0 pose."""
    home = {"mobilebase0_joint_mobile_forward": -0.28, "mobilebase0_joint_mobile_yaw": 0.3}
    here = _measured(home).at(None)
    assert here is not None
    expected = _ground_truth(None, home)
    for c in here.capsules:
        assert c.clearance_m == pytest.approx(expected[c.link][0], abs=TOLERANCE_M), c.link
        assert c.nearest == expected[c.link][1], c.link


def test_default_start_is_inside_the_reach_and_clear_is_not(cache: Path) -> None:
    """The seed's repro, in numbers: at the default start the wrist capsule is 3.0 cm
    above the counter top and the open fingers 1.0 cm, the hand's box 5.9 cm, all inside
    2 cm + half a 5 cm voxel diagonal (6.33 cm); 28 cm back every capsule is outside it."""
    reach = 0.02 + 0.05 * math.sqrt(3) / 2
    found = _measured()
    default, clear = found.at(None), found.at("clear")
    assert default is not None and clear is not None
    by_link = {c.link: c for c in default.capsules}
    expected = {"panda_link7": 0.0303, "panda_hand": 0.0588, "panda_leftfinger": 0.0099,
                "panda_rightfinger": 0.0099}
    for link, clearance in expected.items():
        assert by_link[link].nearest == "counter_back_top", link
        assert by_link[link].clearance_m == pytest.approx(clearance, abs=5e-4), link
    # The two fingers hang symmetrically over the counter (equal to ~1e-12 m): the nearest
    # is one of them, whichever rounding favours.
    nearest = default.nearest()
    assert nearest is not None and nearest.link in ("panda_leftfinger", "panda_rightfinger")
    assert nearest.nearest == "counter_back_top"
    assert nearest.clearance_m == pytest.approx(0.0099, abs=5e-4)
    assert [c.link for c in default.capsules if c.clearance_m < reach] == list(expected)
    assert min(c.clearance_m for c in clear.capsules) > reach + 0.07
    assert default.pose.xyz == (1.08, 0.0, 0.0) and clear.pose.xyz == (0.80, 0.0, 0.0)


def test_a_cached_measurement_is_the_same_and_needs_no_mujoco(
        cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = _measured()
    assert len(list((cache / f"v{facts_cache.FORMAT_VERSION}" / "start_clearance")
                    .glob("*.json"))) == 1
    mjcf._CACHE.clear()

    def no_mujoco(*args: object) -> object:
        raise AssertionError("MuJoCo compiled on a warm measurement")

    monkeypatch.setattr(mjcf, "_compile_with_mujoco", no_mujoco)
    assert _measured() == first


def test_an_edited_scene_is_measured_again(cache: Path, tmp_path: Path) -> None:
    """The key covers the scene's files: with the counter top 10 cm lower (into the
    cabinet below it), link7 is 4 cm further from the counter, now its cabinet."""
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (scenes / "kitchen.yaml").write_bytes((SCENES / "kitchen.yaml").read_bytes())
    xml = (SCENES / "kitchen.xml").read_text()
    (scenes / "kitchen.xml").write_text(xml)
    linted = lint_file(ROBOTS / "panda_mobile" / "robot.yaml", ROBOTS)
    assert linted.description is not None and linted.mjcf is not None
    args = (linted.description, linted.mjcf, ROBOTS, "panda_mobile/robot.yaml", "kitchen")
    before = measure(*args, scenes)
    old = '<geom name="counter_back_top" type="box" pos="1.7 0.3 0.88"'
    assert old in xml
    (scenes / "kitchen.xml").write_text(xml.replace(old, old.replace("0.88", "0.78")))
    after = measure(*args, scenes)
    assert before is not None and after is not None
    link7 = [next(c for c in s.capsules if c.link == "panda_link7") for s in
             (before.starts[0], after.starts[0])]
    assert link7[0].nearest == "counter_back_top" and link7[1].nearest == "counter_back_cab"
    assert link7[1].clearance_m == pytest.approx(link7[0].clearance_m + 0.04, abs=1e-9)
