"""QoS profiles of the node suite, in one place.

Sensor input is best-effort ``sensor_data`` (a late frame is worth less than the next one); results that a late
joiner must still see (the latest grasp, the camera pose) are RELIABLE + TRANSIENT_LOCAL with depth 1; commands are
RELIABLE with a small queue.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

__all__ = ["SENSOR", "LATCHED", "COMMANDS"]

SENSOR = qos_profile_sensor_data
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
COMMANDS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
