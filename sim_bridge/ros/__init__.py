"""ROS 2 side of the simulator: sim_node and its message helpers."""
