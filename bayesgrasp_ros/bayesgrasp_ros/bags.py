"""Record and replay the camera topics as rosbag2 MCAP bags, without rosbag2 (``rosbags`` writes and reads them).

``ros2 run bayesgrasp_ros record_bag --out BAG [--frames 3] [--topic ...]`` subscribes the camera topics (raw, so the
bytes are stored as they came) and writes a rosbag2 (metadata version 9, MCAP storage, zstd chunk compression) that ``ros2 bag info`` and
``ros2 bag play`` read on a regular install; it stops after ``--frames`` depth images (or ``--duration`` seconds).

``ros2 run bayesgrasp_ros play_bag --bag BAG [--period 1.0] [--loop N]`` publishes the recorded messages again
(header stamps untouched) in the recorded order, pausing ``--period`` seconds after each
CameraInfo (one frame per period (not the recorded timing: tests need time per frame), latched topics once with TRANSIENT_LOCAL.

Message definitions and type hashes come from the rosbags type store of ROS 2 Jazzy.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from bayesgrasp_ros.node_main import signal_stops, stopped_by_signal
from bayesgrasp_ros.qos import LATCHED, SENSOR, camera_qos

__all__ = ["DEFAULT_TOPICS", "record", "play", "main_record", "main_play"]

DEFAULT_TOPICS = {
    "/camera/depth/image_raw": "sensor_msgs/msg/Image",
    "/camera/depth/camera_info": "sensor_msgs/msg/CameraInfo",
    "/camera/depth/pose": "geometry_msgs/msg/PoseStamped",
}
_LATCHED_TYPES = {"geometry_msgs/msg/PoseStamped"}
_IMAGE_TYPE = "sensor_msgs/msg/Image"
_INFO_TYPE = "sensor_msgs/msg/CameraInfo"


def _ros_type(msgtype: str):  # noqa: ANN202 - a message class
    pkg, _, name = msgtype.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


def record(out: Path, topics: dict[str, str], frames: int, duration_s: float) -> dict[str, int]:
    """Record raw messages of topics into a new bag at out; returns the message count per topic."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    counts = {t: 0 for t in topics}
    rclpy.init()
    node = Node("bag_recorder")
    try:
        writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)  # MCAP chunk compression
        with writer:
            conns = {t: writer.add_connection(t, m, typestore=typestore) for t, m in topics.items()}

            def callback(topic: str, capped: bool):
                def store(data: bytes) -> None:
                    if capped and counts[topic] >= frames:  # exactly `frames` images and CameraInfos
                        return
                    writer.write(conns[topic], node.get_clock().now().nanoseconds, data)
                    counts[topic] += 1
                return store

            for t, m in topics.items():
                node.create_subscription(_ros_type(m), t, callback(t, m not in _LATCHED_TYPES),
                                         LATCHED if m in _LATCHED_TYPES else SENSOR, raw=True)
            image_topics = [t for t, m in topics.items() if m == _IMAGE_TYPE]
            end = time.monotonic() + duration_s
            with signal_stops():  # a signal: the bag is closed with what it has
                while (rclpy.ok() and time.monotonic() < end
                       and (not image_topics or min(counts[t] for t in image_topics) < frames)):
                    rclpy.spin_once(node, timeout_sec=0.05)
                # let the partners (CameraInfo) of the last image arrive
                settle = time.monotonic() + 0.5
                while rclpy.ok() and time.monotonic() < settle:
                    rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return counts


def play(bag: Path, period_s: float, loops: int, qos: str = "sensor_data", wait_for_subscribers_s: float = 10.0,
         restamp: bool = False) -> int:
    """Publish the bag's messages again, frame by frame (see the module docstring); returns the frames published.
    loops = 0 plays until interrupted; restamp gives each frame (image and CameraInfo alike) the current time, as a
    live camera (benchmarks of frame-to-grasp latency need it)."""
    from rosbags.rosbag2 import Reader

    rclpy.init()
    node = Node("bag_player")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    published = 0
    try:
        with Reader(bag) as reader:
            pubs = {c.topic: node.create_publisher(_ros_type(c.msgtype), c.topic,
                                                   LATCHED if c.msgtype in _LATCHED_TYPES else camera_qos(qos))
                    for c in reader.connections}
            # deserialized before publishing: raw (serialized) large images published from Python were lost
            # on the way (0 of 8 arrived in a measurement here), the same images as messages arrive
            messages = [(c.topic, c.msgtype, deserialize_message(bytes(raw), _ros_type(c.msgtype)))
                        for c, _, raw in reader.messages()]
        deadline = time.monotonic() + wait_for_subscribers_s
        while time.monotonic() < deadline and not any(p.get_subscription_count() for p in pubs.values()):
            executor.spin_once(timeout_sec=0.05)
        loop = 0
        stamp = node.get_clock().now().to_msg()  # a CameraInfo takes the stamp of the image before it
        while (loops == 0 or loop < loops) and rclpy.ok():
            loop += 1
            for topic, msgtype, msg in messages:
                if not rclpy.ok():
                    break
                if restamp and msgtype in (_IMAGE_TYPE, _INFO_TYPE):
                    if msgtype == _IMAGE_TYPE:
                        stamp = node.get_clock().now().to_msg()
                    msg.header.stamp = stamp
                pubs[topic].publish(msg)
                published += msgtype == _IMAGE_TYPE
                if msgtype == _INFO_TYPE:  # a frame is complete once its CameraInfo is out
                    end = time.monotonic() + period_s
                    while rclpy.ok() and time.monotonic() < end:
                        executor.spin_once(timeout_sec=0.02)
    except BaseException as err:  # noqa: BLE001 - a signal stops the replay (how `--loop 0` ends); others re-raised
        if not stopped_by_signal(err):
            raise
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return published


def main_record(argv: list[str] | None = None) -> int:
    """``ros2 run bayesgrasp_ros record_bag``."""
    parser = argparse.ArgumentParser(prog="record_bag", description="Record the camera topics into a rosbag2 MCAP bag.")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--frames", type=int, default=3, help="stop after this many depth images")
    parser.add_argument("--duration", type=float, default=60.0, help="stop after this many seconds at most")
    parser.add_argument("--topic", action="append", metavar="NAME=TYPE", help="e.g. /camera/depth/image_raw=sensor_msgs/msg/Image")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(sys.argv if argv is None else argv)[1:])
    topics = dict(t.split("=", 1) for t in args.topic) if args.topic else DEFAULT_TOPICS
    if args.out.exists():
        parser.error(f"{args.out} exists")
    try:
        counts = record(args.out, topics, args.frames, args.duration)
    except BaseException as err:  # noqa: BLE001 - a signal before spinning: exit 1; others re-raised
        if not stopped_by_signal(err):
            raise
        return 1
    print(f"wrote {args.out}: " + ", ".join(f"{t} x{n}" for t, n in counts.items()))
    return 0


def main_play(argv: list[str] | None = None) -> int:
    """``ros2 run bayesgrasp_ros play_bag``."""
    parser = argparse.ArgumentParser(prog="play_bag", description="Replay a camera bag frame by frame.")
    parser.add_argument("--bag", type=Path, required=True)
    parser.add_argument("--period", type=float, default=1.0, help="seconds between depth frames")
    parser.add_argument("--loop", type=int, default=1, help="how many times to play the bag (0: until stopped)")
    parser.add_argument("--restamp", action="store_true", help="stamp each frame with the current time (a live camera)")
    parser.add_argument("--qos", choices=["sensor_data", "reliable"], default="sensor_data",
                        help="camera topics' QoS (reliable loses no frame; the subscribers must be reliable too)")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(sys.argv if argv is None else argv)[1:])
    try:
        n = play(args.bag, args.period, args.loop, args.qos, restamp=args.restamp)
    except BaseException as err:  # noqa: BLE001 - a signal before spinning: exit 1; others re-raised
        if not stopped_by_signal(err):
            raise
        return 1
    print(f"played {n} frames from {args.bag}")
    return 0


if __name__ == "__main__":
    sys.exit(main_record())
