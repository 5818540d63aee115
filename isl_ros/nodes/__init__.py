"""ROS 2 nodes: thin event-driven shells around the isl_ros library."""
