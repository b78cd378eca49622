"""Robot descriptions and their MuJoCo models: one description, quantities computed from MJCF."""

import shutil

import mujoco
import numpy as np
import pytest
import yaml

from sim_bridge.model import Perturbation, RobotModel
from srb_jump_planner.errors import ConfigError
from srb_jump_planner.resources import config_path, known_robots
from srb_jump_planner.robot import load_robot

ROBOTS = ("wheel_biped", "quadruped")


@pytest.fixture(scope="module", params=ROBOTS)
def rm(request):
    return RobotModel(robot=request.param)


def test_both_robots_are_shipped():
    assert set(ROBOTS) <= set(known_robots())


def test_mass_and_inertia_come_from_the_model_not_the_yaml(rm):
    robot = rm.robot
    raw = yaml.safe_load(open(robot.source, encoding="utf-8"))
    assert not {"mass", "inertia", "gravity", "wheel_radius", "wheel_torque_limit"} & set(raw)
    assert robot.mass == pytest.approx(float(np.sum(rm.model.body_mass)), rel=1e-12)
    rm.data.qpos[:] = rm.stand_qpos(robot.stand_height.default)
    mass, inertia = rm.composite_inertia()
    assert np.allclose(inertia, robot.inertia_matrix, atol=1e-9)
    assert robot.gravity == tuple(rm.model.opt.gravity)
    assert np.all(np.linalg.eigvalsh(robot.inertia_matrix) > 0)


def test_wheel_biped_figures():
    rm = RobotModel(robot="wheel_biped")
    r = rm.robot
    assert r.mass == pytest.approx(12.0)
    assert np.allclose(np.diag(r.inertia_matrix), [0.12, 0.08, 0.11], rtol=0.02)
    assert (r.wheel_radius, r.wheel_torque_limit) == (pytest.approx(0.06), pytest.approx(5.0))
    assert r.max_rolling_force == pytest.approx(5.0 / 0.06)
    assert rm.joint_names == ["left_hip", "left_knee", "left_wheel", "right_hip", "right_knee",
                              "right_wheel"]
    assert [[rm.model.joint(j).name for j in leg.joints] for leg in rm.legs] == [
        ["left_hip", "left_knee"], ["right_hip", "right_knee"]]
    # Straight legs: the CoM is about 0.30 m above the ground (the reach box's z_min), with
    # a little margin so that the planner's deepest reach is not at the knee's stop.
    d = mujoco.MjData(rm.model)
    d.qpos[:] = rm.model.qpos0
    mujoco.mj_kinematics(rm.model, d)
    mujoco.mj_comPos(rm.model, d)
    drop = d.subtree_com[rm.base_body][2] - rm.contact_points(d)[0, 2]
    assert r.leg_extension + 0.01 <= drop <= r.leg_extension + 0.03


def test_quadruped_figures():
    rm = RobotModel(robot="quadruped")
    r = rm.robot
    assert 8.0 <= r.mass <= 10.0
    assert r.n_contacts == 4 and not r.rolling_contacts
    assert all(len(leg.joints) == 3 for leg in rm.legs)
    assert rm.model.nu == 12 and len(rm.wheel_act) == 0


def test_stand_postures_over_the_range(rm):
    robot = rm.robot
    lo, hi = robot.stand_height.min, robot.stand_height.max
    d = mujoco.MjData(rm.model)
    for h in np.round(np.linspace(lo, hi, 5), 3):
        d.qpos[:] = rm.stand_qpos(h, x=0.3, y=-0.2, yaw=0.7)
        mujoco.mj_kinematics(rm.model, d)
        mujoco.mj_comPos(rm.model, d)
        com = d.subtree_com[rm.base_body]
        points = rm.contact_points(d)
        assert com[2] - points[:, 2].mean() == pytest.approx(h, abs=1e-4)
        assert np.allclose(com[:2], [0.3, -0.2], atol=1e-6)
        assert np.all(np.abs(points[:, 2] + 0.0005) < 1e-4)  # on the ground (0.5 mm above)
        c, s = np.cos(0.7), np.sin(0.7)
        for p, contact in zip(points, robot.contacts):
            nx, ny = contact.nominal
            expected = com[:2] + [c * nx - s * ny, s * nx + c * ny]
            assert np.linalg.norm(p[:2] - expected) < 0.01, (h, contact.name)
        lo_j, hi_j = rm.model.jnt_range[np.concatenate([leg.joints for leg in rm.legs])].T
        q = d.qpos[rm.leg_qpos]
        assert np.all((q >= lo_j - 1e-9) & (q <= hi_j + 1e-9))


def test_mass_perturbation_scales_the_model():
    heavy = RobotModel(Perturbation(mass=1.1))
    assert heavy.total_mass == pytest.approx(1.1 * 12.0, rel=1e-6)
    # a uniform scale moves no CoM: the model's cached subtree masses follow the scale
    nominal = RobotModel()
    for rm in (nominal, heavy):
        rm.data.qpos[:] = rm.stand_qpos(0.18, x=1.5, y=-0.5)
        mujoco.mj_forward(rm.model, rm.data)
    assert heavy.model.body_subtreemass[heavy.base_body] == pytest.approx(13.2)
    assert np.allclose(heavy.data.subtree_com[heavy.base_body],
                       nominal.data.subtree_com[nominal.base_body], atol=1e-9)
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


def test_a_planning_only_description_cannot_be_simulated(tmp_path):
    wheels = load_robot("wheel_biped")
    raw = yaml.safe_load(open(config_path("robots", "wheel_biped", "robot.yaml")))
    raw.pop("model")
    raw.update(name="srb_only", mass=wheels.mass, inertia=[list(r) for r in wheels.inertia],
               gravity=[0, 0, -9.81], wheel_radius=0.06, wheel_torque_limit=5.0)
    path = tmp_path / "srb_only.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert load_robot(str(path)).mass == pytest.approx(12.0)
    with pytest.raises(ValueError, match="no MJCF model"):
        RobotModel(robot=str(path))


def _copy_biped(tmp_path, mutate):
    folder = tmp_path / "robot"
    shutil.copytree(config_path("robots", "wheel_biped"), folder)
    raw = yaml.safe_load((folder / "robot.yaml").read_text())
    mutate(raw, folder)
    (folder / "robot.yaml").write_text(yaml.safe_dump(raw))
    return folder


@pytest.mark.parametrize("mutate, field, words", [
    (lambda r, f: r.update(mass=12.0), "mass", "computed from the MJCF"),
    (lambda r, f: r.update(model="missing.xml"), "model", "no such model file"),
    (lambda r, f: r["contacts"][0].update(body="nose"), "contacts[0].body", "not a body"),
    (lambda r, f: r["contacts"][1].update(body="right_shin"), "contacts[1].body",
     "no colliding sphere"),
    (lambda r, f: (f / "model.xml").write_text("<mujoco><bad"), "model", "does not compile"),
    (lambda r, f: r["stand_height"].update(default=0.05, min=0.05), "stand_height",
     "not reachable"),
])
def test_bad_robot_folders_name_the_field(tmp_path, mutate, field, words):
    folder = _copy_biped(tmp_path, mutate)
    with pytest.raises(ConfigError, match=words) as info:
        load_robot(str(folder))
    assert info.value.field == field


@pytest.mark.parametrize("name", ROBOTS)
def test_the_mjcf_is_compiled_once_per_simulation(name, monkeypatch):
    from sim_bridge.simulation import Simulation
    from srb_jump_planner import model_import

    real, paths = model_import._compile, []

    def counted(spec, path):
        paths.append(path)
        return real(spec, path)

    monkeypatch.setattr(model_import, "_compile", counted)
    sim = Simulation(robot=name)
    # Compiled by load_robot; the simulator's model is a copy, the controllers read the robot's.
    assert len(paths) == 1, paths
    assert sim.model is not sim.robot.mj_model
    if name == "quadruped":
        assert sim.stance.model is sim.robot.mj_model
    # A loaded robot is not compiled again.
    Simulation(robot=sim.robot)
    assert len(paths) == 1, paths


def test_a_perturbed_simulation_leaves_the_shared_model_alone():
    from sim_bridge.simulation import Simulation

    robot = load_robot("quadruped")
    masses = robot.mj_model.body_mass.copy()
    sim = Simulation(robot=robot, perturb=Perturbation(mass=1.2, friction=0.5))
    np.testing.assert_array_equal(robot.mj_model.body_mass, masses)
    np.testing.assert_allclose(sim.model.body_mass[1:], 1.2 * masses[1:])
    assert sim.model.geom_friction[sim.rm.floor_geom, 0] == 0.5
    # The wheels' force limit along the heading is the planner's (robot.max_rolling_force).
    wheels = load_robot("wheel_biped")
    assert Simulation(robot=wheels).qp is not None
    assert wheels.max_rolling_force == pytest.approx(
        min(leg.wheel_torque / leg.radius for leg in RobotModel(robot=wheels).legs))


def test_sim_config_is_the_yaml_typed_and_checked_against_it(tmp_path):
    from sim_bridge.config import load_sim_config
    from sim_bridge.plan_gate import GateLimits

    raw = yaml.safe_load(config_path("sim.yaml").read_text())
    cfg = load_sim_config()
    # config/sim.yaml is the one set of defaults: every value comes from it, typed.
    assert cfg.control_dt == raw["control_dt"] and cfg.push.kp_pos == tuple(raw["push"]["kp_pos"])
    assert isinstance(cfg.plan_gate, GateLimits)
    assert cfg.plan_gate.max_points == raw["plan_gate"]["max_points"]
    assert dict(cfg.plan_gate.dynamics) == raw["plan_gate"]["dynamics"]
    assert cfg.plan_gate.com_height == tuple(raw["plan_gate"]["com_height"])
    assert cfg.as_dict() == raw and cfg.with_() == cfg
    # Changes in code are typed and checked as the same keys of a YAML file are.
    over = cfg.with_("plan_gate.dynamics", eq1=0.5)
    assert dict(over.plan_gate.dynamics)["eq1"] == 0.5 and over.push == cfg.push
    assert cfg.with_("push", kp_pos=(1.0, 2.0, 3.0)).push.kp_pos == (1.0, 2.0, 3.0)
    assert cfg.with_("plan_gate", max_points=100).plan_gate.max_points == 100
    for section, changes, word in (("push", {"bogus": 1.0}, "unknown key 'push.bogus'"),
                                   ("pushed", {"kp_pos": 1.0}, "unknown key 'pushed'"),
                                   ("push", {"foot_relative": 1}, "true or false"),
                                   ("push", {"kp_pos": [1.0, 2.0]}, "list of 3 numbers"),
                                   ("plan_gate", {"max_points": 20.5}, "not an integer"),
                                   ("plan_gate", {"com_height": "low"}, "list of 2 numbers"),
                                   ("settle", {"hold": "long"}, "not a number"),
                                   (None, {"control_dt": 1.0}, "outside 0.0005..0.002 s")):
        with pytest.raises(ValueError, match=word):
            cfg.with_(section, **changes)
    path = tmp_path / "mine.yaml"
    path.write_text("fall:\n  max_tilt: 0.5\n")
    assert load_sim_config(path).fall.max_tilt == 0.5
