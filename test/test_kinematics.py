"""Leg kinematics: forward kinematics, Jacobians and joint torques agree with MuJoCo's own."""

import copy
import functools
import subprocess
import sys
import xml.etree.ElementTree as ET

import casadi as ca
import mujoco
import numpy as np
import pytest
import yaml

from srb_jump_planner import mjcf
from srb_jump_planner.errors import ConfigError
from srb_jump_planner.kinematics import LegKinematics, leg_kinematics
from srb_jump_planner.resources import robot_path
from srb_jump_planner.robot import ContactConfig, load_robot, robot_from_dict

ROBOTS = ("wheel_biped", "quadruped")
Z = np.array([0.0, 0.0, 1.0])

# A tree that the two robots do not exercise: a body without joints, tilted body frames, two
# hinges on one body with anchors off the origin, a hinge reference, an unlimited hinge, and
# the torque limits of gear, actuator force range and joint actuator force range.
TREE = """
<mujoco model="tree">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 0"/>
  <worldbody>
    <body name="base" pos="0 0 1">
      <freejoint/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="mount" pos="0.1 0.05 -0.02" euler="0.3 -0.2 0.5">
        <inertial pos="0 0 0" mass="0.1" diaginertia="0.001 0.001 0.001"/>
        <body name="hip" pos="0.02 0.03 -0.01" quat="0.9 0.1 -0.3 0.2">
          <joint name="yaw" axis="0 0 1" pos="0.01 0 0" range="-1 1" ref="0.2"/>
          <joint name="roll" axis="1 0.2 0" pos="0 0.02 0" range="-0.5 0.7"/>
          <inertial pos="0 0 -0.1" mass="0.2" diaginertia="0.001 0.001 0.001"/>
          <body name="thigh" pos="0 0 -0.2" euler="0.1 0.2 0">
            <joint name="pitch" axis="0 1 0" pos="0 0 0.01"/>
            <inertial pos="0.01 0 -0.1" mass="0.2" diaginertia="0.001 0.001 0.001"/>
            <body name="foot" pos="0.01 0 -0.2" euler="0 0.3 0">
              <inertial pos="0.003 0 0.002" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
              <geom type="sphere" size="0.02" contype="1" conaffinity="1"/>
            </body>
          </body>
        </body>
      </body>
      <body name="arm" pos="-0.1 0 0">
        <joint name="arm" axis="0 1 0" range="-1 1" actuatorfrcrange="-1.5 1.5"/>
        <inertial pos="0 0 -0.1" mass="0.2" diaginertia="0.001 0.001 0.001"/>
        <body name="wheel" pos="0 0 -0.2">
          <joint name="spin" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="0.1" diaginertia="0.001 0.001 0.001"/>
          <geom type="sphere" size="0.05" contype="1" conaffinity="1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="yaw" gear="2" ctrlrange="-3 3"/>
    <motor joint="roll" ctrlrange="-10 10" forcerange="-4 4"/>
    <motor joint="pitch" ctrlrange="-2 5"/>
    <motor joint="arm" ctrlrange="-10 10"/>
    <motor joint="spin" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""
FOOT = ContactConfig(name="foot", nominal=(0.0, 0.0), reach=((-1, 1), (-1, 1), (-1, -0.1)),
                     kind="point", body="foot")
WHEEL = ContactConfig(name="wheel", nominal=(0.0, 0.0), reach=((-1, 1), (-1, 1), (-1, -0.1)),
                      kind="wheel", body="wheel")


@functools.cache
def robot_kinematics(name):
    """(robot description, its legs as mjcf.Leg, their LegKinematics)."""
    r = load_robot(name)
    return r, mjcf.find_legs(r.mj_model, r.contacts), leg_kinematics(r)


@functools.cache
def tree_kinematics():
    """(model, legs, LegKinematics) of TREE: a point foot and a wheel."""
    model = mujoco.MjModel.from_xml_string(TREE)
    legs = mjcf.find_legs(model, [FOOT, WHEEL])
    return model, legs, tuple(LegKinematics.from_model(model, leg) for leg in legs)


@pytest.fixture(params=ROBOTS)
def robot(request):
    return robot_kinematics(request.param)


@pytest.fixture(params=(*ROBOTS, "tree"))
def subject(request):
    """(model, legs, LegKinematics) of each robot and of TREE."""
    if request.param == "tree":
        return tree_kinematics()
    r, legs, kins = robot_kinematics(request.param)
    return r.mj_model, legs, kins


def random_posture(model, data, rng):
    """A random base pose and joint posture within the ranges (wheels spun at random).

    Returns the base's position and rotation (world from base).
    """
    data.qpos[:] = model.qpos0
    data.qpos[0:3] = rng.uniform(-1.0, 1.0, 3)
    quat = rng.normal(size=4)
    data.qpos[3:7] = quat / np.linalg.norm(quat)
    for j in range(1, model.njnt):
        lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-np.pi, np.pi)
        data.qpos[model.jnt_qposadr[j]] = rng.uniform(lo, hi)
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    base = mjcf.find_base(model)
    return data.xpos[base].copy(), data.xmat[base].reshape(3, 3).copy()


def test_position_matches_mujoco_at_random_postures(subject):
    model, legs, kins = subject
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(25):
        base_pos, rot = random_posture(model, data, rng)
        for leg, kin in zip(legs, kins):
            q = data.qpos[kin.qpos]
            expected = rot.T @ (data.xpos[leg.body] - base_pos)
            worst = max(worst, np.max(np.abs(kin.position(q) - expected)))
            lowest = rot.T @ (data.xpos[leg.body] - [0.0, 0.0, leg.radius] - base_pos)
            worst = max(worst, np.max(np.abs(kin.contact_point(q, rot) - lowest)))
    assert worst < 1e-9


def test_jacobians_match_mj_jac(subject):
    model, legs, kins = subject
    data = mujoco.MjData(model)
    rng = np.random.default_rng(2)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(5):
        _, rot = random_posture(model, data, rng)
        for leg, kin in zip(legs, kins):
            q = data.qpos[kin.qpos]
            mujoco.mj_jac(model, data, jacp, jacr, data.xpos[leg.body], leg.body)
            np.testing.assert_allclose(kin.jacobian(q), rot.T @ jacp[:, kin.dof], atol=1e-9)
            np.testing.assert_allclose(kin.axes(q), rot.T @ jacr[:, kin.dof], atol=1e-12)


@pytest.mark.parametrize("at_contact_point", [False, True])
def test_joint_torques_hold_the_ground_force_in_mujoco(subject, at_contact_point):
    """The motors hold the ground's force: tau + J^T f = 0 at the leg's joints in MuJoCo.

    ctrl = joint_torques(q, f) and the force f applied to the contact body (at its origin or at
    the contact point), qvel = 0 and no gravity: MuJoCo's generalized forces at the leg's
    joints (motor torques plus J^T f) sum to zero.
    """
    model, legs, kins = subject
    model = copy.copy(model)
    model.opt.gravity[:] = 0.0
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for _ in range(10):
        _, rot = random_posture(model, data, rng)
        data.ctrl[:] = 0.0
        data.xfrc_applied[:] = 0.0
        expected = {}
        for leg, kin in zip(legs, kins):
            q = data.qpos[kin.qpos]
            at = rot if at_contact_point else None
            force = rng.normal(size=3)                          # world frame [N]
            # 30 N or less: within the torque limits, so that MuJoCo does not clip the ctrl
            per_newton = np.abs(kin.joint_torques(q, rot.T @ force, at)) / kin.torque_limits
            force *= min(30.0 / np.linalg.norm(force), 0.9 / np.max(per_newton))
            point = data.xpos[leg.body] - (leg.radius * Z if at_contact_point else 0.0)
            data.xfrc_applied[leg.body, :3] = force
            data.xfrc_applied[leg.body, 3:] = np.cross(point - data.xipos[leg.body], force)
            tau = kin.joint_torques(q, rot.T @ force, at)
            gear = model.actuator_gear[leg.actuators, 0] * model.actuator_gainprm[leg.actuators, 0]
            data.ctrl[leg.actuators] = tau / gear
            expected[leg.body] = tau
        mujoco.mj_forward(model, data)
        for leg, kin in zip(legs, kins):
            # the ctrl was not clipped: the motors give the torque asked for
            np.testing.assert_allclose(data.qfrc_actuator[kin.dof], expected[leg.body],
                                       atol=1e-12)
            np.testing.assert_allclose(data.qfrc_smooth[kin.dof], 0.0, atol=1e-9)

    if at_contact_point:
        # the moment of the force about the sphere's centre loads the hinges too
        q = data.qpos[kins[0].qpos]
        force = rot.T @ data.xfrc_applied[legs[0].body, :3]
        shift = kins[0].joint_torques(q, force, rot) - kins[0].joint_torques(q, force)
        assert np.max(np.abs(shift)) > 1e-3 * np.linalg.norm(force) * legs[0].radius


def test_joint_data_equal_the_mjcf(robot):
    r, legs, kins = robot
    root = ET.parse(r.model_path).getroot()
    joints = {j.get("name"): j for j in root.iter("joint")}
    motors = {m.get("joint"): m for m in root.iter("motor")}
    for leg, kin in zip(legs, kins):
        assert kin.contact == leg.contact and kin.body == r.mj_model.body(leg.body).name
        assert kin.radius == leg.radius
        assert kin.joint_names == tuple(r.mj_model.joint(j).name for j in leg.joints)
        for hinge in kin.joints:
            lo, hi = (float(v) for v in joints[hinge.name].get("range").split())
            assert hinge.limited and hinge.range == (lo, hi)
            lo, hi = (float(v) for v in motors[hinge.name].get("ctrlrange").split())
            assert hinge.torque_range == (lo, hi)
            assert hinge.speed_limit is None
            assert hinge.axis == (0.0, 1.0, 0.0) or hinge.name.endswith("abad")
    # the numbers the model files state
    limits = {h.name.split("_")[-1]: h.torque_limit for kin in kins for h in kin.joints}
    ranges = {h.name.split("_")[-1]: h.range for kin in kins for h in kin.joints}
    if r.name == "quadruped":
        assert limits == {"abad": 17.0, "hip": 17.0, "knee": 25.0}
        assert ranges == {"abad": (-0.8, 0.8), "hip": (-1.2, 2.8), "knee": (-2.6, -0.35)}
        assert [k.n_joints for k in kins] == [3, 3, 3, 3]
    else:
        assert limits == {"hip": 40.0, "knee": 40.0}
        assert ranges == {"hip": (-2.2, 1.2), "knee": (0.0, 3.0)}
        # the wheel's spin joint is not part of the leg chain, the wheel is its end
        assert all("wheel" not in name for k in kins for name in k.joint_names)
        assert [k.links[-1].name for k in kins] == ["left_wheel", "right_wheel"]


def test_a_general_tree_is_read_from_the_model():
    model, (leg, _), (kin, wheel) = tree_kinematics()
    assert [link.name for link in kin.links] == ["mount", "hip", "thigh", "foot"]
    assert kin.links[0].joints == () and kin.links[-1].joints == ()
    # q order is mjcf.Leg's; the hip's two hinges still turn in MJCF order (yaw, then roll)
    assert kin.joint_names == tuple(model.joint(j).name for j in leg.joints)
    hip = kin.links[1]
    assert [kin.joints[j].name for j in hip.joints] == ["yaw", "roll"]
    by_name = {h.name: h for h in kin.joints}
    assert by_name["yaw"].ref == pytest.approx(0.2)
    assert by_name["yaw"].torque_range == (-6.0, 6.0)      # gear 2 x ctrlrange 3
    assert by_name["roll"].torque_range == (-4.0, 4.0)     # forcerange below ctrlrange
    assert by_name["pitch"].torque_range == (-2.0, 5.0)
    assert by_name["pitch"].torque_limit == 2.0 and not by_name["pitch"].limited
    assert by_name["pitch"].range == (-np.inf, np.inf)
    # the joint's actuatorfrcrange is below the motor's ctrlrange; the spin joint is left out
    assert wheel.joint_names == ("arm",) and wheel.joints[0].torque_range == (-1.5, 1.5)
    assert [link.name for link in wheel.links] == ["arm", "wheel"] and wheel.radius == 0.05


def test_a_wheel_joint_off_the_wheel_centre_is_refused():
    # its spin would move the wheel's centre, which the chain leaves out
    model = mujoco.MjModel.from_xml_string(TREE.replace('name="spin" axis="0 1 0"',
                                                        'name="spin" axis="0 1 0" pos="0 0 0.01"'))
    (leg,) = mjcf.find_legs(model, [WHEEL])
    with pytest.raises(ConfigError, match="spin"):
        LegKinematics.from_model(model, leg)


def test_symbolic_and_numeric_are_one_function(robot):
    _, _, kins = robot
    kin = kins[0]
    q = ca.SX.sym("q", kin.n_joints)
    rot = ca.SX.sym("R", 3, 3)
    force = ca.SX.sym("f", 3)
    built = ca.Function("built", [q, rot, force],
                        [kin.position(q), ca.jacobian(kin.position(q), q),
                         kin.contact_point(q, rot), kin.joint_torques(q, force, rot)])
    rng = np.random.default_rng(4)
    qn = rng.uniform(kin.lower, kin.upper)
    rn = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    fn = rng.normal(size=3)
    p, jac, point, tau = (v.full() for v in built(qn, rn, fn))
    np.testing.assert_allclose(p[:, 0], kin.position(qn), atol=1e-15)
    np.testing.assert_allclose(jac, kin.jacobian(qn), atol=1e-15)
    np.testing.assert_allclose(point[:, 0], kin.contact_point(qn, rn), atol=1e-15)
    np.testing.assert_allclose(tau[:, 0], kin.joint_torques(qn, fn, rn), atol=1e-15)
    assert isinstance(kin.position(ca.MX.sym("q", kin.n_joints)), ca.MX)


def test_stand_force_capacity_covers_the_normal_force_bound(robot):
    """The vertical force a leg holds at the stand postures within its torque limits."""
    r, _, kins = robot
    kin_model = mjcf.Kinematics(r.mj_model, r.contacts)
    spans = np.cumsum([0] + [k.n_joints for k in kins])
    for height in (r.stand_height.min, r.stand_height.default, r.stand_height.max):
        q_all = kin_model.stand(height)[0]
        for i, kin in enumerate(kins):
            capacity = kin.max_force(q_all[spans[i]:spans[i + 1]], Z)
            assert r.max_normal_force <= capacity
            if r.name == "quadruped" and height == r.stand_height.default:
                assert capacity == pytest.approx(165.0, abs=1.0)  # as model.xml states


BLOCKED = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] == 'mujoco':
            raise ImportError('MuJoCo blocked: ' + name)
sys.meta_path.insert(0, Block())
import numpy as np
from srb_jump_planner.kinematics import Hinge, LegKinematics, Link
hinge = dict(axis=(0.0, 1.0, 0.0), anchor=(0.0, 0.0, 0.0), ref=0.0, range=(-3.0, 3.0),
             limited=True, torque_range=(-10.0, 10.0))
leg = LegKinematics(contact="foot", body="foot", radius=0.02,
                    links=(Link("thigh", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0,)),
                           Link("shin", (0.0, 0.0, -0.2), (1.0, 0.0, 0.0, 0.0), (1,)),
                           Link("foot", (0.0, 0.0, -0.2), (1.0, 0.0, 0.0, 0.0), ())),
                    joints=(Hinge("hip", qpos=7, dof=6, **hinge),
                            Hinge("knee", qpos=8, dof=7, **hinge)))
q = [0.0, np.pi / 2]
print(*np.round(leg.position(q), 12), *np.round(leg.joint_torques(q, [0.0, 0.0, 10.0]), 12))
assert 'mujoco' not in sys.modules
"""


def test_the_module_works_without_mujoco():
    result = subprocess.run([sys.executable, "-c", BLOCKED], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    px, py, pz, tau_hip, tau_knee = (float(v) for v in result.stdout.split())
    # knee at 90 deg: the foot 0.2 m behind and 0.2 m below the hip
    assert (px, py, pz) == pytest.approx((-0.2, 0.0, -0.2), abs=1e-12)
    # the ground pushes up 10 N 0.2 m behind both joints: +2 N m about y, the motors -2 N m
    assert (tau_hip, tau_knee) == pytest.approx((-2.0, -2.0), abs=1e-12)


def test_a_planning_only_description_has_no_leg_kinematics():
    data = yaml.safe_load(robot_path("wheel_biped").read_text())
    data.pop("model")
    data.update(mass=12.0, inertia=[[0.12, 0, 0], [0, 0.08, 0], [0, 0, 0.11]],
                gravity=[0.0, 0.0, -9.81], wheel_torque_limit=5.0, wheel_radius=0.06)
    with pytest.raises(ConfigError, match="planning-only") as err:
        leg_kinematics(robot_from_dict(data))
    assert err.value.field == "model"
