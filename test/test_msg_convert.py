"""Plans survive the trip through JumpTrajectory messages; markers describe the plan."""

import numpy as np
import pytest

from srb_jump_planner.plan import JumpPlan
from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot
from srb_jump_planner.rotation import quat_xyzw
from srb_jump_planner.spec import JumpSpec
from srb_jump_ros.msg_convert import msg_to_plan, plan_markers, plan_to_msg

ARRAYS = ("t", "position", "euler", "velocity", "omega", "acceleration", "omega_dot", "forces",
          "in_contact", "foot_positions", "phase_index")


@pytest.fixture(scope="module")
def plan():
    robot, config = load_robot("wheel_biped"), load_planner_config()
    planner = JumpPlanner(robot, config, solver=config.solver, formulation=config.formulation)
    return planner.solve(JumpSpec.create(robot, config, height=0.08, forward=0.1, yaw=0.5))


def test_round_trip_keeps_every_array(plan):
    msg = plan_to_msg(plan)
    back = msg_to_plan(msg)
    assert isinstance(back, JumpPlan)
    for key in ARRAYS:
        assert np.allclose(getattr(back, key), getattr(plan, key), atol=1e-9), key
    assert back.in_contact.dtype == bool and back.phase_index.dtype.kind == "i"
    assert [p.phase for p in back.phases] == [p.phase for p in plan.phases]
    for mine, theirs in zip(back.phases, plan.phases):
        assert mine.t_end == pytest.approx(theirs.t_end, abs=1e-9)
    assert back.contact_names == plan.contact_names
    assert np.allclose(back.inertia, plan.inertia)
    assert msg.t_liftoff < msg.t_touchdown < msg.t_end == pytest.approx(plan.t[-1])
    # The request's numbers travel; the planned rise is the planner's (from the take-off).
    assert back.request.height == pytest.approx(plan.request.height)
    assert back.metrics is None and back.rise == pytest.approx(plan.metrics.rise, abs=1e-9)
    assert back.solver.name == plan.solver.name
    # And it converts again, to the same message (times to the nanosecond of the message).
    again = plan_to_msg(back)
    assert again.points == msg.points and again.robot == msg.robot
    assert again.t_liftoff == pytest.approx(msg.t_liftoff, abs=1e-9)


def test_quaternion_matches_the_zyx_angles(plan):
    msg = plan_to_msg(plan)
    for point in msg.points[:: max(1, len(msg.points) // 10)]:
        phi, theta, psi = point.euler.x, point.euler.y, point.euler.z
        q = point.pose.orientation
        w, x, y, z = q.w, q.x, q.y, q.z
        rot = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        c, s = np.cos, np.sin
        rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
        ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
        rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
        assert np.allclose(rot, rz @ ry @ rx, atol=1e-12)
    assert np.allclose(quat_xyzw([0, 0, np.pi]), (0, 0, 1, 0), atol=1e-12)


def test_short_or_inconsistent_messages_are_rejected(plan):
    msg = plan_to_msg(plan)
    msg.points = msg.points[:2]
    with pytest.raises(ValueError, match="at least 3"):
        msg_to_plan(msg)
    msg = plan_to_msg(plan)
    msg.points[3].forces = msg.points[3].forces[:1]
    with pytest.raises(ValueError, match="point 3"):
        msg_to_plan(msg)


def test_markers_cover_the_path_and_the_stance_forces(plan):
    markers = plan_markers(plan, every=1).markers
    path = [m for m in markers if m.ns == "com_path"][0]
    assert len(path.points) == len(plan.t)
    assert path.points[-1].x == pytest.approx(plan.position[-1, 0])
    arrows = [m for m in markers if m.ns.startswith("force_")]
    stance_forces = int((np.linalg.norm(plan.forces, axis=2) >= 1e-3).sum())
    assert len(arrows) == stance_forces > 0


def test_the_integration_travels_and_decides_the_rise(plan):
    import dataclasses
    assert plan_to_msg(plan).integration == "semi_implicit_euler"
    held = dataclasses.replace(plan, integration="zero_order_hold", metrics=None,
                               takeoff=None)
    msg = plan_to_msg(held)
    back = msg_to_plan(msg)
    assert msg.integration == "zero_order_hold" and back.integration == "zero_order_hold"
    # Read as held forces, the take-off leaves at the knot velocity, not half a step later.
    g = np.linalg.norm(plan.gravity)
    k = back.takeoff_state.knot
    assert back.takeoff_state.velocity[2] == pytest.approx(plan.velocity[k, 2])
    assert plan.takeoff.velocity[2] == pytest.approx(plan.velocity[k, 2] - 0.5 * plan.dt * g)
    # An empty field is the seed's scheme (messages of older senders); a wrong one is refused.
    msg.integration = ""
    assert msg_to_plan(msg).integration == "semi_implicit_euler"
    msg.integration = "euler"
    with pytest.raises(ValueError, match="integration"):
        msg_to_plan(msg)
