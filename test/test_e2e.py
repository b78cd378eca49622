"""planner_node + sim_node + this test as a client: plan, arm, trigger, jump, result."""

import contextlib
import time
from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import call_service, ros_node, ros_process, spin_until
from srb_jump_msgs.msg import JumpResult, SimStatus
from srb_jump_msgs.srv import PlanJump
from std_msgs.msg import Empty, Float64
from std_srvs.srv import Trigger

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


@contextlib.contextmanager
def running_nodes(ros_env, logs, node_args=()):
    """planner_node and sim_node (with `node_args`) in processes of their own."""
    with ros_process(["-m", "srb_jump_ros.planner_node", *node_args], ros_env,
                     logs / "planner.log") as planner, \
            ros_process(["-m", "srb_jump_ros.sim_node", *node_args], ros_env,
                        logs / "sim.log") as sim:
        yield dict(planner=planner, sim=sim, logs=logs)


class LogSince:
    """A node's log from a point on: what this test's actions made it write."""

    def __init__(self, path):
        self.path = path
        self.start = path.stat().st_size if path.exists() else 0

    def read_text(self):
        with open(self.path, "rb") as log:
            log.seek(self.start)
            return log.read().decode(errors="replace")


@contextlib.contextmanager
def client_of(nodes, ros_domain):
    """A client node of this test, with the nodes standing ready for a plan."""
    planner, sim, logs = nodes["planner"], nodes["sim"], nodes["logs"]
    assert planner.poll() is None and sim.poll() is None, (logs / "sim.log").read_text()
    with ros_node("e2e_client", ros_domain) as (node, executor):
        status, results = [], []
        node.create_subscription(SimStatus, "/sim/status", status.append, 50)
        node.create_subscription(JumpResult, "/jump_result", results.append, RELIABLE)
        trigger = node.create_publisher(Empty, "/jump_trigger", RELIABLE)
        assert spin_until(executor, lambda: status and trigger.get_subscription_count() > 0,
                          60, sim), (logs / "sim.log").read_text()
        yield dict(node=node, executor=executor, status=status, results=results,
                   trigger=trigger, planner=planner, sim=sim, logs=logs,
                   golden=Path(__file__).with_name("golden") / "default_vertical_plan.json")


def stand_at_the_start(system, stand_height):
    """Back to how sim_node starts: standing at the origin, at its default height, unarmed."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    node, ex, sim, status = (system[k] for k in ("node", "executor", "sim", "status"))
    params = AsyncParameterClient(node, "sim_node")
    assert spin_until(ex, params.services_are_ready, 30, sim)
    future = params.set_parameters([Parameter("stand_height", value=stand_height)])
    assert spin_until(ex, future.done, 30, sim) and future.result().results[0].successful
    reset = node.create_client(Trigger, "/sim/reset")
    assert call_service(ex, reset, Trigger.Request(), 20, sim).success
    node.destroy_client(reset)
    assert spin_until(ex, lambda: status[-1].mode == "STANDING" and not status[-1].armed_plan_id
                      and abs(status[-1].stand_height - stand_height) < 1e-9, 30, sim)
    status.clear()
    assert spin_until(ex, lambda: status, 10, sim)


@pytest.fixture
def quadruped_system(ros_env, ros_domain, tmp_path):
    with running_nodes(ros_env, tmp_path, ["--ros-args", "-p", "robot:=quadruped"]) as nodes, \
            client_of(nodes, ros_domain) as running:
        yield running


def test_the_quadruped_through_both_nodes(quadruped_system):
    s = quadruped_system
    node, ex, status, results = s["node"], s["executor"], s["status"], s["results"]
    assert status[-1].stand_height == pytest.approx(0.27)  # the quadruped's default stand
    client = node.create_client(PlanJump, "/plan_jump")
    response = call_service(ex, client, PlanJump.Request(height=0.10, forward=0.20), 60,
                            s["planner"])
    assert response.success, response.message
    traj = response.trajectory
    assert traj.robot == "quadruped" and len(traj.contact_names) == 4
    assert spin_until(ex, lambda: status[-1].armed_plan_id == traj.plan_id, 30, s["sim"]), \
        (s["logs"] / "sim.log").read_text()
    s["trigger"].publish(Empty())
    assert spin_until(ex, lambda: results, 60, s["sim"]), (s["logs"] / "sim.log").read_text()
    r = results[0]
    assert r.plan_id == traj.plan_id and r.success and not r.fell
    assert r.landing_error < 0.03
    assert max(r.max_abs_pitch, r.max_abs_roll) < 0.175


@pytest.fixture(scope="module")
def nodes(ros_env_module, tmp_path_factory):
    """One planner_node and sim_node for the module's wheel biped tests."""
    with running_nodes(ros_env_module, tmp_path_factory.mktemp("e2e")) as running:
        yield running


@pytest.fixture
def system(nodes, ros_domain_module):
    """The shared nodes as they start, a client of this test, and the nodes' logs from now on."""
    from srb_jump_planner.robot import load_robot

    with client_of(nodes, ros_domain_module) as running:
        stand_at_the_start(running, load_robot("wheel_biped").stand_height.default)
        running["sim_log"] = LogSince(running["logs"] / "sim.log")
        yield running


def test_trigger_without_a_plan_does_nothing_harmful(system):
    ex, status = system["executor"], system["status"]
    system["trigger"].publish(Empty())
    t_end = time.monotonic() + 2.0
    spin_until(ex, lambda: time.monotonic() > t_end, 3.0)
    assert status[-1].mode == "STANDING" and not system["results"]
    assert system["sim"].poll() is None
    assert "no armed plan" in system["sim_log"].read_text()


def test_plan_trigger_jump_result(system):
    node, ex, status, results = (system[k] for k in ("node", "executor", "status", "results"))
    client = node.create_client(PlanJump, "/plan_jump")
    response = call_service(ex, client, PlanJump.Request(height=0.10), 60, system["planner"])
    assert response.success, response.message
    plan_id = response.trajectory.plan_id
    assert spin_until(ex, lambda: status[-1].armed_plan_id == plan_id, 30, system["sim"]), \
        (system["logs"] / "sim.log").read_text()
    assert status[-1].mode == "ARMED"
    system["trigger"].publish(Empty())
    assert spin_until(ex, lambda: results, 60, system["sim"]), \
        (system["logs"] / "sim.log").read_text()
    r = results[0]
    assert r.plan_id == plan_id
    assert r.success and not r.fell
    assert r.planned_apex == pytest.approx(0.10, abs=0.005)
    assert abs(r.achieved_apex - r.planned_apex) <= 0.15 * r.planned_apex
    seen = {s.mode for s in status}
    assert {"ARMED", "PUSH", "FLIGHT", "LANDING", "STANDING"} <= seen, seen
    # Balanced again, the same plan is armed for the next trigger, as the space bar was.
    assert spin_until(ex, lambda: status[-1].mode == "ARMED"
                      and status[-1].armed_plan_id == plan_id, 10, system["sim"])
    system["trigger"].publish(Empty())
    assert spin_until(ex, lambda: len(results) == 2, 60, system["sim"])
    assert results[1].plan_id == plan_id and results[1].success


def test_stand_height_and_reset(system):
    node, ex, status = system["node"], system["executor"], system["status"]
    pub = node.create_publisher(Float64, "/stand_height", RELIABLE)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 10)
    pub.publish(Float64(data=0.20))
    assert spin_until(ex, lambda: abs(status[-1].stand_height - 0.20) < 1e-9, 10)
    pub.publish(Float64(data=0.50))  # out of range: rejected, logged
    t_end = time.monotonic() + 1.0
    spin_until(ex, lambda: time.monotonic() > t_end, 2.0)
    assert abs(status[-1].stand_height - 0.20) < 1e-9
    assert "stand_height rejected" in system["sim_log"].read_text()
    client = node.create_client(Trigger, "/sim/reset")
    answer = call_service(ex, client, Trigger.Request(), 20, system["sim"])
    assert answer.success and status and system["sim"].poll() is None


def test_plans_for_another_robot_or_with_bad_content_are_rejected(system):
    from srb_jump_msgs.msg import JumpTrajectory

    from srb_jump_planner.plan import load_plan
    from srb_jump_ros.msg_convert import plan_to_msg

    node, ex, status = system["node"], system["executor"], system["status"]
    golden = load_plan(str(system["golden"]))
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = node.create_publisher(JumpTrajectory, "/jump_trajectory", latched)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 10)
    sim_log = system["sim_log"]

    other = plan_to_msg(golden)
    other.robot, other.plan_id = "quadruped", "other-robot"
    pub.publish(other)
    assert spin_until(ex, lambda: "other-robot' rejected" in sim_log.read_text(), 10)
    broken = plan_to_msg(golden)
    broken.plan_id = "broken"
    broken.points[5].forces = broken.points[5].forces[:1]
    pub.publish(broken)
    assert spin_until(ex, lambda: "'broken' rejected" in sim_log.read_text(), 10)
    assert "point 5" in sim_log.read_text()
    t_end = time.monotonic() + 0.5
    spin_until(ex, lambda: time.monotonic() > t_end, 1.0)
    assert status[-1].mode == "STANDING" and status[-1].armed_plan_id == ""

    good = plan_to_msg(golden)
    pub.publish(good)
    assert spin_until(ex, lambda: status[-1].armed_plan_id == good.plan_id, 10)


def test_command_line_call_and_trigger(system, ros_env_module, tmp_path):
    import json
    import subprocess
    import sys

    ex, results = system["executor"], system["results"]
    ros_env = ros_env_module
    cli = [sys.executable, "-m", "srb_jump_apps.cli"]
    out = tmp_path / "called_plan.json"
    call = subprocess.run(cli + ["call", "--height", "0.08", "--out", str(out)], env=ros_env,
                          capture_output=True, text=True, timeout=120)
    assert call.returncode == 0, call.stderr
    assert "rise 8.0 cm" in call.stdout and "round trip" in call.stdout
    plan = json.loads(out.read_text())
    assert plan["format"] == "srb_jump_plan/2" and plan["request"]["height"] == 0.08

    bad = subprocess.run(cli + ["call", "--height", "-0.1"], env=ros_env, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "INVALID_REQUEST" in bad.stderr and "height" in bad.stderr
    assert "Traceback" not in bad.stderr
    huge = subprocess.run(cli + ["call", "--height", "1e308"], env=ros_env, capture_output=True,
                          text=True, timeout=120)
    assert huge.returncode == 2 and "INFEASIBLE: height: a rise of 1e+308 m" in huge.stderr
    assert len(huge.stderr) < 400, huge.stderr

    assert spin_until(ex, lambda: system["status"][-1].armed_plan_id == plan["plan_id"], 30)
    trig = subprocess.run(cli + ["trigger", "--wait"], env=ros_env, capture_output=True,
                          text=True, timeout=120)
    assert trig.returncode == 0, trig.stderr
    assert spin_until(ex, lambda: results, 60, system["sim"])
    assert results[0].plan_id == plan["plan_id"] and results[0].success
    # --wait printed this jump's result, not an older one the topic keeps.
    assert f"jump {plan['plan_id']}: success, rise {results[0].achieved_apex:.3f} m" \
        in trig.stdout, trig.stdout

    # With nothing armed the simulator ignores a trigger, and --wait says so at once.
    reset = system["node"].create_client(Trigger, "/sim/reset")
    assert call_service(ex, reset, Trigger.Request(), 20, system["sim"]).success
    start = time.monotonic()
    idle = subprocess.run(cli + ["trigger", "--wait"], env=ros_env, capture_output=True,
                          text=True, timeout=120)
    assert idle.returncode == 2 and "ignored the trigger: no plan was armed" in idle.stderr, \
        idle.stderr
    assert time.monotonic() - start < 20
