"""Jumps in the MuJoCo simulation meet the product's floors; plans are validated on arm.

Plans come from the real planner when it is importable (about a second per plan), otherwise
from the analytic reference plan of the same format.
"""

import copy
import functools
import json

import numpy as np
import pytest
from reference_plan import planner_or_reference_plan, reference_plan

from sim_bridge.result import JumpResult, load_result
from sim_bridge.runner import run_jump
from sim_bridge.simulation import Mode, Simulation
from srb_jump_planner.schedule import Phase

RESULT_FIELDS = ("plan_id", "success", "fell", "planned_apex", "achieved_apex", "apex_error",
                 "landing_error", "yaw_error", "max_abs_pitch", "max_abs_roll", "tracking_rms",
                 "settled", "sim_time_s", "wall_time_s", "real_time_factor", "control_rate_hz",
                 "qp_solve_us_median")


@functools.lru_cache(maxsize=None)
def _plan(height=0.10, forward=0.0, yaw=0.0):
    plan, _source = planner_or_reference_plan(height=height, forward=forward, yaw=yaw)
    return json.dumps(plan)


def plan(**kw):
    return json.loads(_plan(**kw))


@pytest.fixture(scope="module")
def vertical():
    return run_jump(plan(height=0.10), settle_time=0.5)


def test_vertical_jump_meets_the_floors(vertical):
    r = vertical
    assert isinstance(r, JumpResult) and r.format == "srb_jump_result/1"
    assert not r.fell
    assert r.success and r.settled
    assert r.settle_time_s <= 2.0
    assert abs(r.achieved_apex - r.planned_apex) <= 0.15 * r.planned_apex
    assert r.apex_error == pytest.approx(r.achieved_apex - r.planned_apex)
    assert abs(r.apex_error_rel) <= 0.15
    # The floor is on the apex; the flight part of it is a few cm and may differ by ~1 cm.
    assert r.achieved_flight_rise == pytest.approx(r.planned_flight_rise, abs=0.015)
    assert r.max_abs_pitch < np.radians(20.0)
    assert r.landing_error < 0.05
    assert r.tracking_rms < 0.03
    # real flight: the robot left the ground for about the planned time
    assert r.flight_time_s == pytest.approx(r.planned_flight_time_s, abs=0.06)
    # 1 kHz control with the QP solved every push tick
    assert r.control_rate_hz == pytest.approx(1000.0)
    push = r.plan.phase_end(Phase.PUSH)
    assert r.qp_solves >= int(0.95 * push * 1000)
    assert r.qp_solve_us_median > 0


def test_result_json_has_the_contract_fields(vertical, tmp_path):
    from sim_bridge.runner import write_result

    path = tmp_path / "r.json"
    write_result(vertical, path)
    data = json.loads(path.read_text())
    for key in RESULT_FIELDS:
        assert key in data, key
    assert data["format"] == "srb_jump_result/1"
    assert isinstance(data["success"], bool) and isinstance(data["settled"], bool)
    assert data["sim_time_s"] > 2.0 and data["wall_time_s"] > 0
    assert data["real_time_factor"] == pytest.approx(data["sim_time_s"] / data["wall_time_s"])
    # The file reads back into the same result; its log and plan are not in it.
    assert "log" not in data and "plan" not in data and "_log" not in data
    back = load_result(path)
    assert back.with_(tracking_rms=None) == vertical.with_(tracking_rms=None)
    assert back.planned_apex == vertical.planned_apex == vertical.plan.metrics.rise


def test_forward_jump_lands_within_5_cm_and_settles():
    r = run_jump(plan(height=0.10, forward=0.18), settle_time=0.5, keep_log=False)
    assert not r.fell
    assert r.settled
    assert r.landing_error < 0.05
    assert r.achieved_landing[0] > 0.08  # it really went forward


def test_turn_jump_reaches_the_planned_heading():
    r = run_jump(plan(height=0.10, yaw=np.pi / 2), settle_time=0.3, keep_log=False)
    assert r.success
    assert r.planned_yaw == pytest.approx(np.pi / 2, abs=1e-3)
    assert abs(r.yaw_error_touchdown) < np.radians(15.0)  # turned in the air
    assert abs(r.yaw_error) < np.radians(15.0)
    assert r.achieved_yaw == pytest.approx(r.planned_yaw + r.yaw_error, abs=1e-9)


def test_node_style_driving_arm_trigger_and_result_callback():
    p = plan(height=0.10)
    sim = Simulation(stand_height=p["stand_height"])
    solver = sim.qp.solver  # built once, re-parameterised every tick
    got = []
    sim.on_result = got.append
    sim.step_for(0.3)
    assert sim.trigger() is False
    sim.arm(p)
    assert sim.mode == Mode.ARMED
    sim.step_for(0.3)
    assert sim.trigger() is True
    assert sim.mode == Mode.PUSH
    seen = set()
    for _ in range(4000):
        sim.step()
        seen.add(sim.mode)
        if got:
            break
    assert {Mode.PUSH, Mode.FLIGHT, Mode.LANDING} <= seen
    assert len(got) == 1 and sim.results[0] is got[0]
    assert got[0].success
    assert sim.mode == Mode.STANDING
    assert sim.qp.solver is solver and got[0].qp_solves > 100


def _bad(mutate):
    p = copy.deepcopy(reference_plan(0.10))
    mutate(p)
    return p


@pytest.mark.parametrize("mutate, word", [
    (lambda p: p.update(format="other/1"), "format"),
    (lambda p: p["robot"].update(name="quadruped"), "robot"),
    (lambda p: p["robot"].update(mass=20.0), "mass"),
    (lambda p: p["robot"].update(contact_names=["a", "b"]), "contact_names"),
    (lambda p: p["forces"].pop(), "forces"),
    (lambda p: p["position"][3].__setitem__(2, float("nan")), "position"),
    (lambda p: p.update(stand_height=0.5), "stand_height"),
    (lambda p: p.pop("phase_index"), "phase_index"),
    (lambda p: p.update(t=list(reversed(p["t"]))), r"t\[0\]"),
])
def test_bad_plans_are_rejected_with_the_reason(mutate, word):
    sim = Simulation()
    with pytest.raises(ValueError, match=word):
        sim.arm(_bad(mutate))
    assert sim.mode == Mode.STANDING


@pytest.fixture(scope="module")
def front_plan():
    """The README's front jump, 0.20 m forward at 0.08 m height, from the real planner."""
    from srb_jump_planner.planner import JumpPlanner
    from srb_jump_planner.planner_config import load_planner_config
    from srb_jump_planner.robot import load_robot

    planner = JumpPlanner(load_robot(), load_planner_config())
    return planner.solve(planner.create_spec(height=0.08, forward=0.20))


def test_front_jump_lands_on_the_planned_point_upright(front_plan):
    r = run_jump(front_plan, settle_time=0.5, keep_log=False)
    assert r.success and not r.fell
    assert abs(r.apex_error_rel) <= 0.05
    assert r.landing_error <= 0.02
    assert r.final_position_error <= 0.02
    assert r.max_abs_pitch <= np.radians(15.0)
    assert r.settle_time_s <= 2.0
    assert r.achieved_landing[0] > 0.10  # touched down well forward of the start


def test_wheels_roll_with_the_planned_contact_points_during_the_push(front_plan):
    sim = Simulation(stand_height=front_plan.stand_height)
    sim.arm(front_plan)
    sim.step_for(0.5)
    assert sim.trigger()
    start = sim.contact_points()[:, 0]
    errors, travel = [], []
    while True:
        sim.step()
        if sim.mode != Mode.PUSH:
            break
        ref = sim.jump.reference(sim.time - sim.jump.t0)
        wheels = sim.contact_points()
        errors.append(np.abs(wheels[:, 0] - ref.feet[:, 0]).max())
        travel.append(np.abs(wheels[:, 0] - start).max())
        assert np.abs(wheels[:, 2]).max() < 0.005  # on the ground
    planned = front_plan.foot_positions[:18, :, 0]
    assert np.ptp(planned) > 0.04  # the plan rolls the wheels back, then under the body
    assert max(travel) > 0.03
    assert max(errors) < 0.02


@functools.lru_cache(maxsize=None)
def _held_force_plan(height, forward):
    from srb_jump_planner.planner import JumpPlanner
    from srb_jump_planner.planner_config import load_planner_config
    from srb_jump_planner.robot import load_robot
    planner = JumpPlanner(load_robot("wheel_biped"), load_planner_config(),
                          formulation="kinodynamic", build_default=False)
    return planner.solve(planner.create_spec(height=height, forward=forward))


def test_a_held_force_push_ends_on_the_planned_apex():
    """A held-force plan's push ends where the measured CoM's apex reaches the plan's.

    A kinodynamic (zero-order-hold) plan of a high long jump, released up to
    push.apex_release_window past take-off. At the take-off knot alone the legs' own dynamics
    leave it about 6 % short.
    """
    from sim_bridge.config import load_sim_config
    plan = _held_force_plan(0.25, 0.30)
    assert plan.integration == "zero_order_hold"
    on_apex = run_jump(plan, settle_time=0.5)
    at_knot = run_jump(plan, settle_time=0.5,
                       config=load_sim_config().with_("push", apex_release_window=0.0))
    assert not on_apex.fell and not at_knot.fell
    assert abs(on_apex.apex_error_rel) <= 0.05, on_apex.apex_error_rel
    assert at_knot.apex_error_rel < -0.05, at_knot.apex_error_rel
    # A low backward jump overshoots if pushed to its take-off knot; it is released early.
    low_back = run_jump(_held_force_plan(0.05, -0.25), settle_time=0.5)
    assert not low_back.fell and abs(low_back.apex_error) <= 0.005, low_back.apex_error
