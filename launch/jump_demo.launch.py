"""Planner + simulator (+ optional bag recorder) for a ROS 2 Jazzy install.

Usage: ros2 launch srb_jump_planner jump_demo.launch.py [headless:=false] [record:=true]
[bag:=jump_bag] [solver:=fatrop] [formulation:=condensed]
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Nodes of the jump demo."""
    args = [
        DeclareLaunchArgument("headless", default_value="true",
                              description="run MuJoCo without the viewer"),
        DeclareLaunchArgument("record", default_value="false",
                              description="record the jump topics to a rosbag2 MCAP bag"),
        DeclareLaunchArgument("bag", default_value="jump_bag", description="bag folder"),
        DeclareLaunchArgument("solver", default_value="", description="ipopt | fatrop"),
        DeclareLaunchArgument("formulation", default_value="",
                              description="seed | condensed"),
    ]
    planner = Node(package="srb_jump_planner", executable="planner_node", name="planner_node",
                   output="screen",
                   parameters=[{"solver": LaunchConfiguration("solver"),
                                "formulation": LaunchConfiguration("formulation")}])
    sim = Node(package="srb_jump_planner", executable="sim_node", name="sim_node",
               output="screen", parameters=[{"headless": LaunchConfiguration("headless")}])
    recorder = ExecuteProcess(
        cmd=["ros2", "bag", "record", "-s", "mcap", "-o", LaunchConfiguration("bag"),
             "/jump_trajectory", "/jump_trigger", "/jump_result", "/sim/status",
             "/sim/contact_forces", "/odom", "/joint_states", "/stand_height"],
        condition=IfCondition(LaunchConfiguration("record")), output="screen")
    return LaunchDescription(args + [planner, sim, recorder])
