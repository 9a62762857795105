"""Every topic name of the graph and every ROS 2 message type a port carries: one place.

Params models take their default topics from here, the component kinds
(``openral_cfg/kinds``) declare their ports with these names and types, and the plan
records them (``RuntimePlan.topics``). No other module spells a topic.
"""

from __future__ import annotations

# -- names ---------------------------------------------------------------------------------
TF = "/tf"
TF_STATIC = "/tf_static"
JOINT_STATES = "/openral/joint_states"
TASK_COMMAND = "/openral/task/joint_command"
KERNEL_COMMAND = "/openral/kernel/joint_command"  # the only command the simulator reads
KERNEL_STATUS = "/openral/kernel/status"
OCTREE = "/openral/octomap/octree"
WORLD_VOXELS = "/openral/world_voxels"
# The octree projected to the floor, map frame: seen free / occupied / unknown cells (the
# grab task plans its base on it; the real octomap_server publishes ``projected_map``).
PROJECTED_MAP = "/openral/octomap/projected_map"
DETECTIONS = "/openral/perception/objects"
WORLD_OBJECTS = "/openral/world_state/detected_objects"
# The grab task's grasp declaration (only in a plan whose kernel has the grasp exclusion).
GRASP = "/openral/task/grasp"
# The grab task says which track it holds (every grab plan): from the lift on, until it
# lets go. A GraspDeclaration, read by world_state only (never by the kernel).
HELD = "/openral/task/held"
CAMERA_TOPIC_PREFIX = "/openral/cameras"
# Not ports of a component: sim time and the lockstep's acknowledgements (DDS runs), and
# the recorder's Foxglove markers (bags).
CLOCK = "/clock"
LOCKSTEP_PREFIX = "/openral/lockstep"
VIZ_VOXELS = "/openral/viz/voxels"
VIZ_OBJECTS = "/openral/viz/objects"
VIZ_DETECTIONS = "/openral/viz/detections"


def lockstep_ack_topic(process: str) -> str:
    return f"{LOCKSTEP_PREFIX}/{process}"


# The simulator's notice that the run ends after a tick (a process asked it to: the grab
# task finished); every other process reads it (transport/lockstep.py).
LOCKSTEP_END = f"{LOCKSTEP_PREFIX}/end"


def image_topic(sensor: str) -> str:
    return f"{CAMERA_TOPIC_PREFIX}/{sensor}/image"


def depth_topic(sensor: str) -> str:
    return f"{CAMERA_TOPIC_PREFIX}/{sensor}/depth"


def points_topic(sensor: str) -> str:
    return f"{CAMERA_TOPIC_PREFIX}/{sensor}/points"


def segmentation_topic(sensor: str) -> str:
    return f"{CAMERA_TOPIC_PREFIX}/{sensor}/segmentation"


# /tf and /tf_static are the topics with several publishers (as in ROS): each broadcaster
# owns its own frames. Every other topic has exactly one writer.
MULTI_PUBLISHER_TOPICS = frozenset({TF, TF_STATIC})

# -- ROS 2 message types of the ports -------------------------------------------------------
JOINT_STATE_MSG = "sensor_msgs/msg/JointState"
JOINT_TRAJECTORY_MSG = "trajectory_msgs/msg/JointTrajectory"
TF_MSG = "tf2_msgs/msg/TFMessage"
IMAGE_MSG = "sensor_msgs/msg/Image"
POINT_CLOUD2_MSG = "sensor_msgs/msg/PointCloud2"
SEGMENTATION_MSG = "openral_msgs/msg/LabelledSegmentation"
OCTOMAP_MSG = "octomap_msgs/msg/Octomap"
VOXEL_GRID_MSG = "openral_msgs/msg/VoxelGrid"
OCCUPANCY_GRID_MSG = "nav_msgs/msg/OccupancyGrid"
DETECTION2D_ARRAY_MSG = "vision_msgs/msg/Detection2DArray"
WORLD_OBJECTS_MSG = "openral_msgs/msg/WorldObjects"
DIAGNOSTIC_ARRAY_MSG = "diagnostic_msgs/msg/DiagnosticArray"
GRASP_DECLARATION_MSG = "openral_msgs/msg/GraspDeclaration"
# Types of the recorder's and the DDS lockstep's own topics (not ports of a component).
CAMERA_INFO_MSG = "sensor_msgs/msg/CameraInfo"
DETECTION3D_ARRAY_MSG = "vision_msgs/msg/Detection3DArray"
CLOCK_MSG = "rosgraph_msgs/msg/Clock"
MARKER_ARRAY_MSG = "visualization_msgs/msg/MarkerArray"
IMAGE_MARKER_ARRAY_MSG = "foxglove_msgs/msg/ImageMarkerArray"

SENSOR_STREAM_TYPES = frozenset({IMAGE_MSG, POINT_CLOUD2_MSG, SEGMENTATION_MSG})

Port = tuple[str, str]  # (topic, ROS 2 message type)
TF_IN: tuple[Port, ...] = ((TF, TF_MSG), (TF_STATIC, TF_MSG))  # what every TF user reads


# Readers of state take the newest sample and judge its age themselves, so on DDS they
# request best effort (which matches a reliable writer, as ROS 2's own readers of these do).
BEST_EFFORT_READERS = frozenset({JOINT_STATES, TF, CLOCK})


def topic_qos(topic: str, msg_type: str) -> str:
    """The QoS a topic's publisher offers, in the plan, the bag and on the wire alike:
    sensor streams best effort, /tf_static transient local (depth 1), everything else
    reliable (the voxel grid and the octree too: live streams judged by their stamps, which
    a late reader must not be handed from the past)."""
    if topic == TF_STATIC:
        return "transient_local"
    return "sensor_data" if msg_type in SENSOR_STREAM_TYPES else "reliable"
