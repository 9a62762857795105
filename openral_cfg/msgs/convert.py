"""numpy <-> ROS 2 message helpers (rosbags message classes from ``msgs.typestore()``).

Conventions kept here once: stamps are sim seconds as float on our side and
``builtin_interfaces/Time`` on the wire, converted exactly (integer nanoseconds);
quaternions are (w, x, y, z) on our side and x, y, z, w fields on the wire; images are
row-major with ``step = width * bytes per pixel``; point clouds are x, y, z FLOAT32.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from openral_cfg.geometry import make_transform, matrix_to_quat, quat_to_matrix
from openral_cfg.msgs import message_class

FLOAT32 = 7  # sensor_msgs/PointField datatype
_ENCODINGS: dict[str, tuple[np.dtype[Any], int]] = {
    "rgb8": (np.dtype(np.uint8), 3),
    "32FC1": (np.dtype("<f4"), 1),
    "32SC1": (np.dtype("<i4"), 1),
    "mono8": (np.dtype(np.uint8), 1),
}


# -- time and headers ---------------------------------------------------------------

MAX_STAMP_S = 4.0e6  # below this, t * 1e9 in float is within 0.5 ns of the exact value


def to_time(t: float) -> Any:
    """Seconds -> builtin_interfaces/Time, to the nearest nanosecond, so ``from_time``
    gives back the same float for stamps on a nanosecond grid (k / rate)."""
    ns = time_ns(t)
    return message_class("builtin_interfaces/msg/Time")(sec=ns // 1_000_000_000,
                                                        nanosec=ns % 1_000_000_000)


def from_time(stamp: Any) -> float:
    return (int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)) / 1e9


def time_ns(t: float) -> int:
    """Seconds -> integer nanoseconds (stamps and bag log times). Plain float arithmetic
    is exact to the nanosecond below MAX_STAMP_S (46 days of sim time); past it, the
    float's exact value (``Fraction``) is used."""
    t = float(t)
    if not 0.0 <= t < MAX_STAMP_S:
        if not np.isfinite(t) or t < 0:
            raise ValueError(f"stamp {t!r} is not a finite, non-negative time")
        return round(Fraction(t) * 1_000_000_000)
    return round(t * 1e9)


def header(t: float, frame_id: str) -> Any:
    return message_class("std_msgs/msg/Header")(stamp=to_time(t), frame_id=frame_id)


# -- geometry -------------------------------------------------------------------------

def transform_msg(matrix: np.ndarray) -> Any:
    m = np.asarray(matrix, dtype=float)
    w, x, y, z = matrix_to_quat(m[:3, :3])
    vec = message_class("geometry_msgs/msg/Vector3")
    quat = message_class("geometry_msgs/msg/Quaternion")
    return message_class("geometry_msgs/msg/Transform")(
        translation=vec(x=float(m[0, 3]), y=float(m[1, 3]), z=float(m[2, 3])),
        rotation=quat(x=float(x), y=float(y), z=float(z), w=float(w)))


def transform_matrix(tf: Any) -> np.ndarray:
    r = tf.rotation
    q = np.array([r.w, r.x, r.y, r.z], dtype=float)
    t = tf.translation
    return make_transform(quat_to_matrix(q), (t.x, t.y, t.z))


def pose_msg(xyz: tuple[float, float, float] | np.ndarray) -> Any:
    point = message_class("geometry_msgs/msg/Point")
    quat = message_class("geometry_msgs/msg/Quaternion")
    return message_class("geometry_msgs/msg/Pose")(
        position=point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
        orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0))


# -- images ---------------------------------------------------------------------------

def image_msg(t: float, frame_id: str, data: np.ndarray, encoding: str) -> Any:
    """A sensor_msgs/Image holding ``data`` ((h, w) or (h, w, c), C order)."""
    dtype, channels = _ENCODINGS[encoding]
    arr = np.ascontiguousarray(data, dtype=dtype)
    h, w = arr.shape[:2]
    if arr.size != h * w * channels:
        raise ValueError(f"{encoding} image of shape {data.shape} has the wrong channel count")
    return message_class("sensor_msgs/msg/Image")(
        header=header(t, frame_id), height=h, width=w, encoding=encoding, is_bigendian=0,
        step=w * channels * dtype.itemsize,
        data=np.frombuffer(arr.tobytes(), dtype=np.uint8))


def image_array(msg: Any) -> np.ndarray:
    """The pixels of a sensor_msgs/Image as (h, w) or (h, w, c), a fresh array."""
    dtype, channels = _ENCODINGS[msg.encoding]
    if msg.is_bigendian:
        dtype = dtype.newbyteorder(">")
    row = msg.width * channels * dtype.itemsize
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.step)[:, :row]
    arr = np.ascontiguousarray(raw).view(dtype).reshape(msg.height, msg.width, channels)
    arr = arr.astype(dtype.newbyteorder("="), copy=True)
    return arr[:, :, 0] if channels == 1 else arr


def camera_info_msg(t: float, frame_id: str, width: int, height: int, fx: float, fy: float,
                    cx: float, cy: float) -> Any:
    """Pinhole CameraInfo without distortion (the simulator renders an ideal camera)."""
    k = np.array([fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0])
    p = np.array([fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    roi = message_class("sensor_msgs/msg/RegionOfInterest")(
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return message_class("sensor_msgs/msg/CameraInfo")(
        header=header(t, frame_id), height=height, width=width, distortion_model="plumb_bob",
        d=np.zeros(5), k=k, r=np.eye(3).ravel(), p=p, binning_x=0, binning_y=0, roi=roi)


# -- point clouds -----------------------------------------------------------------------

def point_cloud2_msg(t: float, frame_id: str, points: np.ndarray) -> Any:
    pts = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
    field = message_class("sensor_msgs/msg/PointField")
    fields = [field(name=n, offset=4 * i, datatype=FLOAT32, count=1)
              for i, n in enumerate("xyz")]
    return message_class("sensor_msgs/msg/PointCloud2")(
        header=header(t, frame_id), height=1, width=pts.shape[0], fields=fields,
        is_bigendian=False, point_step=12, row_step=12 * pts.shape[0],
        data=np.frombuffer(pts.tobytes(), dtype=np.uint8), is_dense=True)


def point_cloud2_xyz(msg: Any) -> np.ndarray:
    """(n, 3) float32 x, y, z of a PointCloud2 (any field layout with FLOAT32 x, y, z)."""
    offsets = {f.name: int(f.offset) for f in msg.fields if f.datatype == FLOAT32}
    if not {"x", "y", "z"} <= set(offsets) or msg.is_bigendian:
        raise ValueError("PointCloud2 has no little-endian FLOAT32 x, y, z fields")
    n = int(msg.width) * int(msg.height)
    dtype = np.dtype({"names": ["x", "y", "z"], "formats": ["<f4"] * 3,
                      "offsets": [offsets["x"], offsets["y"], offsets["z"]],
                      "itemsize": int(msg.point_step)})
    rec = np.frombuffer(bytes(msg.data), dtype=dtype, count=n)
    return np.stack([rec["x"], rec["y"], rec["z"]], axis=1).astype(np.float32)
