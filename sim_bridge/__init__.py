"""MuJoCo simulation of the jump: robot model, controllers, headless runner (no ROS imports)."""
