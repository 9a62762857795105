"""octomap_server: integrates the depth sensor's point clouds into an OctoMap (map frame)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from openral_cfg import topics as T
from openral_cfg.compiler.params import OctomapServerParams
from openral_cfg.kinds.spec import KindSpec, Ports

if TYPE_CHECKING:
    from openral_cfg.compiler.graph import NodeInputs


def present(inputs: NodeInputs) -> bool:
    return inputs.options.enable_octomap and inputs.cloud_source is not None


def build(inputs: NodeInputs) -> OctomapServerParams:
    assert inputs.cloud_source is not None
    return OctomapServerParams(
        map_frame=inputs.description.map_frame,
        sensor_frame=inputs.cloud_source.frame_id,
        cloud_topic=T.points_topic(inputs.cloud_source.name),
    )


def ports(p: OctomapServerParams) -> Ports:
    return ((p.octree_topic, T.OCTOMAP_MSG),), ((p.cloud_topic, T.POINT_CLOUD2_MSG), *T.TF_IN)


KIND = KindSpec(
    name="octomap_server", params=OctomapServerParams, present=present, build=build,
    ports=ports, runtime="openral_cfg.runtime.components.octomap_server:OctomapServer",
)
