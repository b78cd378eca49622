"""The applications: the srb-jump command line, sweeps and jump libraries (no ROS)."""
