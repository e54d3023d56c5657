# The default camera of every bayesgrasp command (bayesgrasp_core.camera_config, docs/camera.md): the simulated
# depth camera of the VGN/GIGA protocol, written out. A command given no camera file uses exactly these values.
# Units: pixels, metres, radians. Every key is optional (an absent key keeps this default).
width: 640
height: 480
K:                        # pinhole intrinsics (pixels), zero skew; or fov_x_deg: <degrees> (square pixels, centred)
  - [540.0, 0.0, 320.0]
  - [0.0, 540.0, 240.0]
  - [0.0, 0.0, 1.0]
depth_encoding: 32FC1     # 32FC1: float metres; 16UC1: uint16 millimetres (REP 118)
near_m: 0.1               # nearest valid depth
far_m: 2.0                # beyond: no reading (0)
noise:                    # the "dex" model: depth x Gamma(k, 1/k) per frame + a correlated Gaussian field
  enabled: true
  sigma_m: 0.005          # the field's standard deviation
  gamma_shape: 1000.0     # k (relative std of the frame-wide factor: 1 / sqrt(k))
pose:                     # one of: on_sphere (around the workspace's bottom centre, looking at it) or pose_W
  on_sphere:
    radius_m: 0.6
    polar_rad: 1.0471975511965976   # pi/3 from the vertical
    azimuth_rad: 0.0
  # pose_W: [x, y, z, qx, qy, qz, qw]   # the optical frame in world (e.g. your calibration), unit quaternion
