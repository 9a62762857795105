"""ROS 2 message types for every topic of a plan, and the one typestore that knows them all.

rosbags ships the ROS 2 Jazzy definitions (sensor_msgs, geometry_msgs, tf2_msgs,
trajectory_msgs, diagnostic_msgs, visualization_msgs, rosgraph_msgs, ...). What it lacks
is kept here as ``.msg`` text under ``msg/<package>/<Type>.msg``: ``vision_msgs`` (as
released for ROS 2), ``octomap_msgs/Octomap`` and the project's own ``openral_msgs``.
``typestore()`` registers them on top of Jazzy; it is the single source of message
classes, CDR (de)serialisation and ``ros2msg`` schema text (``msgdef``), for the
in-process wire codecs, the recorder and any other transport.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

MSG_DIR = Path(__file__).parent / "msg"
STORE = Stores.ROS2_JAZZY

def project_msg_texts() -> dict[str, str]:
    """``pkg/msg/Type`` -> ``.msg`` text of every definition kept in the project."""
    out: dict[str, str] = {}
    for path in sorted(MSG_DIR.glob("*/*.msg")):
        out[f"{path.parent.name}/msg/{path.stem}"] = path.read_text(encoding="utf-8")
    return out


@cache
def typestore() -> Typestore:
    """Jazzy's typestore with vision_msgs, octomap_msgs and openral_msgs registered.

    Built once per process (parsing and code generation take ~0.1 s); treat it as
    read-only."""
    store = get_typestore(STORE)
    types: dict[str, Any] = {}
    for name, text in project_msg_texts().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def msgdef(msg_type: str) -> str:
    """The ``ros2msg`` schema text of ``msg_type``: its definition, then each dependency
    after a line of 80 ``=`` and ``MSG: pkg/Type`` (what rosbag2 writes into MCAP)."""
    text, _ = typestore().generate_msgdef(msg_type, ros_version=2)
    return text


def message_class(msg_type: str) -> type[Any]:
    return typestore().types[msg_type]


def serialize(msg: Any, msg_type: str) -> bytes:
    """CDR (little endian, with the 4-byte encapsulation header) as ROS 2 puts on the wire."""
    return bytes(typestore().serialize_cdr(msg, msg_type))


def deserialize(data: bytes, msg_type: str) -> Any:
    return typestore().deserialize_cdr(data, msg_type)
