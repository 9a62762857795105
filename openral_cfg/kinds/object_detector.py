"""object_detector: 2-D boxes on the plan's detection camera (sim: from segmentation)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from openral_cfg import topics as T
from openral_cfg.compiler.params import ObjectDetectorParams
from openral_cfg.kinds.spec import KindSpec, Ports

if TYPE_CHECKING:
    from openral_cfg.compiler.graph import NodeInputs


def present(inputs: NodeInputs) -> bool:
    return inputs.options.enable_object_detector and inputs.cameras.detection is not None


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
    name="object_detector", params=ObjectDetectorParams, present=present, build=build,
    ports=ports, runtime="openral_cfg.runtime.components.object_detector:ObjectDetector",
)
