# A non-default camera (an example to copy; docs/camera.md): smaller image, 16-bit millimetre depth as a RealSense
# delivers it, a shorter depth range, less noise, and a pose given as 7 numbers instead of the sphere.
# tests/test_camera_file.py runs the cell and the harness with it.
width: 512
height: 384
K: [432.0, 0.0, 256.0, 0.0, 432.0, 192.0, 0.0, 0.0, 1.0]   # 9 numbers, row-major; the default's field of view
depth_encoding: 16UC1
near_m: 0.2
far_m: 1.5
noise:
  enabled: true
  sigma_m: 0.003
  gamma_shape: 2000.0
pose:
  # 0.55 m from the workspace's bottom centre, 0.9 rad from the vertical, azimuth 0.4 rad, looking at it
  pose_W: [0.896821, 0.167773, 0.291885, -0.497525, -0.750516, 0.36254, 0.240332]
