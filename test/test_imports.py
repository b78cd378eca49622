"""The core imports without ROS: every module except the ROS-facing ones, with rclpy blocked."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Subpackages that talk to ROS on purpose; they stay thin around the core.
ROS_PACKAGES = ("srb_jump_planner.ros", "sim_bridge.ros")

BLOCKER = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top in ('rclpy', 'rosidl_runtime_py') or top.endswith(('_msgs', '_srvs')):
            raise ImportError('ROS module blocked: ' + name)
        return None
sys.meta_path.insert(0, Block())
import importlib
importlib.import_module(sys.argv[1])
"""


def core_modules():
    names = []
    for package in ("srb_jump_planner", "sim_bridge"):
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            if not name.startswith(ROS_PACKAGES):
                names.append(name)
    return names


def test_there_are_core_modules():
    assert {"srb_jump_planner", "srb_jump_planner.cli", "sim_bridge"} <= set(core_modules())


@pytest.mark.parametrize("module", core_modules())
def test_imports_without_ros(module):
    result = subprocess.run([sys.executable, "-c", BLOCKER, module], capture_output=True,
                            text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]


def test_blocker_really_blocks():
    result = subprocess.run([sys.executable, "-c", BLOCKER, "rclpy"], capture_output=True,
                            text=True, cwd=ROOT)
    assert result.returncode != 0 and "ROS module blocked: rclpy" in result.stderr
