"""Shared fixtures: every ROS process of a test runs on loopback in a domain of its own."""

import itertools
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("MUJOCO_GL", "egl")

_domains = itertools.count()


@pytest.fixture
def ros_domain():
    """A ROS_DOMAIN_ID (1..100) not shared with the other tests of this run or with other runs."""
    # Linux keeps domains <= 101 clear of the ephemeral port range.
    return 1 + (os.getpid() * 7 + next(_domains) * 13) % 100


@pytest.fixture
def ros_env(ros_domain):
    """Environment for a child ROS process: loopback discovery, this test's domain."""
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(ros_domain),
               PYTHONUNBUFFERED="1")
    return env
