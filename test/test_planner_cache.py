"""Built NLPs are reused per schedule shape and bounded in number (least recently used go)."""

from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot


def test_cache_reuses_shapes_and_drops_the_least_recently_used():
    robot = load_robot("wheel_biped")
    config = load_planner_config().with_(max_built_nlps=2)
    planner = JumpPlanner(robot, config)
    default = planner.default_spec()
    low, high = planner.create_spec(height=0.05), planner.create_spec(height=0.15)
    assert len({default.shape, low.shape, high.shape}) == 3
    assert planner.built_shapes == (default.shape,)

    first = planner.solve(low)
    assert first.solver["setup_time_s"] > 0  # built for this request
    again = planner.solve(low)
    assert again.solver["setup_time_s"] == 0.0  # reused, not rebuilt
    assert set(planner.built_shapes) == {default.shape, low.shape}

    planner.solve(high)  # the default shape is the least recently used: dropped
    assert set(planner.built_shapes) == {low.shape, high.shape}
    plan = planner.solve(default)
    assert plan.solver["setup_time_s"] > 0 and plan.metrics["rise"] > 0.099
    assert set(planner.built_shapes) == {high.shape, default.shape}
