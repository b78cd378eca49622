"""Solved plans satisfy every constraint family and meet the requested motion."""

import numpy as np
import pytest
from test_planner_support import (
    DEFAULT,
    FORWARD,
    LOW_STAND,
    TURN,
    config,
    heading,
    plan,
    robot,
    rot_zyx,
    stance_steps,
    wheel_rolls,
)

from srb_jump_planner.schedule import Phase

TOL = 1e-6

CASES = {"vertical": DEFAULT, "forward": FORWARD, "turn": TURN, "low_stand": LOW_STAND}


@pytest.fixture(params=sorted(CASES), scope="module")
def solved(request):
    return plan(CASES[request.param])


def test_zero_force_in_flight_and_contact_schedule(solved):
    flight = solved.phase_index == 1
    assert flight.any() and not solved.in_contact[flight].any()
    assert solved.in_contact[~flight].all()
    assert np.abs(solved.forces[flight]).max() < 1e-9
    names = [ph.name for ph in solved.phases]
    assert names == ["push", "flight", "landing"]
    # Phases are contiguous and cover the horizon.
    assert solved.phases[0].t_start == 0.0
    assert solved.phases[-1].t_end == pytest.approx(solved.t[-1])


def test_unilateral_normal_force_with_upper_bound(solved):
    fz = solved.forces[..., 2][solved.in_contact]
    assert fz.min() >= -TOL
    assert fz.max() <= robot().max_normal_force + TOL


def test_friction_pyramid(solved):
    mu = robot().friction
    f = solved.forces[solved.in_contact]
    assert (np.abs(f[:, 0]) <= mu * f[:, 2] + TOL).all()
    assert (np.abs(f[:, 1]) <= mu * f[:, 2] + TOL).all()


def test_wheel_rolling_force_limit(solved):
    # Only wheels have the torque limit tau / r along their rolling direction.
    wheels = robot().rolling_contacts
    assert wheels == (0, 1)
    for k in range(1, solved.n_knots + 1):
        for i in wheels:
            if solved.in_contact[k - 1, i]:
                along = heading(solved, k) @ solved.forces[k - 1, i, :2]
                assert abs(along) <= robot().max_rolling_force + TOL, (k, i, along)


def test_reach_box_in_stance(solved):
    for k in range(solved.n_knots):
        rot = rot_zyx(solved.euler[k + 1])
        for i, contact in enumerate(robot().contacts):
            if solved.in_contact[k, i]:
                rel = rot.T @ (solved.foot_positions[k, i] - solved.position[k + 1])
                assert (rel >= contact.reach_lower - TOL).all(), (k, i, rel)
                assert (rel <= contact.reach_upper + TOL).all(), (k, i, rel)


def test_wheels_roll_on_the_ground_along_the_heading(solved):
    feet = solved.foot_positions
    assert feet.shape == (solved.n_knots, solved.n_contacts, 3)
    assert np.abs(feet[..., 2]).max() == 0.0
    steps = stance_steps(solved)
    assert len(steps) == solved.n_contacts * (int(solved.in_contact.all(axis=1).sum()) - 1)
    for k, i, step, dt in steps:
        h = heading(solved, k)
        # No sideways slip: the step is along the heading; its speed within the wheel limit.
        assert abs(h[0] * step[1] - h[1] * step[0]) <= 1e-7, (k, i, step)
        assert abs(h @ step[:2]) / dt <= robot().max_rolling_speed + 1e-6, (k, i, step)
    # In flight the plan reports the touchdown points, where the landing starts.
    flight = np.flatnonzero(solved.phase_index == 1)
    np.testing.assert_array_equal(feet[flight], np.broadcast_to(feet[flight[-1] + 1],
                                                                feet[flight].shape))


def test_wheels_end_at_the_goal_stance(solved):
    req = solved.request
    yaw = req.yaw
    rz = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    for i, contact in enumerate(robot().contacts):
        goal = rz @ np.asarray(contact.nominal) + [req.forward, req.lateral]
        np.testing.assert_allclose(solved.foot_positions[-1, i, :2], goal, atol=1e-7)


def test_boundary_states(solved):
    req = solved.request
    np.testing.assert_allclose(solved.position[0], [0, 0, req.stand_height], atol=1e-12)
    np.testing.assert_allclose(solved.euler[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(solved.velocity[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(solved.omega[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(solved.position[-1], [req.forward, req.lateral,
                                                     req.stand_height], atol=1e-7)
    np.testing.assert_allclose(solved.euler[-1], [0, 0, req.yaw], atol=1e-7)
    np.testing.assert_allclose(solved.velocity[-1], 0.0, atol=1e-7)
    np.testing.assert_allclose(solved.omega[-1], 0.0, atol=1e-7)
    np.testing.assert_allclose(solved.acceleration[-1], 0.0, atol=1e-6)
    # At rest the stance forces carry the weight.
    assert solved.forces[-1, :, 2].sum() == pytest.approx(robot().mass * robot().g, rel=1e-6)


def test_requested_motion_is_met(solved):
    req, m = solved.request, solved.metrics
    # The requested height is the apex rise of the CoM above its start (stand) height.
    assert abs(m.rise - req.height) <= 0.005
    assert m.apex_height == pytest.approx(req.stand_height + req.height, abs=1e-6)
    assert abs(m.forward - req.forward) <= 0.01
    assert abs(m.lateral - req.lateral) <= 0.01
    assert abs(m.yaw - req.yaw) <= 0.02
    # The rise is visible in the knots, not only in the take-off velocity.
    z = solved.position[:, 2]
    assert z[0] == pytest.approx(req.stand_height, abs=1e-12)
    assert abs(z.max() - z[0] - req.height) <= 0.005


def test_takeoff_state_splits_the_height(solved):
    # Take-off at the spec's height; the flight rise v^2 / 2g carries the CoM the rest.
    req, m = solved.request, solved.metrics
    takeoff_z = solved.position[solved.takeoff.knot, 2]
    assert takeoff_z == pytest.approx(req.takeoff_height, abs=1e-7)
    assert m.takeoff_height == pytest.approx(takeoff_z, abs=1e-12)
    assert m.flight_rise == pytest.approx(req.flight_rise, abs=1e-6)
    assert req.takeoff_height - req.stand_height + req.flight_rise == pytest.approx(
        req.height, abs=1e-12)
    assert takeoff_z > req.stand_height and m.flight_rise >= req.height / 2 - 1e-6
    # Take-off inside the legs' reach, short of full extension.
    assert takeoff_z < robot().leg_extension


def test_knot_times_follow_the_phase_steps(solved):
    req, t = solved.request, solved.t
    assert t[0] == 0.0 and len(t) == solved.n_knots + 1
    durations = req.schedule.durations
    k0 = 0
    for index, (ph, knots, duration) in enumerate(zip(solved.phases, config().knots,
                                                      durations)):
        # Fixed knot counts from the config; each phase's step is its duration over them.
        assert ph.knots == knots == int(np.count_nonzero(solved.phase_index == index))
        assert ph.dt == pytest.approx(duration / knots, rel=1e-12)
        np.testing.assert_allclose(np.diff(t[k0:k0 + knots + 1]), ph.dt, rtol=1e-12)
        assert ph.t_start == pytest.approx(t[k0], abs=1e-12)
        assert ph.t_end == pytest.approx(t[k0 + knots], abs=1e-12)
        assert ph.t_end - ph.t_start == pytest.approx(duration, rel=1e-12)
        k0 += knots
    assert k0 == solved.n_knots
    assert solved.dt == solved.phases[1].dt
    # Flight without a given duration is the ballistic time of the flight rise.
    g = robot().g
    assert req.schedule.duration(Phase.FLIGHT) == pytest.approx(2 * np.sqrt(2 * req.flight_rise
                                                                            / g))


def test_attitude_within_the_tilt_bound(solved):
    bound = np.radians(config().max_tilt_deg)
    assert np.abs(solved.euler[:, :2]).max() <= bound + 1e-6
    assert solved.metrics.max_abs_roll == pytest.approx(np.abs(solved.euler[:, 0]).max())
    assert solved.metrics.max_abs_pitch == pytest.approx(np.abs(solved.euler[:, 1]).max())


def test_force_step_and_wheel_travel_metrics(solved):
    # Largest knot-to-knot change of a force component within a stance phase.
    steps = [np.abs(solved.forces[k] - solved.forces[k - 1]).max()
             for k in range(1, solved.n_knots)
             if solved.phase_index[k] == solved.phase_index[k - 1] != 1]
    assert solved.metrics.max_force_step == pytest.approx(max(steps), rel=1e-12)
    # Largest distance a wheel rolls within one stance phase: at least the spread of its
    # points along the heading, at most the length of its path.
    rolls = wheel_rolls(solved)
    travel = solved.metrics.max_wheel_travel
    assert max(extent for extent, _ in rolls) - 1e-12 <= travel
    assert travel <= max(path for _, path in rolls) + 1e-12
