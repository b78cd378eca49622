"""The kinodynamic formulation: the SRB plan plus the legs' joint angles, kinematics and torques.

Every check recomputes from the plan with the kernel (kinematics.LegKinematics, contact) or
the independent numpy reference of the seed's equations (test_planner_support).
"""

import dataclasses
import functools

import numpy as np
import pytest
from test_planner_support import seed_residuals

from srb_jump_planner import contact as ct
from srb_jump_planner.errors import ConfigError, InfeasibleError
from srb_jump_planner.kinematics import base_from_com, joint_spans, leg_kinematics
from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot
from srb_jump_planner.rotation import rotation_zyx
from srb_jump_planner.schedule import Phase

ROBOTS = ("wheel_biped", "quadruped")
REQUESTS = {"vertical": (("height", 0.10),),
            "forward": (("height", 0.20), ("forward", 0.30)),
            "turn": (("height", 0.10), ("yaw", 1.57)),
            "half_turn": (("height", 0.10), ("yaw", 3.0))}
CASES = [("wheel_biped", r) for r in REQUESTS] + [("quadruped", r) for r in
                                                    ("vertical", "forward", "turn")]


# The time limit is the service's bound on a request (tested in test_service and
# test_planner_formulations); here it only must not decide the outcome: under the parallel
# test run a solve can take three times as long as alone (a 2.3 s refusal missed the 2 s limit).
TIME_LIMIT_S = 60.0


@functools.cache
def config():
    """The shipped config with fatrop alone: a plan here is fatrop's, never the fallback's."""
    return load_planner_config().with_(solver="fatrop", fallback_solver=None,
                                       time_limit_s=TIME_LIMIT_S)


@functools.cache
def planner(name):
    return JumpPlanner(load_robot(name), config(), formulation="kinodynamic",
                       build_default=False)


@functools.cache
def solved(name, request):
    """(plan, its KnotArrays) of a request."""
    p = planner(name)
    spec = p.create_spec(**dict(REQUESTS[request]))
    plan = p.solve(spec, warm_start=False)
    return plan, p.prepare(spec).last_arrays


def stance_knots(plan, i):
    """Knots k (1..N) at which contact i is in stance."""
    return [k for k in range(1, plan.n_knots + 1) if plan.in_contact[k - 1, i]]


@pytest.mark.parametrize("name, request_", CASES)
def test_fatrop_plans_and_the_plan_obeys_the_seed_equations(name, request_):
    plan, arrays = solved(name, request_)
    assert (plan.solver.name, plan.solver.fallback_from) == ("fatrop", None)
    assert plan.solver.formulation == "kinodynamic"
    r = load_robot(name)
    res = seed_residuals(plan, r.inertia_matrix, r.mass)
    assert res["eq2"] < 1e-6, res
    assert max(v for k, v in res.items() if k != "eq2") < 1e-7, res
    # the requested jump
    assert plan.metrics.forward == pytest.approx(dict(REQUESTS[request_]).get("forward", 0.0),
                                                 abs=1e-6)
    assert plan.metrics.yaw == pytest.approx(dict(REQUESTS[request_]).get("yaw", 0.0), abs=1e-6)


@pytest.mark.parametrize("name, request_", CASES)
def test_forward_kinematics_of_the_joint_angles_gives_the_contact_points(name, request_):
    plan, arrays = solved(name, request_)
    r = load_robot(name)
    legs, base = leg_kinematics(r), base_from_com(r)
    spans = joint_spans(legs)
    assert arrays.joints.shape == (plan.n_knots + 1, spans[-1].stop)
    worst = 0.0
    for i, leg in enumerate(legs):
        for k in stance_knots(plan, i):
            rot = rotation_zyx(arrays.euler[k])
            q = arrays.joints[k, spans[i]]
            point = arrays.position[k] + rot @ leg.offset_from_com(q, rot, base)
            worst = max(worst, np.max(np.abs(point - plan.foot_positions[k - 1, i])))
    assert worst < 1e-6
    # knot 0 is the initial posture: the legs on the start stance under the CoM
    rot = rotation_zyx(arrays.euler[0])
    for i, leg in enumerate(legs):
        point = arrays.position[0] + rot @ leg.offset_from_com(arrays.joints[0, spans[i]], rot,
                                                               base)
        nominal = r.contacts[i].nominal
        assert point == pytest.approx([nominal[0], nominal[1], 0.0], abs=1e-6)


def worst_torque_ratio(plan, joints, robot):
    """Largest |τ_j| / limit_j over the stance knots, τ = Jᵀf of the plan's forces.

    joints: (N+1, J_legs) leg angles in leg order (the NLP's KnotArrays.joints).
    """
    legs = leg_kinematics(robot)
    spans = joint_spans(legs)
    worst = 0.0
    for i, leg in enumerate(legs):
        for k in stance_knots(plan, i):
            rot = rotation_zyx(plan.euler[k])
            tau = leg.joint_torques(joints[k, spans[i]], rot.T @ plan.forces[k - 1, i], rot)
            worst = max(worst, float(np.max(np.abs(tau) / leg.torque_limits)))
    return worst


@pytest.mark.parametrize("name, request_", CASES)
def test_joint_torques_and_angles_stay_within_the_motor_limits(name, request_):
    plan, arrays = solved(name, request_)
    r = load_robot(name)
    legs = leg_kinematics(r)
    spans = joint_spans(legs)
    margin = config().kinodynamic.joint_margin
    for i, leg in enumerate(legs):
        q = arrays.joints[1:, spans[i]]
        assert np.all(q >= leg.lower + margin - 1e-6) and np.all(q <= leg.upper - margin + 1e-6)
    assert 0.1 < worst_torque_ratio(plan, arrays.joints, r) <= 1.0 + 1e-6


@pytest.mark.parametrize("request_", ["turn", "half_turn"])
def test_wheels_roll_where_they_point_in_a_turn(request_):
    plan, arrays = solved("wheel_biped", request_)
    yaw = arrays.euler[:, 2]
    turned = 0.0
    for i in load_robot("wheel_biped").rolling_contacts:
        for k in stance_knots(plan, i):
            if k == 1 or not plan.in_contact[k - 2, i] or \
                    plan.phase_index[k - 1] != plan.phase_index[k - 2]:
                continue
            step = plan.foot_positions[k - 1, i] - plan.foot_positions[k - 2, i]
            # the rolling direction of the step: the body's heading at its mean yaw
            mean = 0.5 * (yaw[k - 1] + yaw[k])
            along, sideways = ct.roll_and_slip(step, ct.rolling_direction(yaw[k - 1], yaw[k]))
            assert sideways == pytest.approx(step[0] * -np.sin(mean) + step[1] * np.cos(mean),
                                             abs=1e-15)
            assert abs(sideways) < 1e-9, (k, i, step)
            assert step[2] == 0.0
            turned = max(turned, abs(yaw[k] - yaw[1]))
    # the stance headings turn with the body: not the fixed heading of a stance
    assert turned > 0.3


def test_a_biped_turns_with_its_wheels_side_by_side_and_its_body_level():
    plan, arrays = solved("wheel_biped", "half_turn")
    stance = plan.in_contact.all(axis=1)
    assert np.max(np.abs(arrays.euler[1:][stance, 0])) < 1e-9     # no roll on its wheels
    left, right = plan.foot_positions[stance, 0, :2], plan.foot_positions[stance, 1, :2]
    assert np.linalg.norm(left - right, axis=1) == pytest.approx(0.30, abs=1e-9)


def weak(name, scale):
    """The robot with its leg motors' torque limits scaled (a copy of its model)."""
    r = load_robot(name)
    model = r.compiled_copy()
    for a in range(model.nu):
        if "wheel" not in model.actuator(a).name:
            model.actuator_ctrlrange[a] *= scale
    return dataclasses.replace(r, mj_model=model)


@pytest.mark.parametrize("name, scale, within", [("wheel_biped", 0.2, None),
                                                  ("quadruped", 0.2, 0.05)])
def test_a_jump_beyond_a_motor_is_refused_naming_the_joint(name, scale, within):
    """With its leg motors at a fifth of their torque the robot cannot jump 0.20 m forward.

    (The biped's knees need 12 N m at its stand posture: nothing plans at 8 N m.)
    """
    robot = weak(name, scale)
    p = JumpPlanner(robot, config(), formulation="kinodynamic", build_default=False)
    joints = {n for leg in leg_kinematics(robot) for n in leg.joint_names}
    limits = {h.name: h.torque_limit for leg in leg_kinematics(robot) for h in leg.joints}
    with pytest.raises(InfeasibleError) as err:
        p.solve(p.create_spec(height=0.20, forward=0.30))
    assert err.value.field in joints
    needed = float(str(err.value).split(" torque ")[1].split(" N·m")[0])
    assert needed > limits[err.value.field] == pytest.approx(err.value.bound)
    phases = ("take-off", "touchdown") + tuple(ph.label for ph in Phase)
    assert any(f"at {ph}" in str(err.value) for ph in phases), str(err.value)
    assert "without the joint limits" in str(err.value)
    if within is not None:
        # the same NLP still serves a jump within the limits
        plan = p.solve(p.create_spec(height=within))
        assert plan.solver.name == "fatrop"


def test_a_jump_that_presses_on_a_motor_limit_plans_within_it():
    """A jump whose cost-optimal plan needs more torque than the motors give still plans.

    At 30 % of its knee torque the biped's optimum would need 13.9 N m: the planner finds the
    plan within the 12 N m instead of refusing.
    """
    robot = weak("wheel_biped", 0.3)
    p = JumpPlanner(robot, config(), formulation="kinodynamic", build_default=False)
    spec = p.create_spec(height=0.20, forward=0.30)
    plan = p.solve(spec)
    arrays = p.prepare(spec).last_arrays
    assert 0.99 < worst_torque_ratio(plan, arrays.joints, robot) <= 1.0 + 1e-6


def test_fatrop_detects_the_stages_with_their_own_sizes():
    p = planner("wheel_biped")
    spec = p.create_spec(height=0.10)
    solved("wheel_biped", "vertical")
    stats = p.prepare(spec).solver.stats()
    tr = p.prepare(spec).transcription
    assert stats["N"] == tr.n
    # the joints are state only where a leg is in the air (take-off to touchdown)
    assert stats["nx"] == [lay.size for lay in tr.xlays]
    assert sorted(set(stats["nx"])) == [14, 18]
    assert stats["nu"][:-1] == [lay.size for lay in tr.ulays]


def test_the_other_formulations_carry_no_joint_angles():
    from test_planner_support import planner as srb_planner
    p = srb_planner()
    spec = p.create_spec(height=0.10)
    p.solve(spec)
    assert p.prepare(spec).last_arrays.joints is None


def test_the_kinodynamic_formulation_needs_the_srb_model():
    with pytest.raises(ConfigError) as err:
        load_planner_config().with_(formulation="kinodynamic", model="xyz")
    assert err.value.field == "model"
    with pytest.raises(ConfigError) as err:
        load_planner_config().with_(kinodynamic=dataclasses.replace(
            load_planner_config().kinodynamic, joint_margin=-0.1))
    assert err.value.field == "kinodynamic.joint_margin"


# ---- held forces: the knots are the continuous motion of the plan's own forces --------------

@pytest.mark.parametrize("name, request_", [("wheel_biped", "forward"),
                                            ("quadruped", "forward")])
def test_the_knots_are_the_motion_of_the_forces_held_over_each_step(name, request_):
    plan, _ = solved(name, request_)
    assert plan.integration == "zero_order_hold"
    # Forces held constant over each step, integrated exactly from the initial state.
    g = np.asarray(plan.gravity)
    p, v = plan.position[0].copy(), plan.velocity[0].copy()
    worst = 0.0
    for k in range(1, plan.n_knots + 1):
        dt = plan.t[k] - plan.t[k - 1]
        a = plan.forces[k - 1].sum(axis=0) / plan.mass + g
        p, v = p + dt * v + 0.5 * dt * dt * a, v + dt * a
        worst = max(worst, np.abs(p - plan.position[k]).max())
    assert worst < 1e-6
    # The take-off is the last push knot's own state, and the flight knots its parabola.
    k_to = plan.takeoff_state.knot
    assert np.allclose(plan.takeoff_state.velocity, plan.velocity[k_to], atol=1e-12)
    flight = np.nonzero(plan.phase_index == Phase.FLIGHT)[0] + 1
    tau = plan.t[flight] - plan.t[k_to]
    parabola = (plan.position[k_to][None] + tau[:, None] * plan.velocity[k_to][None]
                + 0.5 * tau[:, None] ** 2 * g[None])
    assert np.abs(parabola - plan.position[flight]).max() < 1e-6
    # And the apex the plan reports is that parabola's.
    vz = plan.velocity[k_to, 2]
    assert plan.metrics.apex_height == pytest.approx(plan.position[k_to, 2]
                                                     + vz * vz / (2 * np.linalg.norm(g)),
                                                     abs=1e-9)


def test_the_gate_checks_each_plan_by_its_own_integration():
    from sim_bridge.plan_gate import seed_residuals as gate_residuals
    plan, _ = solved("wheel_biped", "forward")
    held = np.abs(gate_residuals(plan)["eq6"]).max()
    as_seed = np.abs(gate_residuals(dataclasses.replace(
        plan, integration="semi_implicit_euler"))["eq6"]).max()
    assert held < 1e-7
    # Read as the seed's scheme the push is dt^2 a / 2 off per step: millimetres.
    assert as_seed > 1e-3


def test_an_unknown_integration_is_refused_naming_the_field():
    from srb_jump_planner.plan import load_plan
    plan, _ = solved("wheel_biped", "vertical")
    data = plan.to_dict()
    assert load_plan(data).integration == "zero_order_hold"
    data["integration"] = "runge_kutta"
    with pytest.raises(ValueError, match="integration"):
        load_plan(data)


def test_force_headroom_keeps_forces_and_torques_below_the_limits():
    name = "wheel_biped"
    base = JumpPlanner(load_robot(name), config(), formulation="kinodynamic",
                       build_default=False)
    roomy = JumpPlanner(load_robot(name), config().with_(kinodynamic=dataclasses.replace(
        config().kinodynamic, force_headroom=0.2)), formulation="kinodynamic",
        build_default=False)
    spec = base.create_spec(height=0.20, forward=0.30)
    r = load_robot(name)
    peaks = []
    for p in (base, roomy):
        plan = p.solve(spec)
        assert plan.metrics.rise == pytest.approx(0.20, abs=1e-6)
        peaks.append(plan.forces[..., 2].max())
        joints = p.prepare(spec).last_arrays.joints
        limit = 1.0 - (0.2 if p is roomy else 0.0)
        assert worst_torque_ratio(plan, joints, r) <= limit + 1e-6
        assert peaks[-1] <= limit * r.max_normal_force + 1e-6
    # This jump needs the full normal force without headroom; with it the plan stays lower.
    assert peaks[1] < peaks[0] - 1.0


@pytest.mark.parametrize("lateral", [0.10, -0.15])
def test_a_sideways_jump_of_wheels_on_one_axle_is_refused_naming_them(lateral):
    p = planner("wheel_biped")
    with pytest.raises(InfeasibleError, match="lateral") as info:
        p.solve(p.create_spec(height=0.10, lateral=lateral))
    assert info.value.field == "lateral" and info.value.bound == 0.0
    assert "left_wheel, right_wheel" in str(info.value) and "abduction" in str(info.value)
    # Legs with abduction (the quadruped's) jump sideways.
    q = planner("quadruped")
    plan = q.solve(q.create_spec(height=0.10, lateral=lateral))
    assert plan.metrics.lateral == pytest.approx(lateral, abs=1e-6)
