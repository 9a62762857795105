"""panda_mobile's robot.yaml and its MJCF, for the tests that compare the two."""

from __future__ import annotations

from pathlib import Path

import mujoco
import yaml

from openral_cfg.description.models import RobotDescription

ROBOT_DIR = Path(__file__).resolve().parents[1] / "robots" / "panda_mobile"
# robot.yaml link -> MJCF body (the robot.yaml header documents this correspondence).
LINK_TO_BODY = {
    "base_link": "mobilebase0_base",
    **{f"panda_link{i}": f"robot0_link{i}" for i in range(8 + 1)},
    "panda_hand": "robot0_hand",
    "panda_leftfinger": "gripper0_leftfinger",
    "panda_rightfinger": "gripper0_rightfinger",
}


def load_robot() -> RobotDescription:
    data = yaml.safe_load((ROBOT_DIR / "robot.yaml").read_text())
    return RobotDescription.model_validate(data)


def load_mjcf() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ROBOT_DIR / "panda_mobile.xml"))
