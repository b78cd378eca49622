"""The quadruped in the real simulator: it stands, and its planned pronks land where planned.

Floors of a nominal jump: vertical 0.15 m apex within 5 %; forward 0.30 m touchdown within
3 cm of the plan's; a 90 deg turn within 5 deg; |pitch| and |roll| at most 10 deg; settled
within 1 s of touchdown. Besides the results, the physics behind them: the legs deliver the
push forces the QP asks for, and the feet reach the plan's touchdown posture in the air.
"""

import numpy as np
import pytest

from sim_bridge.runner import run_jump
from sim_bridge.simulation import Mode, Simulation
from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot
from srb_jump_planner.rotation import rotation_zyx

ROBOT = "quadruped"
TEN_DEG = np.radians(10.0)


@pytest.fixture(scope="module")
def planner():
    return JumpPlanner(load_robot(ROBOT), load_planner_config())


@pytest.fixture(scope="module")
def jump(planner):
    """A function of a request (and perturbation) that plans and simulates it, once each."""
    done = {}

    def run(perturb=None, **request):
        key = (perturb, tuple(sorted(request.items())))
        if key not in done:
            plan = planner.solve(planner.create_spec(**request))
            done[key] = run_jump(plan, perturb=perturb, keep_log=False, settle_time=0.5)
        return done[key]
    return run


def assert_upright_and_settled(result):
    assert result.success, result.failed
    assert result.max_abs_pitch <= TEN_DEG and result.max_abs_roll <= TEN_DEG
    assert result.settle_time_s <= 1.0


@pytest.mark.parametrize("height", [0.22, 0.27, 0.30])
def test_stands_level_at_its_height_with_sensor_noise(height):
    sim = Simulation(robot=ROBOT, stand_height=height, perturb="tilt=0.03,noise=1.0,seed=2")
    sim.step_for(1.5)
    com = []
    for _ in range(500):
        sim.step()
        com.append(sim.truth.com.copy())
    com = np.array(com)
    ground = sim.contact_points()[:, 2].mean()
    assert sim.mode == Mode.STANDING
    assert abs(com[:, 2].mean() - ground - height) < 0.003
    assert np.abs(com[:, :2]).max() < 0.005          # stays over the start (the origin)
    assert np.abs(sim.truth.euler[:2]).max() < np.radians(0.5)


def test_vertical_jump_reaches_the_planned_apex(jump):
    r = jump(height=0.15)
    assert abs(r.apex_error_rel) <= 0.05, r.apex_error_rel
    assert_upright_and_settled(r)


def test_forward_jump_touches_down_where_planned(jump):
    r = jump(height=0.10, forward=0.30)
    assert r.landing_error <= 0.03
    assert r.final_position_error <= 0.03
    assert_upright_and_settled(r)


def test_turn_jump_ends_on_the_planned_heading(jump):
    r = jump(height=0.10, yaw=np.pi / 2)
    assert abs(r.yaw_error) <= np.radians(5.0)
    assert_upright_and_settled(r)


@pytest.mark.parametrize("request_", [dict(height=0.10, forward=-0.20),
                                      dict(height=0.10, lateral=0.15),
                                      dict(height=0.10, forward=0.20, yaw=np.pi / 2),
                                      dict(height=0.15, stand_height=0.22),
                                      dict(height=0.10, forward=0.30, stand_height=0.30)],
                         ids=["backward", "lateral", "turn+forward", "low stand", "high stand"])
def test_other_jumps_land_upright(jump, request_):
    r = jump(**request_)
    assert r.landing_error <= 0.03
    assert abs(r.yaw_error) <= np.radians(5.0)
    assert_upright_and_settled(r)


def test_a_heavier_robot_on_slippery_ground_still_lands(jump):
    r = jump(height=0.10, forward=0.30, perturb="mass=1.1,friction=0.6,tilt=0.03,noise=1.0,seed=4")
    assert_upright_and_settled(r)


def test_legs_deliver_the_push_forces_and_reach_the_touchdown_posture(planner):
    """Push: the ground reaction is the QP's forces; touchdown: the feet are planned.

    The legs carry their own inertia in the push; in the air they swing to the posture that
    puts the feet where the plan touches down, relative to the CoM.
    """
    plan = planner.solve(planner.create_spec(height=0.15))
    sim = Simulation(robot=ROBOT, stand_height=plan.stand_height)
    sim.arm(plan)
    sim.step_for(0.5)
    assert sim.trigger()
    j = sim.jump
    errors = []
    while sim.mode == Mode.PUSH:
        sim.step()
        measured = sum(f[2] for f in sim.contact_forces().values())
        commanded = sim.last_forces[:, 2].sum()
        if sim.mode == Mode.PUSH:
            errors.append(abs(measured - commanded) / commanded)
    assert np.median(errors) < 0.01 and np.percentile(errors, 90) < 0.05
    while sim.mode == Mode.FLIGHT:
        feet, com, euler = sim.contact_points(), sim.truth.com.copy(), sim.truth.euler.copy()
        sim.step()
    ref = j.reference(j.t_td_plan)
    planned = (ref.feet - ref.p) @ rotation_zyx(ref.euler)
    achieved = (feet - com) @ rotation_zyx(euler)
    assert np.abs(achieved - planned).max() < 0.01
