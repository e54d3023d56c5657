"""QoS profiles of the node suite, in one place.

Sensor input is best-effort ``sensor_data`` by default (a late frame is worth less than the next one; a node's
``camera_qos`` parameter can make it reliable, e.g. for bag replay); results that a late
joiner must still see (the latest grasp, the camera pose) are RELIABLE + TRANSIENT_LOCAL with depth 1; commands are
RELIABLE with a small queue.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

__all__ = ["SENSOR", "LATCHED", "COMMANDS", "RELIABLE_STREAM", "camera_qos"]

SENSOR = qos_profile_sensor_data
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
COMMANDS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
RELIABLE_STREAM = QoSProfile(depth=5, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
"""For camera streams that must not lose a frame. With Fast DDS's built-in transports, best-effort 1.2 MB depth
images were measured to arrive 6-7 times in 50 (UDP fragments); the project's participant profile
(config/fastdds_large_messages.xml: 16 MB shared-memory segments) delivered 50 of 50, so sensor_data serves."""

CAMERA_QOS = {"sensor_data": SENSOR, "reliable": RELIABLE_STREAM}


def camera_qos(name: str) -> QoSProfile:
    """The camera subscription / publication profile by name: "sensor_data" (default) or "reliable"."""
    if name not in CAMERA_QOS:
        raise ValueError(f"camera_qos must be one of {sorted(CAMERA_QOS)}, got {name!r}")
    return CAMERA_QOS[name]
