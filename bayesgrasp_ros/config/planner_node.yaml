# Parameters of `ros2 run bayesgrasp_ros planner_node` (metres, radians, seconds).
planner_node:
  ros__parameters:
    workspace_pose_W: [0.35, -0.15, -0.05, 0.0, 0.0, 0.0, 1.0]   # T_WS, as sim_bridge's WorkspaceConfig
    motion_timeout_s: 30.0           # the longest wait for one arm motion beyond its duration (then it is canceled)
    reach_tolerance_rad: 0.01
    gripper_open_m: 0.08
    gripper_time_s: 0.5
    dynamics_scale: 0.3              # Ruckig limits = this x the Panda's
    max_execute_candidates: 64       # an ExecuteGrasp request with more candidates is refused with this limit
    max_cloud_points: 65536          # obstacle clouds with more points are dropped (logged)
    joint_states_topic: /joint_states
    cloud_topic: /bayesgrasp/object_points
    controller_interface: action     # action: FollowJointTrajectory + GripperCommand (ros2_control); topic: the topics below
    arm_controller: /panda_arm_controller          # FollowJointTrajectory on <arm_controller>/follow_joint_trajectory
    gripper_action: /panda_hand_controller/gripper_cmd   # control_msgs/action/GripperCommand
    gripper_position_scale: 0.5      # GripperCommand position = this x the opening (0.5: one Panda finger's position)
    gripper_max_effort_n: 20.0       # GripperCommand max_effort
    server_timeout_s: 10.0           # wait for an action server / a goal's acceptance
    arm_trajectory_topic: /panda_arm_controller/joint_trajectory   # controller_interface: topic only
    gripper_trajectory_topic: /panda_hand_controller/joint_trajectory
    service: /bayesgrasp/execute_grasp   # bayesgrasp_interfaces/srv/ExecuteGrasp (no feedback, no cancel)
    action: /bayesgrasp/execute_grasp    # bayesgrasp_interfaces/action/ExecuteGrasp (feedback, cancel; the cell uses it)
