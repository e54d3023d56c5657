# control_msgs' FollowJointTrajectory and GripperCommand actions (and the messages they use) for ROS 2 from PyPI,
# where no control_msgs wheel exists: the same package name and definitions (copied verbatim from
# ros-controls/control_msgs, branch jazzy, 5.8.0), so planner_node talks to a real joint_trajectory_controller and
# gripper_action_controller on the wire. scripts/setup.sh builds it only without a system ROS; on a regular install
# the apt control_msgs (with all its other messages) is used.
cmake_minimum_required(VERSION 3.10)
project(control_msgs)

find_package(ament_cmake REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "action/FollowJointTrajectory.action"
  "action/GripperCommand.action"
  "msg/GripperCommand.msg"
  "msg/JointComponentTolerance.msg"
  "msg/JointTolerance.msg"
  DEPENDENCIES action_msgs builtin_interfaces std_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
