"""Single-rigid-body jump planner for legged robots (core, free of ROS imports)."""

__version__ = "0.1.0"
