# Parameters of `ros2 run sim_bridge sim_node` (also used by the bringup and the launch files).
# Units: metres, radians, hertz. Frames: world (robot base at its origin), workspace, camera optical frame.
sim_node:
  ros__parameters:
    depth_encoding: "32FC1"          # or "16UC1" (millimetres, what a RealSense gives)
    camera_rate_hz: 5.0              # 640x480 rendering takes ~140 ms on this CPU
    joint_state_rate_hz: 50.0
    image_topic: /camera/depth/image_raw
    camera_info_topic: /camera/depth/camera_info
    camera_pose_topic: /camera/depth/pose   # latched PoseStamped of the camera in world
    joint_states_topic: /joint_states
    arm_trajectory_topic: /panda_arm_controller/joint_trajectory
    gripper_trajectory_topic: /panda_hand_controller/joint_trajectory
    new_scene_service: /sim/new_scene
    scene_status_service: /sim/scene_status
    camera_frame: camera_depth_optical_frame
    world_frame: world
    workspace_frame: workspace
    width: 640
    height: 480
    fx: 540.0
    fy: 540.0
    cx: 320.0
    cy: 240.0
    # The camera pose: on the sphere around the workspace's bottom centre (VGN's single side view) unless
    # camera_pose_W = [x, y, z, qx, qy, qz, qw] (optical frame in world) is given. Consumers read the same values
    # where /tf_static is not available (ROS 2 from PyPI has no tf2_msgs).
    camera_radius_m: 0.6
    camera_polar_rad: 1.0471975511965976   # pi/3 from the vertical
    camera_azimuth_rad: 0.0
    noise: true                      # the dex depth noise model
    camera_file: ""                  # a camera YAML (config/camera/*.yaml, docs/camera.md): replaces the camera
                                     # parameters above (size, K, encoding, near/far, noise level, pose)
    seed: 0                          # first scene's seed; each new scene without a seed takes the next
    object_set: test                 # train | test | a .urdf | a file listing URDF paths
    num_objects: 5
    scene_type: packed               # packed | pile
    max_trajectory_duration_s: 300.0 # longer arm / gripper trajectories are refused (logged with this limit)
    max_trajectory_points: 10000     # trajectories with more points are refused
    trajectory_chunk_s: 0.2          # simulated seconds per executor tick: other callbacks run between slices
    # ros2_control's actions (sim_bridge.controllers), served beside the topics above
    arm_action: /panda_arm_controller/follow_joint_trajectory   # control_msgs/action/FollowJointTrajectory
    gripper_action: /panda_hand_controller/gripper_cmd          # control_msgs/action/GripperCommand (half the opening)
    goal_tolerance_rad: 0.02         # per joint at the end, unless the goal sets goal_tolerance (GOAL_TOLERANCE_VIOLATED)
    path_tolerance_rad: 0.0          # per joint while moving; 0 = not checked (JTC's default) (PATH_TOLERANCE_VIOLATED)
    feedback_period_s: 0.05          # wall time between FollowJointTrajectory feedback messages
    gripper_allow_stalling: true     # closing on an object succeeds with stalled = true
    camera_mount: fixed              # fixed | hand (eye-in-hand: the camera on camera_hand_link, moving on /tf)
    camera_hand_link: panda_hand
    camera_pose_hand: [0.06, 0.0, 0.0, 0.0, 0.09983341664682815, 0.0, 0.9950041652780258]  # optical frame in the hand
    # extra_camera_azimuths_rad: [3.141592653589793]   # further fixed cameras (the camera turned about the workspace's vertical axis), under /camera2/depth, ...; unset: none
    abort_on_contact: true           # the protocol's contact stop: an arm motion with no grasp pending stops at a new contact
