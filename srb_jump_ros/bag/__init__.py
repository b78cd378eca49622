"""Rosbag2 tools: recording the product topics to MCAP and analysing a recorded jump."""
