"""isl_ros: learning inverse statics models (gravity compensation) online.

Algorithms live in plain numpy/scipy modules of this package (no rclpy import);
the ROS 2 nodes in :mod:`isl_ros.nodes` are thin event-driven shells around them.
"""
__version__ = '0.1.0'
