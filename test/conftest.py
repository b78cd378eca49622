"""Shared fixtures and the test groups.

Every test file is in one group, a marker: `unit` (the planner core; no MuJoCo simulation, no
ROS process; fast), `sim` (the MuJoCo simulation, sweeps, `srb-jump sim`, and the compiled
NLP, whose tests run the C compiler) or `ros` (ROS nodes, rclpy, DDS). A file's group is its
folder (test/unit, test/sim, test/ros), else its entry in GROUPS, so `pytest -m unit` selects
the same tests wherever the files are.

Every ROS process of a test runs on loopback in a ROS domain that no other test holds at the
same time, in this run (pytest-xdist workers included) or in another run on this machine.
"""

import contextlib
import fcntl
import os
import sys
import tempfile
import warnings
from pathlib import Path

import pytest

try:
    from _pytest.nodeid import NodeId
except ImportError:  # pytest < 9: the node id is `_nodeid`, which pytest-xdist sets
    NodeId = None

TEST_DIR = Path(__file__).resolve().parent
ROOT = TEST_DIR.parent

GROUP_NAMES = ("unit", "sim", "ros")
_FILES = {
    "unit": (
        "test_envelope_tool", "test_imports", "test_input_limits", "test_joint_plan",
        "test_kernel", "test_kinematics", "test_library",
        "test_lint", "test_msg_convert", "test_pacing", "test_planner_cache", "test_planner_cli",
        "test_planner_constraints", "test_planner_dynamics", "test_planner_export",
        "test_planner_formulations", "test_planner_golden", "test_planner_rolling",
        "test_planner_spec", "test_robot_config", "test_service", "test_kinodynamic", "test_urdf",
    ),
    "sim": (
        "test_custom_robot", "test_outputs", "test_plan_gate", "test_quadruped",
        "test_sim_balance", "test_sim_cli", "test_sim_jump", "test_sim_model", "test_sim_speed",
        "test_stock_robots", "test_sweep",
        "test_sweep_orphans",
        "test_compiled_nlp",    # not a simulation, but as slow: it runs the C compiler
    ),
    "ros": (
        "test_bag", "test_bag_crash", "test_cdr_fuzz", "test_e2e", "test_foxglove",
        "test_joint_trajectory_topic",
        "test_node_params", "test_planner_node", "test_readme", "test_readme_client",
        "test_ros2_cli",
        "test_ros_roundtrip", "test_frames",
        "test_service_load", "test_teleop",
    ),
}
GROUPS = {name: group for group, names in _FILES.items() for name in names}

# Started first, longest first (the test groups that run on one worker, about 20..100 s of
# wall time each under make test): under pytest-xdist no long one is left running alone at
# the end. Only the order changes.
LONGEST_FIRST = (
    "test_sweep_orphans", "test_quadruped", "test_sweep", "test_node_params",
    "test_planner_formulations", "test_e2e", "test_kinodynamic", "test_cdr_fuzz", "test_sim_cli",
    "test_plan_gate", "test_ros2_cli", "test_outputs", "test_bag", "test_readme_client",
    "test_planner_cache", "test_service", "test_planner_cli", "test_sim_jump", "test_library",
    "test_planner_node", "test_planner_rolling", "test_sim_balance", "test_input_limits",
    "test_bag_crash", "test_service_load",
)

# The helpers in test/ (and test modules that others import) import from any group's folder.
sys.path[:0] = [str(TEST_DIR), *(str(TEST_DIR / group) for group in GROUP_NAMES)]

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("MUJOCO_GL", "egl")
# The interpreted NLP everywhere (child processes included): a compile takes about a minute
# per NLP; test_compiled_nlp.py tests the compiled one in a cache folder of its own.
os.environ["SRB_JUMP_COMPILED_NLP"] = "off"


def group_of(path):
    """The group of a test file: its folder under test/, else its entry in GROUPS (or None)."""
    path = Path(path)
    if path.parent.name in GROUP_NAMES and path.parent.parent == TEST_DIR:
        return path.parent.name
    return GROUPS.get(path.stem)


def pytest_ignore_collect(collection_path, config):
    """`-m unit` (or sim, ros, timing) alone: files without such tests are not even imported.

    They would be deselected after their import (rclpy, MuJoCo, ...: about 2 s of CPU in each
    pytest-xdist worker); the tests selected are the same.
    """
    group = group_of(collection_path) if collection_path.suffix == ".py" else None
    wanted = (config.getoption("markexpr", "") or "").strip()
    if group and wanted in GROUP_NAMES and group != wanted:
        return True
    # `-m timing` alone (the second pass of make test): only the files that mark a test so.
    if group and wanted == "timing" and "mark.timing" not in collection_path.read_text():
        return True
    return None


@pytest.hookimpl(tryfirst=True)  # before -m deselects and before pytest-xdist reads the marks
def pytest_collection_modifyitems(config, items):
    unknown = set()
    for item in items:
        group = group_of(item.path)
        if group:
            item.add_marker(group)
        else:
            unknown.add(str(item.path.relative_to(ROOT)))
    if unknown:
        warnings.warn(pytest.PytestWarning(
            f"in no test group (unit, sim, ros), so -m does not select them: "
            f"{', '.join(sorted(unknown))}; move them to test/<group>/ or name them in GROUPS "
            f"in test/conftest.py"), stacklevel=2)
    if config.pluginmanager.hasplugin("xdist"):
        for item in items:
            # --dist loadgroup: tests that share module fixtures stay on one worker, which
            # builds them once; tests of one module that share none (say, those of a
            # planner_node and those of a sim_node) may run on two. All the tests of a unit
            # module share a worker: they share the planners and plans their module (or
            # test_planner_support) caches per process, and each worker that ran one of them
            # would build its NLPs again (about 1-2 s each).
            shared = _module_fixtures(item)
            if group_of(item.path) == "unit":
                item.add_marker(pytest.mark.xdist_group(item.path.stem))
            elif shared:
                item.add_marker(pytest.mark.xdist_group(f"{item.path.stem}:{'+'.join(shared)}"))
    rank = {name: n for n, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.stem, len(rank)))  # stable


class _GroupIds:
    """--dist loadgroup under pytest >= 9: the group in the node id the controller sees.

    pytest-xdist's worker appends "@group" to `item._nodeid`, and the controller schedules by
    the node ids the worker reports. pytest >= 9 keeps the node id in `item._id` instead, so
    without this every test was a scope of its own: a module fixture was built once per
    worker that ran one of its tests.
    """

    @pytest.hookimpl(trylast=True)  # after the worker has named the groups
    def pytest_collection_modifyitems(self, items):
        for item in items:
            suffixed = getattr(item, "_nodeid", None)
            if isinstance(suffixed, str) and suffixed != item.nodeid:
                item._id = NodeId.parse(suffixed)


def _module_fixtures(item):
    """The names of the class-, module- or package-scoped fixtures `item` uses (sorted)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return []
    return sorted(name for name in info.names_closure if (defs := info.name2fixturedefs.get(
        name)) and defs[-1].scope in ("class", "module", "package"))


class DomainPool:
    """ROS domains, each held through a lock file (flock) while a test uses it.

    Two holders never share a domain: not two tests of one run (pytest-xdist workers included)
    nor two runs on this machine. The kernel drops a lock when its process ends, so a killed
    run leaves no domain taken.
    """

    # Linux keeps domains <= 101 clear of the ephemeral port range; `make demo` and `make bench`
    # use 42..44.
    DOMAINS = tuple(d for d in range(1, 101) if d not in (42, 43, 44))
    LOCKS = Path(tempfile.gettempdir()) / f"srb_jump_ros_domains-{os.getuid()}"

    def __init__(self):
        # Processes start at different places and go round: a domain rests before its reuse.
        self._next = os.getpid() * 7

    @contextlib.contextmanager
    def claim(self):
        """Hold a free domain for the `with` block; yield its id."""
        self.LOCKS.mkdir(exist_ok=True)
        for _ in self.DOMAINS:
            domain = self.DOMAINS[self._next % len(self.DOMAINS)]
            self._next += 1
            fd = os.open(self.LOCKS / str(domain), os.O_RDWR | os.O_CREAT, 0o600)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            try:
                yield domain
            finally:
                os.close(fd)
            return
        raise RuntimeError(f"every ROS domain of the tests is held (locks in {self.LOCKS})")


_pool = DomainPool()
_process_domain = contextlib.ExitStack()


def pytest_configure(config):
    if hasattr(config, "workerinput") and NodeId is not None:
        config.pluginmanager.register(_GroupIds(), "srb_jump_group_ids")
    if hasattr(config, "workerinput") or config.getoption("dist", "no") == "no":
        # A ROS process that a test starts without a domain of its own lands in this
        # process's domain, not in domain 0 with every other run.
        os.environ["ROS_DOMAIN_ID"] = str(_process_domain.enter_context(_pool.claim()))


def pytest_unconfigure(config):
    _process_domain.close()


@pytest.fixture
def ros_domain():
    """A ROS_DOMAIN_ID that no other test holds while this one runs."""
    with _pool.claim() as domain:
        yield domain


@pytest.fixture(scope="module")
def ros_domain_module():
    """A ROS_DOMAIN_ID for a module-scoped fixture, held until the module's tests are done."""
    with _pool.claim() as domain:
        yield domain


def _child_env(domain):
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain),
               PYTHONUNBUFFERED="1")
    return env


@pytest.fixture
def ros_env(ros_domain):
    """Environment for a child ROS process: loopback discovery, this test's domain."""
    return _child_env(ros_domain)


@pytest.fixture(scope="module")
def ros_env_module(ros_domain_module):
    """Environment for a child ROS process that a module's tests share (its module domain)."""
    return _child_env(ros_domain_module)
