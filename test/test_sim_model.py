"""The MuJoCo wheel-biped model agrees with config/robots/wheel_biped.yaml."""

import mujoco
import numpy as np
import pytest

from sim_bridge.model import JOINT_NAMES, Perturbation, RobotModel


@pytest.fixture(scope="module")
def rm():
    return RobotModel()


def test_mass_and_composite_inertia_match_the_planner_within_2_percent(rm):
    robot = rm.robot
    rm.data.qpos[:] = rm.stand_qpos(robot["stand_height"]["default"])
    mass, inertia = rm.composite_inertia()
    assert mass == pytest.approx(robot["mass"], rel=0.02)
    assert float(np.sum(rm.model.body_mass)) == pytest.approx(robot["mass"], rel=0.02)
    ref = np.asarray(robot["inertia"], dtype=float)
    assert np.linalg.norm(inertia - ref) <= 0.02 * np.linalg.norm(ref)
    for i in range(3):
        assert inertia[i, i] == pytest.approx(ref[i, i], rel=0.02)


def test_contacts_friction_wheel_and_torque_limits_follow_the_yaml(rm):
    robot = rm.robot
    m = rm.model
    names = [c["name"] for c in robot["contacts"]]
    assert names == ["left_wheel", "right_wheel"]
    for name in names:
        g = m.geom(name)
        assert g.size[0] == pytest.approx(robot["wheel_radius"])
        assert g.friction[0] == pytest.approx(robot["friction"])
        assert m.actuator(name).ctrlrange[1] == pytest.approx(robot["wheel_torque_limit"])
    for side in ("left", "right"):
        for joint in ("hip", "knee"):
            limit = m.actuator(f"{side}_{joint}").ctrlrange[1]
            assert 10.0 <= limit <= 100.0  # tens of N m
            assert m.jnt_limited[m.joint(f"{side}_{joint}").id]
    assert m.opt.timestep == pytest.approx(0.001)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert [m.actuator(i).name for i in rm.act] == list(JOINT_NAMES)


def test_stand_range_and_full_extension_match_the_reach_box(rm):
    robot = rm.robot
    lo, hi = robot["stand_height"]["min"], robot["stand_height"]["max"]
    for h in np.round(np.linspace(lo, hi, 5), 3):
        hip, knee, base_z, _ = rm.stand_joints(h)
        d = mujoco.MjData(rm.model)
        d.qpos[:] = rm.stand_qpos(h)
        mujoco.mj_kinematics(rm.model, d)
        mujoco.mj_comPos(rm.model, d)
        com = d.subtree_com[rm.base_body]
        wheel = d.xpos[rm.wheel_bodies[0]]
        assert com[2] == pytest.approx(h, abs=1e-3)
        assert abs(com[0] - wheel[0]) < 1e-4
        assert 0.0 < knee < 3.0
    # Straight legs: the CoM is about 0.30 m above the ground (the reach box's z_min), with
    # a little margin so that the planner's deepest reach is not at the knee's stop, where
    # the leg is singular and cannot push.
    d = mujoco.MjData(rm.model)
    d.qpos[:] = rm.model.qpos0
    d.qpos[3:7] = [1, 0, 0, 0]
    mujoco.mj_kinematics(rm.model, d)
    mujoco.mj_comPos(rm.model, d)
    drop = d.subtree_com[rm.base_body][2] - (d.xpos[rm.wheel_bodies[0]][2] - rm.wheel_radius)
    z_min = -robot["contacts"][0]["reach"][2][0]
    assert z_min + 0.01 <= drop <= z_min + 0.03


def test_mass_perturbation_scales_the_model():
    heavy = RobotModel(Perturbation(mass=1.1))
    assert heavy.total_mass == pytest.approx(1.1 * 12.0, rel=1e-6)
    slippery = RobotModel(Perturbation(friction=0.6))
    assert slippery.model.geom("left_wheel").friction[0] == pytest.approx(0.6)


@pytest.mark.parametrize("text, word", [
    ("mass=3", "mass"), ("bogus=1", "bogus"), ("friction=abc", "friction"),
    ("tilt", "KEY=VALUE"), ("noise=-1", "noise")])
def test_bad_perturbations_name_the_key_and_range(text, word):
    with pytest.raises(ValueError, match=word):
        Perturbation.parse(text)


def test_perturbation_parses_all_keys():
    p = Perturbation.parse("mass=1.1,friction=0.7,tilt=0.03,noise=1.0,seed=3")
    assert (p.mass, p.friction, p.tilt, p.noise, p.seed) == (1.1, 0.7, 0.03, 1.0, 3)


def test_a_robot_without_a_mujoco_model_is_refused(tmp_path):
    text = (RobotModel().robot_path.read_text()).replace("name: wheel_biped", "name: other")
    path = tmp_path / "other.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match="no MuJoCo model"):
        RobotModel(robot=str(path))
