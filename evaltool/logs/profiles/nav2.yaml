# A Nav2 robot (ROS 2): base pose from the tf chain map -> odom -> base_link.
# No camera topics by default (pose-only log); set depth_topic / depth_info_topic / camera_frame
# (e.g. oakd_rgb_camera_optical_frame) to import frames as well.
pose: tf
world_frame: map
base_frame: base_link
time_source: header
# AMCL publishes map -> odom at ~10 Hz and starts ~1 s after odometry; hold it up to 1 s
pose_tolerance_s: 1.0
pose_interpolation: interpolate
