"""sim_sensor_bridge: renders the simulator's cameras (RGB, depth, points, the detector's
segmentation) and broadcasts base -> optical frames; shares mujoco_sim's world (SimHost)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field

from openral_cfg import topics as T
from openral_cfg.contracts.params import Params, Rate, Topic
from openral_cfg.description.models import (
    Intrinsics,
    PositiveFinite,
    RosName,
)
from openral_cfg.kinds import mujoco_sim
from openral_cfg.kinds.cameras import TfBroadcast
from openral_cfg.kinds.spec import KindSpec, Ports


class BridgeCamera(Params):
    sensor: RosName
    modality: Literal["rgb", "depth"]
    mjcf_camera: RosName
    frame_id: RosName
    intrinsics: Intrinsics
    rate_hz: Rate
    range_min_m: PositiveFinite | None = None
    range_max_m: PositiveFinite | None = None
    image_topic: Topic | None = None  # rgb
    depth_topic: Topic | None = None  # depth
    points_topic: Topic | None = None  # depth
    segmentation_topic: Topic | None = None  # rgb, sim only, when the detector needs it
    # The segmentation pass stands in for the detector's inference, so it runs at the
    # detector's rate (on frames of this camera), not at the camera's.
    segmentation_rate_hz: Rate | None = None

class SimSensorBridgeParams(Params):
    rate_hz: Rate = 50.0  # tick rate; each camera renders at its own rate_hz
    base_frame: RosName
    base_body: RosName
    render_scale: Annotated[float, Field(gt=0, le=4)] = 1.0
    shadows: bool = False
    # Offscreen multisampling (MSAA). Off by default: on a CPU renderer 4x MSAA triples the
    # cost of an RGB frame, and blended edge pixels would corrupt segmentation ids.
    msaa_samples: Annotated[int, Field(ge=0, le=16)] = 0
    cameras: tuple[BridgeCamera, ...]
    tf_broadcasts: tuple[TfBroadcast, ...]


if TYPE_CHECKING:
    from openral_cfg.description.models import SensorSpec
    from openral_cfg.kinds.spec import NodeInputs


def build(inputs: NodeInputs) -> SimSensorBridgeParams:
    from openral_cfg.kinds import cameras as cam

    d = inputs.description
    assert d.sim is not None
    detection = inputs.cameras.detection
    segmented = (
        detection.sensor_id if (detection and inputs.options.enable_object_detector) else None
    )
    return SimSensorBridgeParams(
        base_frame=d.base_frame,
        base_body=d.sim.base_body,
        cameras=tuple(_camera(s, segmented) for s in cam.bridged_cameras(d, inputs.mjcf)),
        tf_broadcasts=inputs.tfs,
    )


def _camera(s: SensorSpec, segmented: str | None) -> BridgeCamera:
    assert s.intrinsics is not None and s.metadata.mjcf_camera is not None
    rgb = s.modality == "rgb"
    seg = s.name == segmented
    return BridgeCamera(
        sensor=s.name,
        modality="rgb" if rgb else "depth",
        mjcf_camera=s.metadata.mjcf_camera,
        frame_id=s.frame_id,
        intrinsics=s.intrinsics,
        rate_hz=s.rate_hz,
        range_min_m=s.range_min_m,
        range_max_m=s.range_max_m,
        image_topic=T.image_topic(s.name) if rgb else None,
        depth_topic=None if rgb else T.depth_topic(s.name),
        points_topic=None if rgb else T.points_topic(s.name),
        # Ground-truth segmentation is rendered only for the camera the detector reads.
        segmentation_topic=T.segmentation_topic(s.name) if seg else None,
    )


def ports(p: SimSensorBridgeParams) -> Ports:
    streams: list[T.Port] = []
    for c in p.cameras:
        streams += [(t, kind) for t, kind in (
            (c.image_topic, T.IMAGE_MSG), (c.segmentation_topic, T.SEGMENTATION_MSG),
            (c.depth_topic, T.IMAGE_MSG), (c.points_topic, T.POINT_CLOUD2_MSG)) if t is not None]
    # Live mounts on /tf, mounts welded to the base on /tf_static: which is which is a
    # fact of the MJCF the bridge reads at start, so it holds both ports.
    tf: list[T.Port] = [(T.TF, T.TF_MSG), (T.TF_STATIC, T.TF_MSG)] if p.tf_broadcasts else []
    return (*tf, *streams), ()


KIND = KindSpec(
    name="sim_sensor_bridge", params=SimSensorBridgeParams,
    presence=mujoco_sim.has_sim, added_by=mujoco_sim.KIND.added_by,
    # It renders the simulator's MjData, so it runs in the simulator's process.
    hosted_by=mujoco_sim.KIND.name,
    build=build, ports=ports,
    runtime="openral_cfg.components.sim_sensor_bridge:SimSensorBridge",
)
