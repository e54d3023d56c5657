"""The ROS-free simulation core of the cell (pybullet): scenes, camera, Franka hand and arm, data, harness.

Importable without rclpy. ``geometry`` (frames, camera model, grasp pose), ``objects`` (object sets, exact
occupancy), ``world`` (scenes and rendering), ``gripper`` (the free hand and a grasp trial), ``arm`` (the Panda
following joint trajectories), ``datagen`` (the data-set generator), ``harness`` and ``policies`` (clutter removal).
"""
