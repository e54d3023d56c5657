# Parameters of `ros2 run bayesgrasp_ros segmentation_node` (metres; frames: world, workspace, camera).
segmentation_node:
  ros__parameters:
    weights_dir: ""                  # empty: the shipped weights
    torch_threads: 1
    image_topic: /camera/depth/image_raw
    camera_info_topic: /camera/depth/camera_info
    camera_pose_topic: /camera/depth/pose     # latched PoseStamped of the optical frame in world (if camera_pose_W unset)
    # camera_pose_W: [x, y, z, qx, qy, qz, qw]
    workspace_pose_W: [0.35, -0.15, -0.05, 0.0, 0.0, 0.0, 1.0]
    workspace_frame: workspace
    table_depth_scale: true          # each frame's depth scale read off the table and undone (as infer_node's; false: raw)
    table_height_S_m: 0.05           # the table top's height in the workspace frame (metres)
    world_frame: world
    camera_qos: sensor_data
    mask_topic: /bayesgrasp/mask
    cloud_topic: /bayesgrasp/object_points
    max_image_pixels: 1310720        # depth images / CameraInfo with more pixels (1280x1024) are dropped, logged
