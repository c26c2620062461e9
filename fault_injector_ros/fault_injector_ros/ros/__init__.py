"""The ROS 2 adapters of fault_injector_ros: nodes, message conversion, the runner (the core is ROS-free)."""
