<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sim_bridge</name>
  <version>0.1.0</version>
  <description>The pybullet stand-in for the camera and arm of a bayesgrasp cell (simulation core and ROS bridge).</description>
  <maintainer email="bayesgrasp@example.com">bayesgrasp developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>bayesgrasp_interfaces</exec_depend>
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>bayesgrasp_ros</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
