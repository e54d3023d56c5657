# Parameters of `ros2 run bayesgrasp_ros infer_node` (metres, radians, seconds; frames: world, workspace, camera).
infer_node:
  ros__parameters:
    weights_dir: ""                  # empty: the shipped weights (bayesgrasp_core/weights/default)
    autostart: true                  # configure + activate at start; false: drive the lifecycle services
    continuous: false                # also plan on every new frame
    timeout_s: 5.0                   # default wait for a fresh frame + inference when a request gives 0
    num_samples: 320                 # default posterior samples per request (0: the MAP only, no gHMC)
    max_candidates: 10
    max_markers: 64                  # sample arrows in /bayesgrasp/markers (the best ones)
    max_pending_requests: 12         # requests waiting at once (<= 12: 16 executor threads); more are answered busy
    max_num_samples: 4096            # a request asking more is answered at once: success false, the limit named
    max_candidates_limit: 100        # a request's max_candidates beyond this: refused the same way
    max_timeout_s: 60.0              # a request's timeout beyond this (or negative): refused the same way
    max_image_pixels: 1310720        # depth images / CameraInfo / masks with more pixels (1280x1024) are dropped, logged
    dedup_position_m: 0.0001         # two candidates closer than this (per axis) and ...
    dedup_yaw_rad: 0.001             # ... this in yaw are one (listed once)
    approach_weight: 0.0             # ranking: log posterior - this x occupancy of the hand's swept volume; 0: the paper's (MAP first)
    choose_by: success_odds_sampled  # the best grasp: success_odds_sampled (of highest odds, both heads of the ratio, among the MAP ascent's end points and the plan's samples; alone), success_odds (the same among the end points only) or posterior (the MAP, the paper's)
    miss_weight: 0.0                 # ranking: also - this x (1 - occupancy between the open fingers); 0: off
    approach_gate: 0.0               # ranking: candidates whose swept volume's occupancy exceeds this go last; 0: off
    hidden_side_m: 0.0               # ranking: candidates whose approach hits the object cloud continued this far behind itself go last; 0: off
    seed: 0
    torch_threads: 1                 # torch intra-op threads: 1 per node (2 cores shared with segmentation_node)
    image_topic: /camera/depth/image_raw
    camera_info_topic: /camera/depth/camera_info
    camera_pose_topic: /camera/depth/pose     # latched PoseStamped of the optical frame in world (if camera_pose_W unset)
    mask_topic: ""                   # "": segment here; /bayesgrasp/mask: use segmentation_node's (the cell, the launch file)
    cloud_topic: ""                  # /bayesgrasp/object_points: plan on segmentation_node's object cloud (fastest; docs/latency.md)
    cloud_camera_frame: camera_depth_optical_frame  # on cloud_topic: its pose (TF or camera_pose_W) says where the cloud was seen from (the shipped weights read it)
    debug_dir: ""                    # a directory: one PNG per plan there (docs/visualisation.md); "": off
    max_frame_age_s: 0.0             # 0: a frame received after the request; > 0: the newest frame if at most this old
    plan_cache_size: 8               # plans kept: requests on the same frame and settings share one
    max_cloud_points: 65536          # object clouds with more points are dropped (logged)
    # camera_pose_W: [x, y, z, qx, qy, qz, qw]   # the camera calibration; set it on a real cell
    table_depth_scale: true          # each depth frame's scale error read off the table pixels and undone before the cloud (false: the raw depth, the paper's) (docs/benchmarks.md, "The depth scale undone, on the report's scenes")
    table_height_S_m: 0.05           # the table top's height in the workspace frame: where table_depth_scale looks for it
    # extra_cameras: ["/camera2/depth"]   # further depth cameras (N/image_raw, N/camera_info; pose from TF or N/pose): each plan pools their clouds; unset: none (depth input segmented here only)
    extra_camera_wait_s: 0.5         # a request waits this long for the extra cameras' frames once the first camera's is in; a camera without one is left out, named in the answer
    workspace_pose_W: [0.35, -0.15, -0.05, 0.0, 0.0, 0.0, 1.0]   # T_WS, as sim_bridge's WorkspaceConfig
    workspace_frame: workspace
    grasp_topic: /bayesgrasp/grasp
    candidates_topic: /bayesgrasp/grasp_candidates
    samples_topic: /bayesgrasp/posterior_samples
    markers_topic: /bayesgrasp/markers
    service: /bayesgrasp/request_grasp
