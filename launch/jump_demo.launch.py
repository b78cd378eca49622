"""Planner + simulator (+ optional bag recorder): the jump loop in one command.

Usage: ros2 launch srb_jump_planner jump_demo.launch.py [headless:=false] [record:=true]
[bag:=jump_bag] [solver:=fatrop] [formulation:=condensed]

Works in a ROS 2 Jazzy install (colcon) and in the project's venv (`.venv/bin/ros2 launch ...`
after `tools/setup_env.sh` and `/work/shared/ros2cli/install.sh .venv`). `record:=true` records
the jump topics with `ros2 bag record -s mcap` where rosbag2 is installed and with the package's
own `srb-jump record` (rosbag2 MCAP too, readable by `ros2 bag` and `srb-jump analyze`)
otherwise. Ctrl-C stops every process with exit status 0; the bag is closed cleanly.
"""

import shutil
from importlib.metadata import entry_points

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, LogInfo, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage

TOPICS = ["/jump_trajectory", "/jump_trigger", "/jump_result", "/sim/status",
          "/sim/contact_forces", "/odom", "/joint_states", "/stand_height"]


def has_ros2_bag():
    """True when the `ros2` command line has its `bag` verb (rosbag2 is installed)."""
    return any(ep.name == "bag" for ep in entry_points(group="ros2cli.command"))


def recorder(context):
    """`ros2 bag record` if there is one, else `srb-jump record`, writing to `bag:=`."""
    bag = LaunchConfiguration("bag").perform(context)
    if has_ros2_bag():
        cmd = [shutil.which("ros2") or "ros2", "bag", "record", "-s", "mcap", "-o", bag, *TOPICS]
        how = "ros2 bag record"
    else:
        cmd = [ExecutableInPackage("srb-jump", "srb_jump_planner"), "record", "-o", bag, *TOPICS]
        how = "srb-jump record (no rosbag2 here)"
    return [LogInfo(msg=f"recording {len(TOPICS)} topics to {bag} with {how}"),
            ExecuteProcess(cmd=cmd, name="recorder", output="screen")]


def generate_launch_description():
    """Nodes of the jump demo."""
    args = [
        DeclareLaunchArgument("robot", default_value="wheel_biped",
                              description="robot name (config/robots/NAME/) or robot folder"),
        DeclareLaunchArgument("headless", default_value="true",
                              description="run MuJoCo without the viewer"),
        DeclareLaunchArgument("record", default_value="false",
                              description="record the jump topics to a rosbag2 MCAP bag"),
        DeclareLaunchArgument("bag", default_value="jump_bag",
                              description="bag folder to create (must not exist)"),
        DeclareLaunchArgument("solver", default_value="",
                              description="ipopt | fatrop (empty: config/planner.yaml's)"),
        DeclareLaunchArgument("formulation", default_value="",
                              description="seed | condensed (empty: config/planner.yaml's)"),
    ]
    planner = Node(package="srb_jump_planner", executable="planner_node", name="planner_node",
                   output="screen",
                   parameters=[{"robot": LaunchConfiguration("robot"),
                                "solver": LaunchConfiguration("solver"),
                                "formulation": LaunchConfiguration("formulation")}])
    sim = Node(package="srb_jump_planner", executable="sim_node", name="sim_node",
               output="screen", parameters=[{"robot": LaunchConfiguration("robot"),
                                             "headless": LaunchConfiguration("headless")}])
    record = OpaqueFunction(function=recorder, condition=IfCondition(LaunchConfiguration("record")))
    return LaunchDescription(args + [planner, sim, record])
