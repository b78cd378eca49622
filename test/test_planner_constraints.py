"""Solved plans satisfy every constraint family and meet the requested motion."""

import numpy as np
import pytest
from test_planner_support import DEFAULT, FORWARD, LOW_STAND, TURN, plan, robot, rot_zyx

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
    names = [ph["name"] for ph in solved.phases]
    assert names == ["push", "flight", "landing"]
    # Phases are contiguous and cover the horizon.
    assert solved.phases[0]["t_start"] == 0.0
    assert solved.phases[-1]["t_end"] == pytest.approx(solved.t[-1])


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
    yaw_goal = solved.request["yaw"]
    for k in range(solved.n_knots):
        yaw = 0.0 if solved.phase_index[k] == 0 else yaw_goal
        heading = np.array([np.cos(yaw), np.sin(yaw)])
        for i in range(solved.n_contacts):
            if solved.in_contact[k, i]:
                assert abs(heading @ solved.forces[k, i, :2]) <= robot().max_rolling_force + TOL


def test_reach_box_in_stance(solved):
    for k in range(solved.n_knots):
        rot = rot_zyx(solved.euler[k + 1])
        for i, contact in enumerate(robot().contacts):
            if solved.in_contact[k, i]:
                rel = rot.T @ (solved.foot_positions[k, i] - solved.position[k + 1])
                assert (rel >= contact.reach_lower - TOL).all(), (k, i, rel)
                assert (rel <= contact.reach_upper + TOL).all(), (k, i, rel)


def test_feet_fixed_and_on_the_ground_in_stance(solved):
    feet = solved.foot_positions
    assert np.abs(feet[..., 2]).max() == 0.0
    for phase in (0, 2):
        sel = feet[solved.phase_index == phase]
        assert np.ptp(sel, axis=0).max() == 0.0


def test_boundary_states(solved):
    req = solved.request
    np.testing.assert_allclose(solved.position[0], [0, 0, req["stand_height"]], atol=1e-12)
    np.testing.assert_allclose(solved.euler[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(solved.velocity[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(solved.omega[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(solved.position[-1], [req["forward"], req["lateral"],
                                                     req["stand_height"]], atol=1e-7)
    np.testing.assert_allclose(solved.euler[-1], [0, 0, req["yaw"]], atol=1e-7)
    np.testing.assert_allclose(solved.velocity[-1], 0.0, atol=1e-7)
    np.testing.assert_allclose(solved.omega[-1], 0.0, atol=1e-7)
    np.testing.assert_allclose(solved.acceleration[-1], 0.0, atol=1e-6)
    # At rest the stance forces carry the weight.
    assert solved.forces[-1, :, 2].sum() == pytest.approx(robot().mass * robot().g, rel=1e-6)


def test_requested_motion_is_met(solved):
    req, m = solved.request, solved.metrics
    # The requested height is the apex rise of the CoM above its start (stand) height.
    assert abs(m["rise"] - req["height"]) <= 0.005
    assert m["apex_height"] == pytest.approx(req["stand_height"] + req["height"], abs=1e-6)
    assert abs(m["forward"] - req["forward"]) <= 0.01
    assert abs(m["lateral"] - req["lateral"]) <= 0.01
    assert abs(m["yaw"] - req["yaw"]) <= 0.02
    # The rise is visible in the knots, not only in the take-off velocity.
    z = solved.position[:, 2]
    assert z[0] == pytest.approx(req["stand_height"], abs=1e-12)
    assert abs(z.max() - z[0] - req["height"]) <= 0.005


def test_takeoff_state_splits_the_height(solved):
    # Take-off at the spec's height; the flight rise v^2 / 2g carries the CoM the rest.
    req, m = solved.request, solved.metrics
    takeoff_z = solved.position[solved.takeoff["knot"], 2]
    assert takeoff_z == pytest.approx(req["takeoff_height"], abs=1e-7)
    assert m["takeoff_height"] == pytest.approx(takeoff_z, abs=1e-12)
    assert m["flight_rise"] == pytest.approx(req["flight_rise"], abs=1e-6)
    assert req["takeoff_height"] - req["stand_height"] + req["flight_rise"] == pytest.approx(
        req["height"], abs=1e-12)
    assert takeoff_z > req["stand_height"] and m["flight_rise"] >= req["height"] / 2 - 1e-6
    # Take-off inside the legs' reach, short of full extension.
    assert takeoff_z < robot().leg_extension


def test_dt_at_most_10ms_and_knot_times(solved):
    assert solved.dt <= 0.010 + 1e-12
    np.testing.assert_allclose(np.diff(solved.t), solved.dt, atol=1e-12)
    assert solved.t[0] == 0.0
