"""The cell on a regular Jazzy install: sim_bridge's sim_node and the three bayesgrasp nodes with their YAML files.

    ros2 launch bayesgrasp_ros cell.launch.py            # then: ros2 run bayesgrasp_ros cell --no-bringup
    ros2 launch bayesgrasp_ros cell.launch.py sim:=false # a real cell: camera driver and arm controller instead
    ros2 launch bayesgrasp_ros cell.launch.py camera_file:=/path/camera.yaml   # the simulated camera from a file

The same YAML parameters serve the pip-only bringup (``ros2 run bayesgrasp_ros cell``). With ``sim:=false`` nothing
of sim_bridge is looked up (its share directory is resolved only when the simulator is started), so a real cell
without the simulator installed launches this file.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

TRUE_VALUES, FALSE_VALUES = ("true", "1", "yes"), ("false", "0", "no")


def _flag(value: str, name: str) -> bool:
    """A launch argument as a bool (as launch's IfCondition reads it); anything else is an error naming it."""
    if value.strip().lower() in TRUE_VALUES:
        return True
    if value.strip().lower() in FALSE_VALUES:
        return False
    raise ValueError(f"launch argument {name}:={value!r} must be one of {TRUE_VALUES + FALSE_VALUES}")


def sim_nodes(context, *args, **kwargs) -> list:  # noqa: ANN001, ANN002, ANN003  (launch's OpaqueFunction signature)
    """sim_node with sim_bridge's YAML (and the camera file, if given) when ``sim`` is true, else nothing: sim_bridge's
    share directory is looked up only here, and only then."""
    configs = context.launch_configurations
    if not _flag(configs.get("sim", "true"), "sim"):
        return []
    parameters: list = [os.path.join(get_package_share_directory("sim_bridge"), "config", "sim_node.yaml")]
    camera_file = configs.get("camera_file", "")
    if camera_file:
        parameters.append({"camera_file": camera_file})
    return [Node(package="sim_bridge", executable="sim_node", parameters=parameters, output="screen")]


def generate_launch_description() -> LaunchDescription:
    ros_cfg = os.path.join(get_package_share_directory("bayesgrasp_ros"), "config")
    return LaunchDescription([
        DeclareLaunchArgument("sim", default_value="true", description="start the pybullet sim bridge"),
        DeclareLaunchArgument("camera_file", default_value="",
                              description="camera YAML for the simulated camera (docs/camera.md); empty: defaults"),
        OpaqueFunction(function=sim_nodes),
        Node(package="bayesgrasp_ros", executable="segmentation_node", output="screen"),
        # infer_node plans on segmentation_node's masks (as `ros2 run bayesgrasp_ros cell` starts it)
        Node(package="bayesgrasp_ros", executable="infer_node", output="screen",
             parameters=[os.path.join(ros_cfg, "infer_node.yaml"), {"mask_topic": "/bayesgrasp/mask"}]),
        Node(package="bayesgrasp_ros", executable="planner_node", output="screen"),
    ])
