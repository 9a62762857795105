"""octomap_server: integrates the depth sensor's point clouds into an OctoMap (map frame)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Field

from openral_cfg import topics as T
from openral_cfg.contracts.params import Params, Probability, Rate, Topic
from openral_cfg.description.models import (
    RosName,
)
from openral_cfg.kinds.spec import KindSpec, Ports


class OctomapServerParams(Params):
    # Which program builds the map in a ROS 2 launch: the project's own node, or the real
    # octomap_server package's octomap_server_node (docs/ros2.md). The in-process run
    # always uses the project's own (the same OctoMap library underneath).
    implementation: Literal["openral", "ros2"] = "openral"
    rate_hz: Rate = 5.0
    resolution: Annotated[float, Field(ge=0.01, le=0.5)] = 0.05
    max_range_m: Annotated[float, Field(gt=0, le=20)] = 4.0
    occupancy_threshold: Probability = 0.6
    prob_hit: Probability = 0.7
    prob_miss: Probability = 0.4
    clamping_min: Probability = 0.12
    clamping_max: Probability = 0.97
    speckle_filter: bool = True
    # OctoMap's computeDiscreteUpdate: endpoints are merged per cell before ray casting,
    # one ray per occupied cell instead of per pixel (same map at this resolution).
    discretize: bool = True
    map_frame: RosName
    sensor_frame: RosName
    cloud_topic: Topic
    octree_topic: Topic = T.OCTREE
    # The octree projected to the floor (perception/projected_map.py), map frame: occupied
    # where an occupied leaf is in [projected_z_min_m, projected_z_max_m], free where free
    # leaves cover [projected_z_min_m, projected_free_z_max_m] and nothing is occupied,
    # unknown elsewhere. Published with the first update and then at most every
    # projected_period_s of sim time (stamps, not the wall clock).
    projected_map_topic: Topic = T.PROJECTED_MAP
    projected_period_s: Annotated[float, Field(gt=0, le=60)] = 0.5
    projected_z_min_m: Annotated[float, Field(ge=0, le=3)] = 0.06
    projected_z_max_m: Annotated[float, Field(gt=0, le=3)] = 1.55
    projected_free_z_max_m: Annotated[float, Field(gt=0, le=3)] = 0.30


if TYPE_CHECKING:
    from openral_cfg.contracts.options import LaunchOptions
    from openral_cfg.description.models import RobotDescription
    from openral_cfg.kinds.spec import NodeInputs


def presence(description: RobotDescription, options: LaunchOptions) -> bool:
    return options.enable_octomap


def requires(inputs: NodeInputs) -> bool:
    return inputs.cloud_source is not None  # else OR403 has refused the compile


def build(inputs: NodeInputs) -> OctomapServerParams:
    assert inputs.cloud_source is not None
    return OctomapServerParams(
        map_frame=inputs.description.map_frame,
        sensor_frame=inputs.cloud_source.frame_id,
        cloud_topic=T.points_topic(inputs.cloud_source.name),
    )


def ports(p: OctomapServerParams) -> Ports:
    return (((p.octree_topic, T.OCTOMAP_MSG), (p.projected_map_topic, T.OCCUPANCY_GRID_MSG)),
            ((p.cloud_topic, T.POINT_CLOUD2_MSG), *T.TF_IN))


# The real ROS 2 node a plan's `implementation: ros2` octomap_server launches.
ROS2_PACKAGE = "octomap_server"
ROS2_EXECUTABLE = "octomap_server_node"


def uses_ros2_octomap(node: Any) -> bool:
    """True iff a plan node (kind, params) is the real octomap_server package's node in a
    ROS 2 launch: not an `openral node`, so not part of the lockstep."""
    return node.kind == "octomap_server" and node.params.get("implementation") == "ros2"


KIND = KindSpec(
    name="octomap_server", params=OctomapServerParams, presence=presence, requires=requires,
    added_by="--enable-octomap", build=build, ports=ports,
    runtime="openral_cfg.components.octomap_server:OctomapServer",
    pipelined=True,
)
