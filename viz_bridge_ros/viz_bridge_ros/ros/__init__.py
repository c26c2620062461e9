"""The ROS 2 adapters of viz_bridge_ros: nodes, message conversion, the runner (the core is ROS-free)."""
