"""Lint as tests: ruff (pycodestyle, pyflakes, pep257) and well-formed package manifests."""

import subprocess
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_clean():
    ruff = Path(sys.executable).with_name("ruff")
    result = subprocess.run([str(ruff), "check", "--no-cache", str(ROOT)], capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.parametrize("folder, name, build_type", [
    (".", "srb_jump_planner", "ament_python"),
    ("msg_defs", "srb_jump_msgs", "ament_cmake"),
])
def test_package_xml_is_valid_format3(folder, name, build_type):
    package = parse_package(ROOT / folder / "package.xml")
    package.validate()
    assert package.package_format == 3
    assert package.name == name
    assert package.get_build_type() == build_type


def test_interface_package_is_an_interface_package():
    package = parse_package(ROOT / "msg_defs" / "package.xml")
    assert "rosidl_interface_packages" in [g.name for g in package.member_of_groups]
    assert "rosidl_default_generators" in [d.name for d in package.buildtool_depends]
