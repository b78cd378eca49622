"""Node parameters, /jump_result QoS and simulated time, against the nodes in their own processes.

Parameters are read and set through the nodes' parameter services (rclpy's
AsyncParameterClient, as `ros2 param` does), and with the upstream `ros2 param` when it is
installed in the venv.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import call_service, ros_node, ros_process, spin_until
from rosgraph_msgs.msg import Clock
from srb_jump_msgs.msg import JumpResult, JumpTrajectory, SimStatus
from srb_jump_msgs.srv import PlanJump
from std_msgs.msg import Empty, Float64
from std_srvs.srv import Trigger

ROOT = Path(__file__).resolve().parents[1]
PLANNER = ["-m", "srb_jump_ros.planner_node"]
SIM = ["-m", "srb_jump_ros.sim_node"]
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
VOLATILE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class Remote:
    """A node in another process, its log, and a parameter client to it."""

    def __init__(self, name, proc, log, node, executor):
        self.name, self.proc, self.log = name, proc, log
        self.node, self.executor = node, executor
        self.params = AsyncParameterClient(node, name)

    def wait(self, future, timeout=30):
        if not spin_until(self.executor, future.done, timeout, self.proc):
            raise AssertionError(f"no answer from {self.name} in {timeout} s\n{self.text()}")
        return future.result()

    def ready(self, timeout=60):
        ok = spin_until(self.executor, self.params.services_are_ready, timeout, self.proc)
        assert ok, f"{self.name}: parameter services not up\n{self.text()}"

    def get(self, *names):
        values = self.wait(self.params.get_parameters(list(names))).values
        return [parameter_value_to_python(v) for v in values]

    def set(self, name, value):
        """SetParametersResult of setting one parameter."""
        return self.wait(self.params.set_parameters([Parameter(name, value=value)])).results[0]

    def describe(self, name):
        return self.wait(self.params.describe_parameters([name])).descriptors[0]

    def text(self):
        return self.log.read_text() if self.log.exists() else ""


# One planner_node and one sim_node serve the module's tests; each test gets a client node of
# its own and starts from the nodes' start-up values (set back if a test before changed them).
PLANNER_DEFAULTS = (("formulation", "condensed"), ("solver", "fatrop"), ("time_limit_s", 2.0))
SIM_DEFAULTS = (("real_time_factor", 1.0), ("publish_rate", 100.0), ("status_rate", 10.0),
                ("rearm", True))


@pytest.fixture(scope="module")
def planner_node(ros_env_module, tmp_path_factory):
    log = tmp_path_factory.mktemp("planner_node") / "planner_node.log"
    with ros_process(PLANNER, ros_env_module, log) as proc:
        yield proc, log


@pytest.fixture(scope="module")
def sim_node(ros_env_module, tmp_path_factory):
    log = tmp_path_factory.mktemp("sim_node") / "sim_node.log"
    with ros_process(SIM, ros_env_module, log) as proc:
        yield proc, log


def restore(remote, defaults):
    """Set back every parameter of `defaults` that differs (in order: fatrop needs condensed)."""
    for name, value in defaults:
        if remote.get(name) != [value]:
            result = remote.set(name, value)
            assert result.successful, (name, value, result.reason)
    assert remote.get(*(name for name, _ in defaults)) == [value for _, value in defaults]


@pytest.fixture
def planner(planner_node, ros_domain_module):
    proc, log = planner_node
    with ros_node("params_test_planner_client", ros_domain_module) as (node, executor):
        remote = Remote("planner_node", proc, log, node, executor)
        remote.ready()
        restore(remote, PLANNER_DEFAULTS)
        remote.client = node.create_client(PlanJump, "/plan_jump")
        yield remote


@pytest.fixture
def sim(sim_node, ros_domain_module):
    from srb_jump_planner.robot import load_robot

    proc, log = sim_node
    with ros_node("params_test_sim_client", ros_domain_module) as (node, executor):
        remote = Remote("sim_node", proc, log, node, executor)
        remote.ready()
        remote.status = []
        node.create_subscription(SimStatus, "/sim/status", remote.status.append, 50)
        stand = load_robot("wheel_biped").stand_height.default
        restore(remote, SIM_DEFAULTS + (("stand_height", stand),))
        reset = node.create_client(Trigger, "/sim/reset")
        assert call_service(executor, reset, Trigger.Request(), 20, proc).success
        node.destroy_client(reset)
        assert spin_until(executor, lambda: remote.status and remote.status[-1].mode ==
                          "STANDING" and remote.status[-1].stand_height == pytest.approx(stand)
                          and not remote.status[-1].armed_plan_id, 30, proc), remote.text()
        yield remote


def plan(remote, timeout=60, **fields):
    return call_service(remote.executor, remote.client, PlanJump.Request(**fields), timeout,
                        remote.proc)


def spin_for(remote, seconds):
    end = time.monotonic() + seconds
    spin_until(remote.executor, lambda: time.monotonic() > end, seconds + 1)


# ------------------------------------------------------------------------- planner_node
def test_planner_reports_the_values_it_uses_with_descriptions_and_limits(planner):
    # The defaults are "from the config": the node answers with what it resolved them to.
    solver, formulation, limit, robot, config = planner.get(
        "solver", "formulation", "time_limit_s", "robot", "config")
    assert (solver, formulation, limit, robot) == ("fatrop", "condensed", 2.0, "wheel_biped")
    assert Path(config).resolve() == ROOT / "config" / "planner.yaml"
    answer = plan(planner, height=0.10, dry_run=True)
    assert answer.success and answer.trajectory.solver == solver
    assert answer.trajectory.formulation == formulation

    for name in ("config", "robot"):
        assert planner.describe(name).read_only, name
    for name in ("solver", "formulation", "time_limit_s"):
        desc = planner.describe(name)
        assert desc.description and not desc.read_only, name
    assert "ipopt" in planner.describe("solver").description
    rng = planner.describe("time_limit_s").floating_point_range[0]
    assert (rng.from_value, rng.to_value) == (0.0, 3600.0)
    assert planner.describe("time_limit_s").type == ParameterType.PARAMETER_DOUBLE


def test_planner_refuses_bad_values_with_the_reason(planner):
    cases = [
        ("solver", "bogus", ["solver", "bogus", "ipopt", "fatrop"]),
        ("solver", "", ["solver", "ipopt", "fatrop"]),
        ("formulation", "direct", ["formulation", "seed", "condensed"]),
        # fatrop needs the condensed formulation: the combination is refused.
        ("formulation", "seed", ["fatrop", "condensed"]),
        ("time_limit_s", 0.0, ["time_limit_s", "(0, 3600]"]),
        ("time_limit_s", -1.0, ["time_limit_s", "out of range"]),
        ("time_limit_s", 5, ["type"]),
        ("robot", "quadruped", ["read-only", "robot"]),
        ("config", "/tmp/other.yaml", ["read-only", "config"]),
    ]
    for name, value, words in cases:
        result = planner.set(name, value)
        assert not result.successful, (name, value)
        for word in words:
            assert word in result.reason, (name, value, result.reason)
    assert planner.get("solver", "formulation", "time_limit_s", "robot") == \
        ["fatrop", "condensed", 2.0, "wheel_biped"]
    assert plan(planner, height=0.10, dry_run=True).trajectory.solver == "fatrop"


def test_planner_applies_solver_formulation_and_time_limit_while_serving(planner):
    client = planner.client
    assert plan(planner, height=0.10, dry_run=True).success
    assert planner.set("solver", "ipopt").successful
    # A burst right after the change: every request is answered (by the old planner or the
    # new one), none is lost while the new NLP is built.
    burst = [client.call_async(PlanJump.Request(height=0.08, dry_run=True)) for _ in range(8)]
    assert spin_until(planner.executor, lambda: all(f.done() for f in burst), 60,
                      planner.proc), planner.text()
    assert all(f.result().success for f in burst)

    def solved_with(solver, formulation):
        def check():
            t = plan(planner, height=0.10, dry_run=True).trajectory
            return (t.solver, t.formulation) == (solver, formulation)
        return spin_until(planner.executor, check, 30, planner.proc)

    assert solved_with("ipopt", "condensed"), planner.text()
    assert planner.set("formulation", "seed").successful
    assert solved_with("ipopt", "seed"), planner.text()
    assert planner.get("solver", "formulation") == ["ipopt", "seed"]

    # The time limit is applied: a limit no IPOPT solve can meet makes the request a TIMEOUT.
    assert planner.set("time_limit_s", 1e-4).successful
    answers = []

    def times_out():
        answers.append(plan(planner, height=0.10, dry_run=True))
        return answers[-1].error_code == PlanJump.Response.TIMEOUT
    assert spin_until(planner.executor, times_out, 30, planner.proc), planner.text()
    assert "time limit 0.0001 s" in answers[-1].message, answers[-1].message
    assert planner.set("time_limit_s", 2.0).successful
    assert spin_until(planner.executor, lambda: plan(planner, height=0.10, dry_run=True).success,
                      30, planner.proc)

    # Back to fatrop: refused while the formulation is seed, accepted in the right order.
    assert not planner.set("solver", "fatrop").successful
    assert planner.set("formulation", "condensed").successful
    assert planner.set("solver", "fatrop").successful
    assert solved_with("fatrop", "condensed"), planner.text()
    assert planner.get("solver", "formulation", "time_limit_s") == ["fatrop", "condensed", 2.0]


def test_planner_start_up_overrides_are_used_and_bad_ones_stop_it(ros_env, ros_domain,
                                                                  tmp_path):
    args = PLANNER + ["--ros-args", "-p", "solver:=ipopt", "-p", "formulation:=seed",
                      "-p", "time_limit_s:=1.5"]
    log = tmp_path / "planner_node.log"
    with ros_process(args, ros_env, log) as proc, \
            ros_node("params_test_override_client", ros_domain) as (node, executor):
        remote = Remote("planner_node", proc, log, node, executor)
        remote.ready()
        assert remote.get("solver", "formulation", "time_limit_s") == ["ipopt", "seed", 1.5]
        remote.client = node.create_client(PlanJump, "/plan_jump")
        assert plan(remote, height=0.10, dry_run=True).trajectory.solver == "ipopt"
    for bad, words in ((["solver:=fatrop", "formulation:=seed"], ["fatrop", "condensed"]),
                       (["solver:=bogus"], ["bogus", "ipopt"]),
                       (["time_limit_s:=-2.0"], ["time_limit_s"])):
        args = PLANNER + ["--ros-args"] + [x for b in bad for x in ("-p", b)]
        run = subprocess.run([sys.executable, *args], env=ros_env, capture_output=True,
                             text=True, timeout=60)
        assert run.returncode == 1, (bad, run.stdout, run.stderr)
        assert "Traceback" not in run.stderr
        for word in words:
            assert word in run.stderr, (bad, run.stderr)


# ------------------------------------------------------------------- upstream ros2 param
def ros2_cli(env):
    """The venv's `ros2` and its environment, or skip when ros2cli is not installed there."""
    ros2 = ROOT / ".venv" / "bin" / "ros2"
    probe = subprocess.run([sys.executable, "-c", "import ros2cli, ros2param"],
                           capture_output=True, text=True)
    if not ros2.exists() or probe.returncode != 0:
        pytest.skip("the upstream ros2 CLI is not installed in .venv "
                    "(../shared/ros2cli/install.sh .venv installs it)")
    env = dict(env)
    env.setdefault("AMENT_PREFIX_PATH", str(ROOT / ".venv"))
    return [str(ros2)], env


def test_ros2_param_get_and_set(planner, ros_env_module):
    ros2, env = ros2_cli(ros_env_module)

    def param(*args):
        # Without a daemon every call spins its whole --spin-time for discovery: a short one,
        # once more while the node is not found yet.
        for _ in range(10):
            run = subprocess.run(ros2 + ["param", *args, "--no-daemon", "--spin-time", "2"],
                                 env=env, capture_output=True, text=True, timeout=60)
            out = run.stdout + run.stderr
            if "Node not found" not in out:
                return out
        return out

    assert "String value is: fatrop" in param("get", "/planner_node", "solver")
    out = param("set", "/planner_node", "solver", "bogus")
    assert "Setting parameter failed" in out and "ipopt" in out and "fatrop" in out, out
    assert "Setting parameter failed" in param("set", "/planner_node", "robot", "quadruped")
    assert "Set parameter successful" in param("set", "/planner_node", "solver", "ipopt")
    assert "String value is: ipopt" in param("get", "/planner_node", "solver")
    assert spin_until(planner.executor, lambda: plan(
        planner, height=0.10, dry_run=True).trajectory.solver == "ipopt", 30, planner.proc)


# ---------------------------------------------------------------------------- sim_node
def test_sim_reports_and_describes_its_parameters(sim):
    stand, config, rtf, perturb = sim.get("stand_height", "config", "real_time_factor",
                                          "perturb")
    assert stand == pytest.approx(0.18) and sim.status[-1].stand_height == pytest.approx(stand)
    assert config == ""  # none over config/sim.yaml and the robot's own sim.yaml
    assert (rtf, perturb) == (1.0, "")
    rng = sim.describe("stand_height").floating_point_range[0]
    assert (rng.from_value, rng.to_value) == pytest.approx((0.15, 0.24))
    rng = sim.describe("real_time_factor").floating_point_range[0]
    assert (rng.from_value, rng.to_value) == (0.0, 100.0)
    for name in ("headless", "robot", "perturb", "config", "video"):
        assert sim.describe(name).read_only, name
        result = sim.set(name, sim.get(name)[0])
        assert not result.successful and "read-only" in result.reason, name
    for name in ("real_time_factor", "publish_rate", "status_rate", "stand_height", "rearm"):
        desc = sim.describe(name)
        assert desc.description and not desc.read_only, name


def test_sim_applies_stand_height_and_follows_the_topic(sim):
    assert sim.set("stand_height", 0.20).successful
    assert spin_until(sim.executor, lambda: sim.status[-1].stand_height == pytest.approx(0.20),
                      10, sim.proc)
    refused = sim.set("stand_height", 0.40)
    assert not refused.successful
    assert "0.15" in refused.reason and "0.24" in refused.reason, refused.reason
    assert sim.get("stand_height") == [pytest.approx(0.20)]
    pub = sim.node.create_publisher(Float64, "/stand_height", VOLATILE)
    assert spin_until(sim.executor, lambda: pub.get_subscription_count() > 0, 10)
    pub.publish(Float64(data=0.17))
    assert spin_until(sim.executor, lambda: sim.get("stand_height") == [pytest.approx(0.17)],
                      10, sim.proc)
    assert spin_until(sim.executor, lambda: sim.status[-1].stand_height == pytest.approx(0.17),
                      10, sim.proc)


def clock_rate(sim, seconds):
    """(simulated seconds per wall second over `seconds`, every /clock value received)."""
    got = []
    sub = sim.node.create_subscription(
        Clock, "/clock", lambda m: got.append((time.monotonic(),
                                               m.clock.sec + 1e-9 * m.clock.nanosec)), 100)
    try:
        assert spin_until(sim.executor, lambda: len(got) > 2, 10, sim.proc)
        got.clear()
        spin_for(sim, seconds)
    finally:
        sim.node.destroy_subscription(sub)
    (w0, t0), (w1, t1) = got[0], got[-1]
    return (t1 - t0) / (w1 - w0), [t for _, t in got]


@pytest.mark.timing
def test_sim_applies_real_time_factor_and_rates(sim):
    assert sim.set("real_time_factor", 0.5).successful
    rate, _ = clock_rate(sim, 2.0)
    assert rate == pytest.approx(0.5, rel=0.05)
    assert spin_until(sim.executor,
                      lambda: sim.status[-1].real_time_factor == pytest.approx(0.5, rel=0.1), 5)
    refused = sim.set("real_time_factor", 150.0)
    assert not refused.successful and "100" in refused.reason
    assert sim.set("real_time_factor", 1.0).successful

    assert sim.set("publish_rate", 20.0).successful
    _, stamps = clock_rate(sim, 2.0)
    assert 30 <= len(stamps) <= 50, len(stamps)  # 20 Hz, not 100
    before = len(sim.status)
    assert sim.set("status_rate", 2.0).successful
    spin_for(sim, 2.0)
    assert len(sim.status) - before <= 7  # 2 Hz (and on mode changes), not 10
    assert sim.set("rearm", False).successful and sim.get("rearm") == [False]


@pytest.mark.timing
def test_clock_never_runs_backwards_and_the_pace_holds_after_a_reset(sim):
    client = sim.node.create_client(Trigger, "/sim/reset")
    got = []
    sim.node.create_subscription(
        Clock, "/clock", lambda m: got.append((time.monotonic(),
                                               m.clock.sec + 1e-9 * m.clock.nanosec)), 100)
    spin_for(sim, 3.0)  # the simulation has run a while: its own time is well past 0
    assert call_service(sim.executor, client, Trigger.Request(), 20, sim.proc).success
    reset_at = time.monotonic()
    spin_for(sim, 2.5)
    stamps = [t for _, t in got]
    assert all(b >= a for a, b in zip(stamps, stamps[1:])), "clock ran backwards"
    after = [(w, t) for w, t in got if w > reset_at + 0.05]
    (w0, t0) = after[0]
    (w1, t1) = [(w, t) for w, t in after if w <= w0 + 2.0][-1]
    rtf = (t1 - t0) / (w1 - w0)
    assert rtf == pytest.approx(1.0, rel=0.05), rtf
    assert sim.status[-1].header.stamp.sec >= int(stamps[0])

    # A stall (the process stopped for 0.6 s) is dropped, not raced through afterwards.
    got.clear()
    os.kill(sim.proc.pid, signal.SIGSTOP)
    time.sleep(0.6)
    os.kill(sim.proc.pid, signal.SIGCONT)
    resumed = time.monotonic()
    spin_for(sim, 2.5)
    after = [(w, t) for w, t in got if w > resumed + 0.1]
    (w0, t0) = after[0]
    (w1, t1) = [(w, t) for w, t in after if w <= w0 + 2.0][-1]
    assert (t1 - t0) / (w1 - w0) == pytest.approx(1.0, rel=0.05)
    stamps = [t for _, t in got]
    assert all(b >= a for a, b in zip(stamps, stamps[1:]))


def test_jump_result_reaches_a_late_subscriber(sim):
    from srb_jump_planner.plan import load_plan
    from srb_jump_ros.msg_convert import plan_to_msg

    golden = load_plan(str(ROOT / "test" / "golden" / "default_vertical_plan.json"))
    traj = sim.node.create_publisher(JumpTrajectory, "/jump_trajectory", LATCHED)
    trigger = sim.node.create_publisher(Empty, "/jump_trigger", VOLATILE)
    early = []  # a volatile subscriber is compatible with the transient_local publisher
    sim.node.create_subscription(JumpResult, "/jump_result", early.append, VOLATILE)
    msg = plan_to_msg(golden)
    traj.publish(msg)
    assert spin_until(sim.executor, lambda: sim.status[-1].armed_plan_id == msg.plan_id, 30,
                      sim.proc), sim.text()
    assert sim.set("rearm", False).successful
    assert spin_until(sim.executor, lambda: trigger.get_subscription_count() > 0, 10)
    trigger.publish(Empty())
    assert spin_until(sim.executor, lambda: early, 60, sim.proc), sim.text()
    spin_for(sim, 0.5)  # the result was published before the late subscriber joins
    late = []
    sim.node.create_subscription(JumpResult, "/jump_result", late.append, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert spin_until(sim.executor, lambda: late, 10, sim.proc), sim.text()
    assert late[0].plan_id == msg.plan_id
    infos = sim.node.get_publishers_info_by_topic("/jump_result")
    assert [i.qos_profile.durability for i in infos] == [DurabilityPolicy.TRANSIENT_LOCAL]
    assert infos[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
