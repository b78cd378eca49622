"""ament_python package srb_jump_planner: its floors are the Python packages below.

srb_jump_planner (planner core), sim_bridge (MuJoCo simulation), srb_jump_apps (the srb-jump
command line, sweeps, libraries) and srb_jump_ros (the nodes, message conversion, bag tools).
"""

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "srb_jump_planner"
HERE = Path(__file__).resolve().parent


def tree(folder):
    """data_files entries that mirror `folder` under share/<package>/."""
    entries = {}
    for path in sorted(Path(HERE, folder).rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            rel = path.relative_to(HERE)
            entries.setdefault(str(Path("share", PACKAGE, rel.parent)), []).append(str(rel))
    return list(entries.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[f"{top}{sub}" for top in (PACKAGE, "sim_bridge",
                                                               "srb_jump_apps", "srb_jump_ros")
                                    for sub in ("", ".*")]),
    package_data={"sim_bridge": ["models/*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ] + tree("config"),
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="srb_jump_planner maintainers",
    maintainer_email="maintainers@srb-jump-planner.dev",
    description="SRB jump planner (CasADi) with MuJoCo execution and ROS 2 nodes",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        # `srb-jump` sub-commands (srb_jump_apps/cli.py): each package registers its own.
        "srb_jump.commands": [
            "plan = srb_jump_apps.plan_cli",
            "sim = srb_jump_apps.sim_cli",
            "call = srb_jump_ros.ros_cli",
            "trigger = srb_jump_ros.ros_cli",
            "record = srb_jump_ros.bag.cli",
            "analyze = srb_jump_ros.bag.cli",
            "bag = srb_jump_ros.bag.cli",
            "sweep = srb_jump_apps.sweep.cli",
            "library = srb_jump_apps.library",
            "foxglove = srb_jump_ros.foxglove_server",
        ],
        "console_scripts": [
            "srb-jump = srb_jump_apps.cli:main",
            # Through node_main: SIGINT/SIGTERM are a clean stop from the first import on.
            "planner_node = srb_jump_ros.node_main:planner_node",
            "sim_node = srb_jump_ros.node_main:sim_node",
            "keyboard_teleop = srb_jump_ros.node_main:keyboard_teleop",
            "foxglove_server = srb_jump_ros.node_main:foxglove_server",
        ],
    },
)
