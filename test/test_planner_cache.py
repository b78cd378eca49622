"""One built NLP serves every request; only other cost weights build more (bounded, LRU)."""

import pytest

from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot


def test_every_request_has_the_same_shape_and_reuses_the_default_nlp():
    robot = load_robot("wheel_biped")
    config = load_planner_config()
    planner = JumpPlanner(robot, config)
    assert planner.builds == 1
    default = planner.default_spec()
    low, high = planner.create_spec(height=0.05), planner.create_spec(height=0.20)
    turn = planner.create_spec(height=0.10, yaw=0.8, stand_height=0.20)
    # Other phase durations, the same knot counts: one schedule shape for every request.
    assert low.schedule.durations[:2] != high.schedule.durations[:2]
    assert {s.schedule.shape for s in (default, low, high, turn)} == {config.knots}
    for spec in (low, high, turn, default):
        plan = planner.solve(spec)
        assert plan.solver.setup_time_s == 0.0  # built in the constructor, reused
        assert abs(plan.metrics.rise - spec.height) < 1e-6
    assert planner.builds == 1 and planner.prepare(low) is planner.prepare(high)


@pytest.mark.parametrize("formulation", ["condensed", "seed"])
def test_one_built_nlp_answers_different_requests(formulation):
    robot = load_robot("wheel_biped")
    config = load_planner_config()
    solver = "fatrop" if formulation == "condensed" else "ipopt"
    planner = JumpPlanner(robot, config, solver=solver, formulation=formulation)
    assert planner.builds == 1
    requests = [dict(height=0.08), dict(height=0.12), dict(height=0.16),
                dict(height=0.08, forward=0.20), dict(height=0.10, yaw=1.0),
                dict(height=0.10, stand_height=0.16), dict(height=0.10, stand_height=0.20)]
    for kw in requests:
        spec = planner.create_spec(**kw)
        plan = planner.solve(spec, warm_start=False)
        assert plan.solver.setup_time_s == 0.0, kw
        # Each request gets its own numbers: rise, displacement, yaw, stand, phase steps.
        assert abs(plan.metrics.rise - spec.height) < 1e-5, kw
        assert abs(plan.metrics.forward - spec.forward) < 0.01, kw
        assert abs(plan.metrics.yaw - spec.yaw) < 0.02, kw
        assert plan.position[0, 2] == pytest.approx(spec.stand_height), kw
        assert plan.t[-1] == pytest.approx(sum(spec.schedule.durations)), kw
    assert planner.builds == 1


def test_other_weights_build_once_and_the_least_recently_used_goes():
    robot = load_robot("wheel_biped")
    config = load_planner_config().with_(max_built_nlps=2)
    planner = JumpPlanner(robot, config)
    default = planner.default_spec()
    soft = planner.create_spec(height=0.10, weights=config.weights.with_(force=(1e-3,) * 3))
    stiff = planner.create_spec(height=0.10, weights=config.weights.with_(force=(1e-2,) * 3))
    assert planner.builds == 1

    first = planner.solve(soft)
    assert first.solver.setup_time_s > 0 and planner.builds == 2  # built for these weights
    again = planner.solve(planner.create_spec(height=0.12, weights=soft.weights))
    assert again.solver.setup_time_s == 0.0 and planner.builds == 2  # reused

    planner.solve(stiff)  # the default weights are the least recently used: dropped
    assert planner.builds == 3
    plan = planner.solve(default)
    assert plan.solver.setup_time_s > 0 and plan.metrics.rise > 0.099
    assert planner.builds == 4
    planner.solve(stiff)  # kept: the soft weights went instead
    assert planner.builds == 4
