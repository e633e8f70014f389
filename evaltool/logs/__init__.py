"""Episode logs (MCAP, viewable in Foxglove) and importers of ROS1/ROS2 robot logs.

Heavy modules (mcap, rosbags, cv2) are imported only inside the functions that need them.
"""
