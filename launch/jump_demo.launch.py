"""Planner + simulator (+ optional bag recorder): the jump loop in one command.

Usage: ros2 launch srb_jump_planner jump_demo.launch.py [robot:=quadruped] [headless:=false]
[record:=true] [bag:=out/my_bag] [foxglove:=true] [solver:=fatrop] [formulation:=condensed]

Works in a ROS 2 Jazzy install (colcon) and in the project's venv (`.venv/bin/ros2 launch ...`
after `tools/setup_env.sh` and `/work/shared/ros2cli/install.sh .venv`). `record:=true` records
the jump topics with `ros2 bag record -s mcap` where rosbag2 is installed and with the package's
own `srb-jump record` (rosbag2 MCAP too, readable by `ros2 bag` and `srb-jump analyze`)
otherwise, into `out/jump_bag_<time>` unless `bag:=` names a folder; a recorder that cannot
start (say, the bag exists) stops the launch with its reason rather than leaving the nodes
running unrecorded. `foxglove:=true` adds foxglove_server (ws://localhost:8765). Ctrl-C stops
every process with exit status 0; the bag is closed cleanly.
"""

import shutil
import signal
import time
from importlib.metadata import entry_points

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, LogInfo, OpaqueFunction, Shutdown
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage

TOPICS = ["/jump_trajectory", "/jump_joint_trajectory", "/jump_markers", "/jump_trigger",
          "/jump_result", "/sim/status", "/sim/contact_forces", "/sim/reference",
          "/sim/planned_forces", "/odom", "/joint_states", "/stand_height", "/tf", "/tf_static",
          "/robot_description", "/clock"]


# A shell without job control (a script) starts `ros2 launch ... &` with SIGINT ignored, and
# launch then never hears `kill -INT` (its handling needs a handler to wake it): restore
# Python's own, so a launch in the background stops on SIGINT as in a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def has_ros2_bag():
    """True when the `ros2` command line has its `bag` verb (rosbag2 is installed)."""
    return any(ep.name == "bag" for ep in entry_points(group="ros2cli.command"))


def recorder(context):
    """`ros2 bag record` if there is one, else `srb-jump record`, writing to `bag:=`."""
    bag = LaunchConfiguration("bag").perform(context) or time.strftime("out/jump_bag_%Y%m%d_%H%M%S")
    if has_ros2_bag():
        cmd = [shutil.which("ros2") or "ros2", "bag", "record", "-s", "mcap", "-o", bag, *TOPICS]
        how = "ros2 bag record"
    else:
        cmd = [ExecutableInPackage("srb-jump", "srb_jump_planner"), "record", "-o", bag, *TOPICS]
        how = "srb-jump record (no rosbag2 here)"
    return [LogInfo(msg=f"recording {len(TOPICS)} topics to {bag} with {how}"),
            ExecuteProcess(cmd=cmd, name="recorder", output="screen",
                           on_exit=Shutdown(reason="the recorder ended"))]


def generate_launch_description():
    """Nodes of the jump demo."""
    args = [
        DeclareLaunchArgument("robot", default_value="wheel_biped",
                              description="robot name (config/robots/NAME/) or robot folder"),
        DeclareLaunchArgument("headless", default_value="true",
                              description="run MuJoCo without the viewer"),
        DeclareLaunchArgument("record", default_value="false",
                              description="record the jump topics to a rosbag2 MCAP bag"),
        DeclareLaunchArgument("bag", default_value="",
                              description="bag folder to create, must not exist (default: "
                                          "out/jump_bag_<time>)"),
        DeclareLaunchArgument("foxglove", default_value="false",
                              description="serve the topics to Foxglove (ws://localhost:8765)"),
        DeclareLaunchArgument("solver", default_value="",
                              description="ipopt | fatrop (empty: config/planner.yaml's)"),
        DeclareLaunchArgument("formulation", default_value="",
                              description="seed | condensed (empty: config/planner.yaml's)"),
    ]
    # The simulator publishes /clock: the planner stamps its plans in simulated time.
    planner = Node(package="srb_jump_planner", executable="planner_node", name="planner_node",
                   output="screen",
                   parameters=[{"use_sim_time": True, "robot": LaunchConfiguration("robot"),
                                "solver": LaunchConfiguration("solver"),
                                "formulation": LaunchConfiguration("formulation")}])
    sim = Node(package="srb_jump_planner", executable="sim_node", name="sim_node",
               output="screen", parameters=[{"robot": LaunchConfiguration("robot"),
                                             "headless": LaunchConfiguration("headless")}])
    record = OpaqueFunction(function=recorder, condition=IfCondition(LaunchConfiguration("record")))
    foxglove = Node(package="srb_jump_planner", executable="foxglove_server",
                    name="foxglove_server", output="screen",
                    parameters=[{"use_sim_time": True}],
                    condition=IfCondition(LaunchConfiguration("foxglove")))
    return LaunchDescription(args + [planner, sim, record, foxglove])
