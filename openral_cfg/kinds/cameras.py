"""Camera derivation: which camera the detector runs on, which ones the lifter can use,
which optical frames the sensor bridge broadcasts, and the topics each camera gets.

Everything here is derived from the sensors' own fields, in sensor order, and never
from a robot or camera name: hard-coding one camera is exactly how a detection once got
stamped with the wrong sensor (ADR-0052 cause 3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from openral_cfg.contracts.params import Params
from openral_cfg.description.models import (
    Intrinsics,
    MjcfFacts,
    RobotDescription,
    RosName,
    SensorSpec,
)
from openral_cfg.topics import image_topic


class TfBroadcast(Params):
    parent: RosName
    child: RosName
    sensor: RosName
    mjcf_camera: RosName


class DetectionCamera(Params):
    sensor_id: RosName
    image_topic: str
    frame_id: RosName
    mjcf_camera: RosName | None
    intrinsics: Intrinsics


RejectionReason = Literal[
    "framed_on_robot_link", "no_optical_frame", "no_mjcf_camera", "mjcf_camera_missing"
]


class RejectedCamera(Params):
    sensor: RosName
    reason: RejectionReason
    detail: str


@dataclass(frozen=True)
class CameraDerivation:
    """The outcome for every RGB camera: liftable (the first one is the detection
    camera) or rejected with a reason. Depth and lidar sensors are not judged here."""

    detection: DetectionCamera | None
    liftable: tuple[SensorSpec, ...]
    rejected: tuple[RejectedCamera, ...]


def has_mjcf_camera(sensor: SensorSpec, mjcf: MjcfFacts | None) -> bool:
    """True iff the sensor names an MJCF camera that the robot's MJCF really has, i.e.
    the sensor bridge can render it and read its live pose."""
    name = sensor.metadata.mjcf_camera
    return name is not None and mjcf is not None and mjcf.camera(name) is not None


def rejection(
    sensor: SensorSpec, description: RobotDescription, mjcf: MjcfFacts | None
) -> RejectedCamera | None:
    """Why an RGB camera cannot be lifted against, or None if it can.

    The link test comes first: a link-framed camera's TF belongs to the robot's state
    publisher, so even a link that happens to be named ``*_optical_frame`` must never be
    claimed (and then broadcast) by the bridge.
    """
    if sensor.frame_id in description.links:
        return RejectedCamera(
            sensor=sensor.name,
            reason="framed_on_robot_link",
            detail=f"frame_id {sensor.frame_id} is a link of the robot; its TF is owned "
            "by the robot state publisher and is never broadcast by the bridge",
        )
    if not sensor.has_optical_frame:
        return RejectedCamera(
            sensor=sensor.name,
            reason="no_optical_frame",
            detail=f"frame_id {sensor.frame_id} does not end with _optical_frame; give the "
            "camera a dedicated <camera>_optical_frame",
        )
    if description.sim is None:
        # On hardware the camera driver publishes its optical frame; nothing to check.
        return None
    if sensor.metadata.mjcf_camera is None:
        return RejectedCamera(
            sensor=sensor.name,
            reason="no_mjcf_camera",
            detail="metadata.mjcf_camera is not set; the sensor bridge needs the MJCF "
            "camera to broadcast the optical frame",
        )
    if not has_mjcf_camera(sensor, mjcf):
        return RejectedCamera(
            sensor=sensor.name,
            reason="mjcf_camera_missing",
            detail=f"metadata.mjcf_camera {sensor.metadata.mjcf_camera} is not a camera in "
            "the robot's MJCF",
        )
    return None


def derive_cameras(description: RobotDescription, mjcf: MjcfFacts | None) -> CameraDerivation:
    liftable: list[SensorSpec] = []
    rejected: list[RejectedCamera] = []
    for sensor in description.sensors:
        if sensor.modality != "rgb":
            continue
        why = rejection(sensor, description, mjcf)
        if why is None:
            liftable.append(sensor)
        else:
            rejected.append(why)
    return CameraDerivation(
        detection=_detection_camera(liftable[0]) if liftable else None,
        liftable=tuple(liftable),
        rejected=tuple(rejected),
    )


def _detection_camera(sensor: SensorSpec) -> DetectionCamera:
    # image_topic and sensor_id come from the same sensor, so the detection can only ever
    # be stamped with the camera it was computed on.
    assert sensor.intrinsics is not None  # the model requires intrinsics for rgb
    return DetectionCamera(
        sensor_id=sensor.name,
        image_topic=image_topic(sensor.name),
        frame_id=sensor.frame_id,
        mjcf_camera=sensor.metadata.mjcf_camera,
        intrinsics=sensor.intrinsics,
    )


def bridged_cameras(
    description: RobotDescription, mjcf: MjcfFacts | None
) -> tuple[SensorSpec, ...]:
    """RGB and depth sensors the sim sensor bridge renders: those whose MJCF camera
    exists. Empty for a robot without a sim (drivers publish the images)."""
    if description.sim is None:
        return ()
    return tuple(
        s
        for s in description.sensors
        if s.modality in ("rgb", "depth") and has_mjcf_camera(s, mjcf)
    )


def tf_broadcasts(
    description: RobotDescription, mjcf: MjcfFacts | None, derivation: CameraDerivation
) -> tuple[TfBroadcast, ...]:
    """base_frame -> optical frame for every liftable RGB camera and every depth camera
    with its own optical frame and an existing MJCF camera, in sensor order.

    Never for a link-framed camera (it would clobber the state publisher's TF) and never
    without a sim (the drivers own those frames then).
    """
    if description.sim is None:
        return ()
    liftable = {s.name for s in derivation.liftable}
    out: list[TfBroadcast] = []
    for sensor in description.sensors:
        if sensor.name in liftable or _broadcastable_depth(sensor, description, mjcf):
            assert sensor.metadata.mjcf_camera is not None  # both branches imply it
            out.append(
                TfBroadcast(
                    parent=description.base_frame,
                    child=sensor.frame_id,
                    sensor=sensor.name,
                    mjcf_camera=sensor.metadata.mjcf_camera,
                )
            )
    return tuple(out)


def _broadcastable_depth(
    sensor: SensorSpec, description: RobotDescription, mjcf: MjcfFacts | None
) -> bool:
    return (
        sensor.modality == "depth"
        and sensor.has_optical_frame
        and sensor.frame_id not in description.links
        and has_mjcf_camera(sensor, mjcf)
    )
