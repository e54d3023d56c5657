<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.9</version>
  <description>TFMessage only (the /tf and /tf_static message), for ROS 2 Jazzy from PyPI where tf2_msgs has no wheel; wire-compatible with ros2/geometry2's tf2_msgs. Not built on a regular install.</description>
  <maintainer email="bayesgrasp@example.com">bayesgrasp developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
