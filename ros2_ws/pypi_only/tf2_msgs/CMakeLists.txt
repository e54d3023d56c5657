# tf2_msgs/msg/TFMessage for ROS 2 from PyPI, where no tf2_msgs wheel exists: the same name and definition as
# ros2/geometry2's tf2_msgs (so it talks to any tf2 publisher or listener on the wire). scripts/setup.sh builds it
# only without a system ROS; on a regular install the apt tf2_msgs (with its services and action) is used.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
