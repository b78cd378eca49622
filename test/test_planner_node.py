"""planner_node in its own process, a client in this one, over DDS on loopback."""

import math

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import call_service, ros_node, ros_process, spin_until
from srb_jump_msgs.msg import JumpTrajectory
from srb_jump_msgs.srv import PlanJump
from visualization_msgs.msg import MarkerArray

from srb_jump_ros.msg_convert import msg_to_plan
from srb_jump_ros.ros_cli import plan_client_qos

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
NODE = ["-m", "srb_jump_ros.planner_node"]


def seed_residuals(plan):
    """Largest residuals of the seed's Eqs (1), (3), (6) and (7) on a received plan."""
    # Each knot's own time step (push, flight and landing have their own), from the times.
    dt = np.diff(plan.t)[:, None]
    m, g = plan.mass, plan.gravity
    p, v, a, f = plan.position, plan.velocity, plan.acceleration, plan.forces
    eul, w = plan.euler, plan.omega
    eq1 = a - (f.sum(axis=1) / m + g)
    eq3 = v[1:] - (v[:-1] + dt * a)
    eq6 = p[1:] - (p[:-1] + dt * v[1:])
    rates = []
    for (_, th, psi), om in zip(eul[1:], w[1:]):
        c, s, t = math.cos, math.sin, math.tan
        e = np.array([[c(psi) / c(th), s(psi) / c(th), 0.0], [-s(psi), c(psi), 0.0],
                      [c(psi) * t(th), s(psi) * t(th), 1.0]])
        rates.append(e @ om)
    eq7 = eul[1:] - (eul[:-1] + dt * np.asarray(rates))
    return {name: float(np.abs(r).max()) for name, r in
            (("eq1", eq1), ("eq3", eq3), ("eq6", eq6), ("eq7", eq7))}


@pytest.fixture(scope="module")
def planner_node(ros_env_module, tmp_path_factory):
    """One planner_node for the module's tests: each test is a request or more to it."""
    log = tmp_path_factory.mktemp("planner_node") / "planner_node.log"
    with ros_process(NODE, ros_env_module, log) as proc:
        yield proc, log


@pytest.fixture
def planner(planner_node, ros_domain_module):
    proc, log = planner_node
    assert proc.poll() is None, log.read_text()
    with ros_node("planner_test_client", ros_domain_module) as (node, executor):
        # The QoS the README asks of a client: keep-last 10 loses requests of a burst of 20
        # in its own writer when the machine is loaded.
        client = node.create_client(PlanJump, "/plan_jump", qos_profile=plan_client_qos())
        yield node, executor, client, proc, log


def ask(planner, timeout=60, **fields):
    node, executor, client, proc, log = planner
    try:
        return call_service(executor, client, PlanJump.Request(**fields), timeout, proc)
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{log.read_text()}") from None


def test_valid_call_returns_a_plan_that_satisfies_the_seed_equations(planner):
    node, executor, _, proc, _ = planner
    response = ask(planner, height=0.10)
    assert response.success, response.message
    assert response.error_code == PlanJump.Response.OK
    traj = response.trajectory
    assert traj.robot == "wheel_biped" and list(traj.contact_names) == ["left_wheel",
                                                                         "right_wheel"]
    assert traj.solver_success and traj.iterations > 0 and response.solve_time > 0
    plan = msg_to_plan(traj)
    residuals = seed_residuals(plan)
    assert max(residuals.values()) < 1e-6, residuals
    z = plan.position[:, 2]
    assert abs((z.max() - z[0]) - 0.10) < 0.005
    assert traj.t_liftoff < traj.t_touchdown < traj.t_end

    # A subscriber that joins after the publication still receives the plan, and markers.
    got, markers = [], []
    node.create_subscription(JumpTrajectory, "/jump_trajectory", got.append, LATCHED)
    node.create_subscription(MarkerArray, "/jump_markers", markers.append, LATCHED)
    assert spin_until(executor, lambda: got and markers, timeout=15, proc=proc)
    assert got[0].plan_id == traj.plan_id and len(got[0].points) == len(traj.points)
    assert any(m.ns == "com_path" and len(m.points) == len(traj.points)
               for m in markers[0].markers)


def test_dry_run_does_not_publish(planner):
    node, executor, _, proc, _ = planner
    first = ask(planner, height=0.08)
    dry = ask(planner, height=0.12, dry_run=True)
    assert first.success and dry.success and dry.trajectory.plan_id != first.trajectory.plan_id
    got = []
    node.create_subscription(JumpTrajectory, "/jump_trajectory", got.append, LATCHED)
    assert spin_until(executor, lambda: got, timeout=15, proc=proc)
    spin_until(executor, lambda: len(got) > 1, timeout=0.5)
    assert [m.plan_id for m in got] == [first.trajectory.plan_id]


@pytest.mark.parametrize("fields, code, words", [
    ({"height": float("nan")}, PlanJump.Response.INVALID_REQUEST, ["height"]),
    ({"height": -0.05}, PlanJump.Response.INVALID_REQUEST, ["height"]),
    ({"height": 0.1, "stand_height": 0.40}, PlanJump.Response.INVALID_REQUEST,
     ["stand_height", "0.15", "0.24"]),
    ({"height": 0.1, "jump_type": "backflip"}, PlanJump.Response.INVALID_REQUEST,
     ["jump_type"]),
    ({"height": 2.0}, PlanJump.Response.INFEASIBLE, ["height"]),
])
def test_bad_requests_are_answered_and_the_node_keeps_serving(planner, fields, code, words):
    bad = ask(planner, **fields)
    assert not bad.success
    assert bad.error_code == code, bad.message
    for word in words:
        assert word in bad.message, bad.message
    good = ask(planner, height=0.10)
    assert good.success, good.message


def test_a_burst_of_requests_is_queued_and_every_one_answered(planner):
    node, executor, client, proc, log = planner
    assert spin_until(executor, client.service_is_ready, 60, proc), log.read_text()
    heights = [0.05 + 0.005 * (i % 5) for i in range(20)]
    futures = [client.call_async(PlanJump.Request(height=h, dry_run=True)) for h in heights]
    assert spin_until(executor, lambda: all(f.done() for f in futures), 120, proc), \
        f"{sum(f.done() for f in futures)} of {len(futures)} answered\n{log.read_text()}"
    answers = [f.result() for f in futures]
    assert all(a.success for a in answers), [a.message for a in answers if not a.success]
    assert len({a.trajectory.plan_id for a in answers}) == len(answers)
    for h, a in zip(heights, answers):
        assert a.trajectory.height == pytest.approx(h)
