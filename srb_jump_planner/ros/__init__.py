"""ROS 2 side of the planner: planner_node, messages, node parameters, service CLI.

Everything else in the package imports without ROS.
"""
