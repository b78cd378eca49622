"""The ROS 2 layer: planner_node, sim_node, message conversion, bag tools, teleop.

Thin translations between messages and the core types; everything below imports without ROS.
"""
