"""object_detector: 2-D boxes on the plan's detection camera (sim: from segmentation)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

from pydantic import Field

from openral_cfg import topics as T
from openral_cfg.contracts.params import Params, Rate, Topic
from openral_cfg.description.models import (
    RosName,
)
from openral_cfg.kinds.spec import KindSpec, Ports


class ObjectDetectorParams(Params):
    rate_hz: Rate = 5.0
    sensor_id: RosName
    image_topic: Topic
    segmentation_topic: Topic
    detections_topic: Topic = T.DETECTIONS
    min_visible_pixels: Annotated[int, Field(ge=1)] = 150
    box_jitter_px: Annotated[float, Field(ge=0, le=50)] = 0.0
    drop_probability: Annotated[float, Field(ge=0, lt=1)] = 0.0
    false_positive_rate: Annotated[float, Field(ge=0, le=5)] = 0.0


if TYPE_CHECKING:
    from openral_cfg.contracts.options import LaunchOptions
    from openral_cfg.description.models import RobotDescription
    from openral_cfg.kinds.spec import NodeInputs


def presence(description: RobotDescription, options: LaunchOptions) -> bool:
    return options.enable_object_detector


def requires(inputs: NodeInputs) -> bool:
    return inputs.cameras.detection is not None  # else OR402 has refused the compile


def build(inputs: NodeInputs) -> ObjectDetectorParams:
    detection = inputs.cameras.detection
    assert detection is not None
    return ObjectDetectorParams(
        sensor_id=detection.sensor_id,
        image_topic=detection.image_topic,
        segmentation_topic=T.segmentation_topic(detection.sensor_id),
    )


def ports(p: ObjectDetectorParams) -> Ports:
    return ((p.detections_topic, T.DETECTION2D_ARRAY_MSG),), (
        (p.image_topic, T.IMAGE_MSG), (p.segmentation_topic, T.SEGMENTATION_MSG))


KIND = KindSpec(
    name="object_detector", params=ObjectDetectorParams, presence=presence, requires=requires,
    added_by="--enable-object-detector", build=build, ports=ports,
    runtime="openral_cfg.components.object_detector:ObjectDetector",
    pipelined=True,
)
