"""bayesgrasp_ros: thin ROS 2 adapters over bayesgrasp_core.

``conversions`` is the only module that knows both ROS messages and arrays; nodes convert, call the core, convert
back. ``request_grasp`` is a command-line client of the grasp-request service (``ros2 run bayesgrasp_ros
request_grasp``), usable where ros2cli (``ros2 service call``) is absent.
"""
