"""Rolling contacts: wheels roll along the heading on the ground, point feet stay put.

A wheel's contact point is a decision variable: in stance it moves only along the body
heading (no sideways slip), on the ground, at most at wheel_speed_limit * radius; the body then
leans over its wheels instead of pitching. Point feet stay where they touched down.
"""

import dataclasses

import numpy as np
import pytest
from test_planner_support import (
    DEFAULT,
    FORWARD,
    TURN,
    config,
    heading,
    plan,
    planner,
    point_robot,
    robot,
    seed_residuals,
    stance_steps,
    wheel_rolls,
)

from srb_jump_planner.planner import JumpPlanner

LATERAL = (("height", 0.10), ("lateral", 0.10))
ROLLING = {"forward": FORWARD, "turn": TURN, "lateral": LATERAL}
ARRAYS = ("position", "euler", "velocity", "omega", "acceleration", "omega_dot", "forces",
          "foot_positions")


@pytest.fixture(params=sorted(ROLLING), scope="module")
def rolled(request):
    return plan(ROLLING[request.param])


@pytest.fixture(scope="module")
def mixed_robot():
    """The biped with a wheel on the left and a point foot on the right."""
    r = robot()
    return dataclasses.replace(r, contacts=(r.contacts[0],
                                            dataclasses.replace(r.contacts[1], kind="point")))


def test_robot_config_kinds():
    assert [c.kind for c in robot().contacts] == ["wheel", "wheel"]
    assert all(c.rolls for c in robot().contacts) and robot().rolling_contacts == (0, 1)
    assert robot().max_rolling_speed == pytest.approx(
        robot().wheel_speed_limit * robot().wheel_radius)
    assert point_robot().rolling_contacts == () and not point_robot().contacts[0].rolls


def test_wheels_roll_only_along_the_heading_on_the_ground(rolled):
    assert np.abs(rolled.foot_positions[..., 2]).max() == 0.0
    steps = stance_steps(rolled)
    assert steps
    v_max = robot().max_rolling_speed
    for k, i, step, dt in steps:
        h = heading(rolled, k)
        sideways = h[0] * step[1] - h[1] * step[0]
        speed = (h @ step[:2]) / dt
        assert abs(sideways) <= 1e-7, (k, i, sideways)
        assert abs(speed) <= v_max + 1e-6, (k, i, speed)
    assert rolled.metrics.max_abs_pitch <= np.radians(10.0) + 1e-6
    assert rolled.metrics.max_abs_roll <= np.radians(10.0) + 1e-6


def test_lateral_jump_does_not_slide_the_wheels():
    # The heading is x: a sideways jump cannot roll the wheels sideways.
    p = plan(LATERAL)
    for k, i, step, _ in stance_steps(p):
        assert abs(step[1]) <= 1e-7, (k, i, step)
    assert abs(p.metrics.lateral - 0.10) <= 0.01


def test_forward_jump_rolls_the_wheels_with_a_flat_body():
    p = plan(FORWARD)
    m = p.metrics
    assert m.max_wheel_travel > 0.01
    # Wheel speed within the limit and the body nearly level (it leans over its wheels).
    speeds = [abs(heading(p, k) @ step[:2]) / dt for k, _, step, dt in stance_steps(p)]
    assert 0.1 < max(speeds) <= robot().max_rolling_speed + 1e-6
    assert m.max_abs_pitch <= np.radians(10.0) + 1e-6
    assert m.max_abs_pitch < np.radians(2.0)
    assert abs(m.forward - 0.20) <= 0.01
    # A forward (backward) ground force at level body needs the wheels behind (ahead of) the
    # CoM, so the moment of the force balances: x_wheel - x_com ~ -z_com F_x / F_z.
    stance = p.in_contact.all(axis=1)
    fx, fz = p.forces[:, :, 0].sum(axis=1), p.forces[:, :, 2].sum(axis=1)
    lean = p.foot_positions[:, :, 0].mean(axis=1) - p.position[1:, 0]
    pushing = stance & (np.abs(fx) > 5.0)
    assert pushing.sum() > 20
    assert (np.sign(lean[pushing]) == -np.sign(fx[pushing])).all()
    expected = -p.position[1:, 2][pushing] * fx[pushing] / fz[pushing]
    assert np.abs(lean[pushing] - expected).max() < 0.005


def test_wheel_travel_metric_is_the_distance_rolled_on_a_diagonal_heading():
    # Landing at 45 deg of yaw the wheels roll diagonally: the metric must measure the
    # distance along the heading (at least the points' spread along it), not per axis.
    p = planner().solve(planner().create_spec(height=0.08, lateral=0.10, yaw=0.785),
                        warm_start=False)
    rolls = wheel_rolls(p)
    extent = max(e for e, _ in rolls)
    assert extent > 0.01
    assert extent - 1e-9 <= p.metrics.max_wheel_travel <= max(q for _, q in rolls) + 1e-9


def test_point_feet_do_not_move_in_stance():
    for request in (DEFAULT, TURN):
        p = plan(request, contacts="point")
        assert p.metrics.max_wheel_travel == 0.0
        for phase, (x, y, yaw) in ((0, (0.0, 0.0, 0.0)),
                                   (2, (p.request.forward, p.request.lateral,
                                        p.request.yaw))):
            feet = p.foot_positions[p.phase_index == phase]
            assert np.ptp(feet, axis=0).max() == 0.0
            rz = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
            for i, contact in enumerate(point_robot().contacts):
                np.testing.assert_allclose(feet[0, i, :2], rz @ contact.nominal + [x, y],
                                           atol=1e-12)
        res = seed_residuals(p, robot().inertia_matrix, robot().mass)
        assert max(res.values()) < 1e-6, res


def test_mixed_wheel_and_point_foot(mixed_robot):
    # The left wheel rolls while the right point foot stays; both formulations agree.
    results = []
    for solver, formulation in (("fatrop", "condensed"), ("ipopt", "seed")):
        p = JumpPlanner(mixed_robot, config(), solver=solver, formulation=formulation,
                        build_default=False)
        families = p.prepare(p.create_spec(height=0.10)).transcription.families
        stance_knots = config().knots[0] + config().knots[2]
        assert families["rolling_force"] == stance_knots  # the wheel only
        result = p.solve(p.create_spec(height=0.08, forward=0.10), warm_start=False)
        for phase in (0, 2):
            assert np.ptp(result.foot_positions[result.phase_index == phase][:, 1],
                          axis=0).max() == 0.0
        assert result.metrics.max_wheel_travel > 0.01
        for k, i, step, _ in stance_steps(result, mixed_robot):
            assert abs(step[1]) <= 1e-7 and (i == 0 or not step.any()), (k, i, step)
        res = seed_residuals(result, mixed_robot.inertia_matrix, mixed_robot.mass)
        assert max(res.values()) < 1e-6, res
        results.append(result)
    a, b = results
    assert a.solver.cost == pytest.approx(b.solver.cost, rel=1e-6)
    assert np.abs(a.position - b.position).max() <= 1e-5


def test_constraint_families_follow_the_contact_kinds():
    wheel = planner("ipopt", "seed")
    point = planner("ipopt", "seed", contacts="point")
    spec = wheel.create_spec(height=0.10)
    fw = wheel.prepare(spec).transcription.families
    fp = point.prepare(spec).transcription.families
    n_push, n_flight, n_landing = config().knots
    # Two wheels: tau / r in every stance knot, a speed bound per rolling step (from the
    # initial stance through the push, and within the landing), kept in the air. No slip is
    # structural: a wheel's variable is its roll along the heading.
    assert fw["rolling_force"] == 2 * (n_push + n_landing)
    assert fw["rolling_speed"] == 2 * (n_push + n_landing - 1)
    assert fw["wheel_in_air"] == 2 * n_flight
    assert fw["final_wheels"] == 2
    for family in ("rolling_force", "rolling_speed", "wheel_in_air", "final_wheels"):
        assert family not in fp
    # The tilt bound on every knot, for both.
    assert fw["tilt"] == fp["tilt"] == 2 * spec.schedule.n_knots


def test_seed_and_condensed_agree_on_a_rolling_forward_jump():
    a = plan(FORWARD, "ipopt", "seed")
    b = plan(FORWARD, "fatrop", "condensed")
    assert a.solver.name == "ipopt" and b.solver.name == "fatrop"
    assert a.metrics.max_wheel_travel > 0.01
    assert a.solver.cost == pytest.approx(b.solver.cost, rel=1e-7)
    diff = {k: float(np.abs(getattr(a, k) - getattr(b, k)).max()) for k in ARRAYS}
    for k in ("position", "euler", "velocity", "omega", "foot_positions"):
        assert diff[k] <= 1e-5, diff
    assert diff["forces"] <= 1e-5 * np.abs(a.forces).max(), diff


@pytest.fixture(scope="module")
def tilt_planners():
    return {deg: JumpPlanner(robot(), config().with_(max_tilt_deg=deg), build_default=False)
            for deg in (2.0, 0.5)}


def test_tilt_bound_holds(tilt_planners):
    p = tilt_planners[2.0]
    result = p.solve(p.create_spec(height=0.08, forward=0.20), warm_start=False)
    assert np.abs(result.euler[:, 1]).max() <= np.radians(2.0) + 1e-6
    assert np.abs(result.euler[:, 0]).max() <= np.radians(2.0) + 1e-6
    assert abs(result.metrics.forward - 0.20) <= 0.01


def test_active_tilt_bound_flattens_the_plan(tilt_planners):
    # The 0.20 m forward jump pitches by about 0.55 deg when free: a 0.5 deg bound is active.
    free = plan(FORWARD)
    assert free.metrics.max_abs_pitch > np.radians(0.5) + 1e-4
    p = tilt_planners[0.5]
    result = p.solve(p.create_spec(height=0.08, forward=0.20), warm_start=False)
    assert result.metrics.max_abs_pitch == pytest.approx(np.radians(0.5), abs=1e-6)
    assert abs(result.metrics.forward - 0.20) <= 0.01
    assert abs(result.metrics.rise - 0.08) <= 0.005
    # The same motion costs more under the tighter bound.
    assert result.solver.cost > free.solver.cost
    res = seed_residuals(result, robot().inertia_matrix, robot().mass)
    assert max(res.values()) < 1e-6, res
