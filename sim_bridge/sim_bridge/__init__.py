"""sim_bridge: the pybullet stand-in for the camera and the arm of a bayesgrasp cell.

``sim_bridge.sim`` is the ROS-free simulation core (scenes, camera, Franka hand and arm, data generator,
clutter-removal harness); ``sim_bridge.sim_node`` is the ROS 2 bridge (``ros2 run sim_bridge sim_node``) and
``sim_bridge.conversions`` the only module that knows both messages and arrays. Importing the package imports no ROS.
"""
