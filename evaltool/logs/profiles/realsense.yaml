# Intel RealSense bag as recorded by librealsense / realsense-ros (no odometry).
# pose: static is a stand-in (identity base pose, camera looking along +x at camera_height_m);
# the import records it in the log's metadata.
depth_topic: /device_0/sensor_0/Depth_0/image/data
depth_info_topic: /device_0/sensor_0/Depth_0/info/camera_info
color_topic: /device_0/sensor_1/Color_0/image/data
color_info_topic: /device_0/sensor_1/Color_0/info/camera_info
pose: static
camera_height_m: 1.0
time_source: header
# the librealsense test bag stores colour and depth up to ~0.1 s apart
sync_tolerance_s: 0.15
