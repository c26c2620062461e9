"""The ROS 2 adapters of admire_sim_ros: nodes, message conversion, the runner (the core is ROS-free)."""
