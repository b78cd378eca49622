"""Solved plans obey the seed's Eqs (1)-(7) and fly ballistically.

The equations are checked by an independent numpy model written here.
"""

import dataclasses

import numpy as np
import pytest
from test_planner_support import (
    DEFAULT,
    FORWARD,
    TURN,
    euler_rates,
    plan,
    robot,
    rot_zyx,
    seed_residuals,
)

from srb_jump_planner.dynamics import SrbModel


@pytest.mark.parametrize("request_", [DEFAULT, FORWARD, TURN], ids=["vertical", "forward",
                                                                    "turn"])
def test_plans_satisfy_seed_equations(request_):
    p = plan(request_)
    res = seed_residuals(p, robot().inertia_matrix, robot().mass)
    # Eq 2 is in N m with forces of ~100 N; the others are in m, m/s, rad, rad/s.
    assert res["eq2"] < 1e-6, res
    for name in ("eq1", "eq3", "eq4", "eq5_7", "eq6"):
        assert res[name] < 1e-7, (name, res)


@pytest.mark.parametrize("request_", [DEFAULT, FORWARD], ids=["vertical", "forward"])
def test_seed_formulation_satisfies_seed_equations(request_):
    p = plan(request_, "ipopt", "seed")
    res = seed_residuals(p, robot().inertia_matrix, robot().mass)
    assert max(res.values()) < 1e-6, res


def test_moment_balance_uses_the_rolling_contact_points():
    # The wheels of a forward jump roll, so Eq 2 holds only with the per-knot contact points:
    # holding them at the first push knot's and the last landing knot's points leaves a moment
    # residual.
    p = plan(FORWARD)
    fixed = p.foot_positions.copy()
    for phase, knot in ((0, 0), (2, -1)):
        sel = p.phase_index == phase
        fixed[sel] = p.foot_positions[knot]
    assert np.abs(fixed - p.foot_positions).max() > 0.01
    moved = dataclasses.replace(p, foot_positions=fixed)
    assert seed_residuals(p, robot().inertia_matrix, robot().mass)["eq2"] < 1e-6
    assert seed_residuals(moved, robot().inertia_matrix, robot().mass)["eq2"] > 1e-2


def test_casadi_residual_matches_numpy_on_random_point():
    rng = np.random.default_rng(3)
    model = SrbModel(robot())
    args = [rng.normal(size=n) for n in (3, 3, 3, 3, 3, 3, 6, 3, 3, 3, 3, 6)] + [0.01]
    (acc, wd, vel, w, pos, eul, force, vel_p, w_p, pos_p, eul_p, feet, dt) = args
    r = np.array(model.residual(*args)).ravel()

    # Compare the residual vector block by block with the reference's definitions.
    iw = rot_zyx(eul_p) @ robot().inertia_matrix @ rot_zyx(eul_p).T
    moment = sum(np.cross(feet[3 * i:3 * i + 3] - pos, force[3 * i:3 * i + 3]) for i in range(2))
    expected = np.concatenate([
        acc - (force.reshape(2, 3).sum(0) / robot().mass + robot().gravity_vector),
        iw @ wd + np.cross(w_p, iw @ w_p) - moment,
        vel - vel_p - dt * acc, w - w_p - dt * wd, pos - pos_p - dt * vel,
        eul - eul_p - dt * euler_rates(eul, w)])
    np.testing.assert_allclose(r, expected, atol=1e-9)


@pytest.mark.parametrize("request_", [DEFAULT, FORWARD], ids=["vertical", "forward"])
def test_flight_is_ballistic(request_):
    p = plan(request_)
    g = robot().g
    flight = np.flatnonzero(p.phase_index == 1) + 1          # knot numbers in flight
    k_to = flight[0] - 1
    t_to, p_to = p.t[k_to], p.position[k_to]
    v_to = np.asarray(p.takeoff.velocity)
    # Knots in flight lie on the parabola leaving the take-off state.
    for k in list(flight):
        tau = p.t[k] - t_to
        expected = p_to + v_to * tau + 0.5 * p.gravity * tau**2
        np.testing.assert_allclose(p.position[k], expected, atol=1e-7)
    assert np.allclose(p.forces[flight - 1], 0.0, atol=1e-9)
    # Apex v^2 / 2g and flight time 2 v / g from the take-off state.
    vz = v_to[2]
    assert p.metrics.flight_rise == pytest.approx(vz**2 / (2 * g), abs=1e-9)
    t_apex = vz / g
    apex_analytic = p_to[2] + vz**2 / (2 * g)
    assert p.metrics.apex_height == pytest.approx(apex_analytic, abs=1e-9)
    # The requested height is the apex over the start height, not over the take-off.
    assert p.metrics.rise == pytest.approx(apex_analytic - p.position[0, 2], abs=1e-9)
    assert apex_analytic == pytest.approx(p.stand_height + p.request.height, abs=1e-6)
    # The flight knots are evenly spaced by the flight step, and the plan's dt is that step.
    np.testing.assert_allclose(np.diff(p.t[k_to:flight[-1] + 1]), p.dt, rtol=1e-12)
    assert p.dt == pytest.approx(p.request.schedule.durations[1] / len(flight), rel=1e-12)
    # The sampled maximum is within the curvature of one knot of the analytic apex.
    assert apex_analytic - p.position[:, 2].max() <= g * p.dt**2 / 8 + 1e-9
    assert p.t[flight[-1]] - t_to == pytest.approx(2 * vz / g, abs=1e-6)
    assert abs(p.t[k_to] + t_apex - p.t[np.argmax(p.position[:, 2])]) <= p.dt / 2 + 1e-9
