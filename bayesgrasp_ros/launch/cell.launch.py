"""The cell on a regular Jazzy install: sim_bridge's sim_node and the three bayesgrasp nodes with their YAML files.

    ros2 launch bayesgrasp_ros cell.launch.py            # then: ros2 run bayesgrasp_ros cell --no-bringup
    ros2 launch bayesgrasp_ros cell.launch.py sim:=false # a real cell: camera driver and arm controller instead

The same YAML parameters serve the pip-only bringup (``ros2 run bayesgrasp_ros cell``).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    ros_cfg = os.path.join(get_package_share_directory("bayesgrasp_ros"), "config")
    sim_cfg = os.path.join(get_package_share_directory("sim_bridge"), "config", "sim_node.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("sim", default_value="true", description="start the pybullet sim bridge"),
        Node(package="sim_bridge", executable="sim_node", parameters=[sim_cfg], output="screen",
             condition=IfCondition(LaunchConfiguration("sim"))),
        Node(package="bayesgrasp_ros", executable="segmentation_node", output="screen"),
        # infer_node plans on segmentation_node's masks (as `ros2 run bayesgrasp_ros cell` starts it)
        Node(package="bayesgrasp_ros", executable="infer_node", output="screen",
             parameters=[os.path.join(ros_cfg, "infer_node.yaml"), {"mask_topic": "/bayesgrasp/mask"}]),
        Node(package="bayesgrasp_ros", executable="planner_node", output="screen"),
    ])
