"""The transcriptions and solvers agree, the NLP is built once, and the xyz variant works."""

import numpy as np
import pytest
from test_planner_support import DEFAULT, TURN, config, plan, planner, robot

from srb_jump_planner.errors import ConfigError
from srb_jump_planner.planner import JumpPlanner

ARRAYS = ("position", "euler", "velocity", "omega", "acceleration", "omega_dot", "forces")


def _max_diff(a, b):
    return {k: float(np.abs(getattr(a, k) - getattr(b, k)).max()) for k in ARRAYS}


def test_seed_and_condensed_give_the_same_trajectory():
    a = plan(DEFAULT, "ipopt", "seed")
    b = plan(DEFAULT, "ipopt", "condensed")
    diff = _max_diff(a, b)
    # Positions, angles and velocities to 1e-5; forces (~100 N) relative to their size.
    for k in ("position", "euler", "velocity", "omega"):
        assert diff[k] <= 1e-5, diff
    assert diff["forces"] <= 1e-5 * np.abs(a.forces).max(), diff
    assert a.solver.cost == pytest.approx(b.solver.cost, rel=1e-7)


def test_ipopt_and_fatrop_agree():
    a = plan(DEFAULT, "ipopt", "condensed")
    b = plan(DEFAULT, "fatrop", "condensed")
    assert b.solver.name == "fatrop" and b.solver.fallback_from is None
    diff = _max_diff(a, b)
    for k in ("position", "euler", "velocity", "omega"):
        assert diff[k] <= 1e-5, diff
    assert diff["forces"] <= 1e-5 * np.abs(a.forces).max(), diff


def test_turn_agrees_between_seed_and_condensed():
    a = plan(TURN, "ipopt", "seed")
    b = plan(TURN, "fatrop", "condensed")
    diff = _max_diff(a, b)
    assert diff["position"] <= 1e-5 and diff["euler"] <= 1e-5, diff


def test_seed_decision_vector_is_24_per_knot_with_point_feet():
    # Point feet are parameters: the knot vector is exactly the seed's [Xdd, Xd, X, F].
    p = planner("ipopt", "seed", contacts="point")
    spec = p.create_spec(height=0.10)
    nlp = p.prepare(spec)
    assert nlp.n_variables == 24 * spec.schedule.n_knots
    assert nlp.transcription.layout.names == ("acc", "omega_dot", "vel", "omega", "pos",
                                              "euler", "force")


def test_seed_decision_vector_adds_the_wheel_roll():
    # How far each wheel has rolled along the heading is a decision variable of every knot.
    p = planner("ipopt", "seed")
    spec = p.create_spec(height=0.10)
    lay = p.prepare(spec).transcription.layout
    assert lay.names == ("acc", "omega_dot", "vel", "omega", "pos", "euler", "force", "wheels")
    assert lay.size == 24 + len(robot().rolling_contacts) == 26
    assert p.prepare(spec).n_variables == 26 * spec.schedule.n_knots


def test_nlp_is_built_once_and_reparameterised():
    p = planner("fatrop", "condensed")
    spec = p.create_spec(height=0.10)
    p.solve(spec)
    built = p.prepare(spec)
    # Same schedule shape, other numbers (stand height, yaw): no new NLP.
    again = p.create_spec(height=0.10, stand_height=0.20)
    assert again.schedule.shape == spec.schedule.shape
    plan2 = p.solve(again)
    assert p.prepare(again) is built
    assert plan2.solver.setup_time_s == 0.0
    assert plan2.position[0, 2] == pytest.approx(0.20)


def test_warm_start_reuses_previous_solution():
    p = planner("fatrop", "condensed")
    spec = p.create_spec(height=0.10)
    cold = p.solve(spec, warm_start=False)
    warm = p.solve(spec, warm_start=True)
    assert not cold.solver.warm_start and warm.solver.warm_start
    np.testing.assert_allclose(warm.position, cold.position, atol=1e-6)
    # A failed solve forgets the previous solution, so the next one starts cold.
    p.prepare(spec).last = None
    assert not p.solve(spec, warm_start=True).solver.warm_start


def test_repeat_times_each_cold_solve():
    p = planner("fatrop", "condensed")
    result = p.solve(p.create_spec(height=0.10), repeat=3)
    times = result.solver.solve_times_s
    assert len(times) == 3 and all(t > 0 for t in times)
    assert result.solver.solve_time_s == times[-1]


def test_plan_ids_are_unique():
    p = planner("fatrop", "condensed")
    spec = p.create_spec(height=0.10)
    assert p.solve(spec).plan_id != p.solve(spec).plan_id


def test_xyz_variant_has_no_attitude():
    p = plan(DEFAULT, "ipopt", "seed", "xyz")
    full = plan(DEFAULT, "ipopt", "seed")
    assert np.abs(p.euler).max() == 0.0 and np.abs(p.omega).max() == 0.0
    assert abs(p.metrics.rise - 0.10) < 1e-6
    # Without the moment balance the vertical motion is the same problem's translational part.
    np.testing.assert_allclose(p.position[:, 2], full.position[:, 2], atol=1e-3)
    q = planner("ipopt", "seed", "xyz")
    # [p̈, ṗ, p, F] and the two wheels' roll.
    assert q.prepare(q.create_spec(height=0.1)).transcription.layout.size == 3 * 3 + 6 + 2


def test_xyz_condensed_with_fatrop():
    p = plan(DEFAULT, "fatrop", "condensed", "xyz")
    assert p.solver.success and abs(p.metrics.rise - 0.10) < 1e-6


def test_fatrop_with_seed_formulation_is_rejected():
    with pytest.raises(ConfigError) as err:
        JumpPlanner(robot(), config(), solver="fatrop", formulation="seed", build_default=False)
    assert err.value.field == "solver" and "condensed" in str(err.value)


def test_unknown_solver_is_rejected():
    with pytest.raises(ConfigError, match="solver.*ipopt, fatrop"):
        JumpPlanner(robot(), config(), solver="snopt", build_default=False)


def test_any_number_of_contacts_quadruped(tmp_path):
    import yaml
    from test_planner_support import seed_residuals

    from srb_jump_planner.resources import robot_path
    from srb_jump_planner.robot import load_robot

    # a planning-only description (no MJCF): mass and inertia typed in
    data = yaml.safe_load(robot_path("wheel_biped").read_text())
    data.pop("model")
    data.update(name="point_quadruped", mass=12.0, gravity=[0.0, 0.0, -9.81],
                inertia=[[0.12, 0, 0], [0, 0.08, 0], [0, 0, 0.11]], wheel_radius=0.06,
                wheel_torque_limit=5.0)
    data["contacts"] = [
        {"name": name, "nominal": [x, y],
         "reach": [[x - 0.08, x + 0.08], [y - 0.05, y + 0.05], [-0.30, -0.12]]}
        for name, x, y in (("lf", 0.2, 0.12), ("rf", 0.2, -0.12), ("lh", -0.2, 0.12),
                           ("rh", -0.2, -0.12))]
    data["max_normal_force"] = 75.0
    path = tmp_path / "quad.yaml"
    path.write_text(yaml.safe_dump(data))
    quad = load_robot(str(path))
    p = JumpPlanner(quad, config(), build_default=False)
    result = p.solve(p.create_spec(height=0.08, yaw=0.3))
    assert result.forces.shape == (result.n_knots, 4, 3)
    assert abs(result.metrics.rise - 0.08) < 1e-6
    assert abs(result.euler[-1, 2] - 0.3) < 1e-6
    res = seed_residuals(result, quad.inertia_matrix, quad.mass)
    assert max(res.values()) < 1e-6, res


def test_cost_weights_per_request():
    p = planner("fatrop", "condensed")
    base = p.create_spec(height=0.10)
    soft = p.create_spec(height=0.10, weights=p.config.weights.with_(force=(1e-2, 1e-2, 1e-2)))
    assert soft.schedule.shape == base.schedule.shape and soft.weights.force == (1e-2, 1e-2, 1e-2)
    a, b = p.solve(base), p.solve(soft)
    # Weights are constants of a built NLP: other weights, other NLP; the same ones, reused.
    assert p.prepare(soft) is not p.prepare(base)
    assert p.prepare(p.create_spec(height=0.10, weights=soft.weights)) is p.prepare(soft)
    # A heavier force penalty lowers the peak force of the same jump.
    assert b.metrics.peak_force < a.metrics.peak_force - 1.0
    assert abs(b.metrics.rise - 0.10) < 1e-6


def test_weights_as_parameters_give_the_same_plan():
    from srb_jump_planner.reference import make_schedule, reference_motion
    from srb_jump_planner.transcription import CondensedTranscription, InitialState

    p = planner("ipopt", "condensed")
    spec = p.create_spec(height=0.10)
    sched = make_schedule(robot(), spec)
    ref = reference_motion(robot(), spec, sched)
    baked = CondensedTranscription(p.model, sched.phase_index, sched.in_contact,
                                   weights=spec.weights)
    free = CondensedTranscription(p.model, sched.phase_index, sched.in_contact)
    init = InitialState(position=ref.position[0], euler=ref.euler[0], velocity=np.zeros(3),
                        omega=np.zeros(3))
    par = baked.pack_params(spec, sched, ref, init)
    w = baked.pack_guess(ref)
    import casadi as ca
    fa = ca.Function("a", [baked.w, baked.p], [baked.cost])
    fb = ca.Function("b", [free.w, free.p], [free.cost])
    assert float(fa(w, par)) == pytest.approx(float(fb(w, par)), rel=1e-12)


def test_ipopt_past_the_time_limit_is_a_timeout():
    from srb_jump_planner.planner import SolverError

    cfg = config().with_(time_limit_s=1e-3, fallback_solver=None)
    p = JumpPlanner(robot(), cfg, solver="ipopt", formulation="condensed", build_default=False)
    with pytest.raises(SolverError) as err:
        p.solve(p.create_spec(height=0.10))
    assert err.value.timeout is True and err.value.status == "Maximum_WallTime_Exceeded"
    assert "time limit 0.001 s" in str(err.value)


def test_fatrop_failing_past_the_time_limit_is_a_timeout():
    from srb_jump_planner.planner import SolverError

    # fatrop has no wall-clock option: stopped by its iteration limit after the time limit.
    cfg = config().with_(time_limit_s=1e-3, fallback_solver=None, fatrop_max_iter=2)
    p = JumpPlanner(robot(), cfg, solver="fatrop", formulation="condensed", build_default=False)
    with pytest.raises(SolverError) as err:
        p.solve(p.create_spec(height=0.10))
    assert err.value.timeout is True and 0 < err.value.iterations <= 3
    assert "time limit 0.001 s" in str(err.value)


def test_fatrop_failing_within_the_time_limit_is_not_a_timeout():
    from srb_jump_planner.planner import SolverError

    cfg = config().with_(fallback_solver=None, fatrop_max_iter=2)
    p = JumpPlanner(robot(), cfg, solver="fatrop", formulation="condensed", build_default=False)
    with pytest.raises(SolverError) as err:
        p.solve(p.create_spec(height=0.10))
    assert err.value.timeout is False and "time limit" not in str(err.value)


def test_fallback_without_time_left_is_a_timeout():
    from srb_jump_planner.planner import SolverError

    # fatrop fails after the whole request's time is spent: the fallback is not started.
    cfg = config().with_(time_limit_s=1e-4, fatrop_max_iter=2)
    assert cfg.fallback_solver == "ipopt"
    p = JumpPlanner(robot(), cfg, solver="fatrop", formulation="condensed", build_default=False)
    with pytest.raises(SolverError) as err:
        p.solve(p.create_spec(height=0.10))
    assert err.value.timeout is True
    assert str(err.value).startswith("fatrop did not solve") and "ipopt" not in str(err.value)
    assert "time limit 0.0001 s" in str(err.value)


def test_fallback_with_time_left_solves_and_is_reported():
    cfg = config().with_(fatrop_max_iter=2)
    p = JumpPlanner(robot(), cfg, solver="fatrop", formulation="condensed", build_default=False)
    result = p.solve(p.create_spec(height=0.10))
    info = result.solver
    assert info.success and info.name == "ipopt" and info.fallback_from == "fatrop"
    assert info.time_limit_s == cfg.time_limit_s and info.solve_time_s < cfg.time_limit_s
    # The same plan as fatrop's own (the same NLP).
    np.testing.assert_allclose(result.position, plan(DEFAULT).position, atol=1e-6)


def test_success_close_to_the_time_limit_is_a_success():
    spec = planner().create_spec(height=0.08, forward=0.20)
    measured = max(planner().solve(spec, warm_start=False).solver.solve_time_s
                   for _ in range(3))
    limit = 1.5 * measured
    p = JumpPlanner(robot(), config().with_(time_limit_s=limit), build_default=False)
    for _ in range(3):
        result = p.solve(spec, warm_start=False)
        assert result.solver.success and result.solver.time_limit_s == limit
        assert result.solver.fallback_from is None
