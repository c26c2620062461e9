"""The ROS 2 adapters of pftc_ros: nodes, message conversion, the runner (the core is ROS-free)."""
