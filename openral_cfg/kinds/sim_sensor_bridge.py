"""sim_sensor_bridge: renders the simulator's cameras (RGB, depth, points, the detector's
segmentation) and broadcasts base -> optical frames; shares mujoco_sim's world (SimHost)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from openral_cfg import topics as T
from openral_cfg.compiler.params import BridgeCamera, SimSensorBridgeParams
from openral_cfg.kinds.spec import KindSpec, Ports

if TYPE_CHECKING:
    from openral_cfg.compiler.graph import NodeInputs
    from openral_cfg.description.models import SensorSpec


def build(inputs: NodeInputs) -> SimSensorBridgeParams:
    from openral_cfg.compiler import cameras as cam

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
    present=lambda inputs: inputs.description.sim is not None,
    build=build, ports=ports,
    runtime="openral_cfg.runtime.components.sim_sensor_bridge:SimSensorBridge",
)
