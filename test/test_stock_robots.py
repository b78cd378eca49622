"""Robots as the ecosystem ships them: MuJoCo Menagerie's Unitree Go2 and a URDF from PyPI.

test/robots/menagerie_go2/ holds Menagerie's `go2.xml` and `scene.xml` with only their visual
meshes removed (the mesh assets and the geoms that use them), its LICENSE, a robot.yaml that
names the foot geoms and a sim.yaml (one push gain). It loads as `scene.xml` (the shipped
robot.yaml) and as `go2.xml` (the loader adds the floor). config/robots/go2_urdf is the Go2 of
the `example-robot-data` package, read in place through `package://`. Each plans and jumps
vertically 0.10 m and forward 0.30 m (0.10 m high): touchdown within 2 cm of the plan's, apex
within 5 %. A URDF folder (model.urdf + robot.yaml) of the shipped quadruped, written here,
plans and jumps like its MJCF twin. The loader's checks and additions are tested on small
models made here.
"""

import shutil
import struct

import mujoco
import numpy as np
import pytest
import yaml
from conftest import TEST_DIR

from sim_bridge.media import hidden_groups
from sim_bridge.runner import run_jump
from sim_bridge.simulation import Simulation
from srb_jump_planner import model_import
from srb_jump_planner.errors import ConfigError
from srb_jump_planner.kinematics import leg_kinematics
from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot

GO2 = TEST_DIR / "robots" / "menagerie_go2"
FEET = ("FL", "FR", "RL", "RR")
JUMPS = {"vertical": dict(height=0.10), "forward": dict(height=0.10, forward=0.30)}


def _folder(tmp_path, **changes):
    """A copy of the Menagerie Go2 folder with robot.yaml changed."""
    folder = tmp_path / "go2"
    shutil.copytree(GO2, folder)
    raw = yaml.safe_load((folder / "robot.yaml").read_text())
    for key, value in changes.items():
        if callable(value):
            value(raw)
        else:
            raw[key] = value
    (folder / "robot.yaml").write_text(yaml.safe_dump(raw))
    return folder


@pytest.fixture(scope="module")
def go2_xml(tmp_path_factory):
    """The Menagerie Go2 with `model: go2.xml` (no floor in the file)."""
    return _folder(tmp_path_factory.mktemp("go2xml"), model="go2.xml")


# ---- loading as shipped ------------------------------------------------------------------

def test_the_menagerie_files_are_as_shipped_less_the_visual_meshes():
    text = (GO2 / "go2.xml").read_text()
    assert '<mujoco model="go2">' in text and "<mesh " not in text and 'mesh="' not in text
    assert 'meshdir="assets"' in text and not (GO2 / "assets").exists()
    assert '<mujoco model="go2 scene">' in (GO2 / "scene.xml").read_text()
    assert "Unitree Robotics" in (GO2 / "LICENSE").read_text()


def test_the_go2_loads_as_scene_and_as_robot_file(go2_xml, capsys):
    scene, robot = load_robot(str(GO2)), load_robot(str(go2_xml))
    assert "added the plane 'floor'" in capsys.readouterr().err
    for r in (scene, robot):
        assert r.name == "go2" and r.base == "base" and r.floor == "floor"
        assert r.mass == pytest.approx(15.206, abs=1e-3)
        assert [c.body for c in r.contacts] == ["FL_calf", "FR_calf", "RL_calf", "RR_calf"]
    np.testing.assert_allclose(scene.inertia_matrix, robot.inertia_matrix, atol=1e-12)


def test_a_foot_sphere_off_its_body_origin_is_the_contact(tmp_path):
    robot = load_robot(str(GO2))
    model, data = robot.mj_model, mujoco.MjData(robot.mj_model)
    rng = np.random.default_rng(1)
    legs = leg_kinematics(robot)
    for _ in range(5):
        data.qpos[:] = model.qpos0
        for leg in legs:
            data.qpos[leg.qpos] = rng.uniform(leg.lower, leg.upper)
        mujoco.mj_kinematics(model, data)
        base_rot = data.xmat[1].reshape(3, 3)
        for leg, foot in zip(legs, FEET):
            q = data.qpos[leg.qpos]
            centre = base_rot.T @ (data.geom_xpos[model.geom(foot).id] - data.xpos[1])
            np.testing.assert_allclose(leg.position(q), centre, atol=1e-9)
    # The same feet named by their bodies (each calf has one colliding sphere).
    by_body = load_robot(str(_folder(tmp_path, contacts=lambda r: [
        c.update(body=f"{c.pop('geom')}_calf") for c in r["contacts"]])))
    assert by_body.mass == robot.mass
    np.testing.assert_allclose(by_body.inertia_matrix, robot.inertia_matrix)


@pytest.mark.parametrize("mutate, field, words", [
    (lambda r: r["contacts"][0].update(geom="FX"), "contacts[0].geom", "not a geom"),
    (lambda r: r["contacts"][1].update(geom="floor"), "contacts[1].geom", "not a sphere"),
    (lambda r: r["contacts"][2].update(body="FL_calf"), "contacts[2].geom",
     "on body 'RL_calf', not on 'FL_calf'"),
    (lambda r: r["contacts"][0].update(geom="", body="base"), "contacts[0].body",
     "needs motorised hinge joints"),
    (lambda r: r["contacts"][3].update(geom="", body="RR_thigh"), "contacts[3].body",
     "no colliding sphere"),
    (lambda r: r.update(base="trunk"), "base", "not a body"),
    (lambda r: r.update(base="FL_hip"), "base", "free joint"),
    (lambda r: r.update(floor="ground"), "floor", "not a geom"),
    (lambda r: r.update(keyframe="crouch"), "keyframe", "no keyframe 'crouch'"),
])
def test_a_contact_or_name_that_cannot_be_resolved_is_blamed(tmp_path, mutate, field, words):
    folder = _folder(tmp_path, edit=mutate)
    with pytest.raises(ConfigError, match=words) as info:
        load_robot(str(folder))
    assert info.value.field == field


def test_two_planes_or_two_free_bodies_need_a_name(tmp_path):
    folder = _folder(tmp_path)
    scene = (folder / "scene.xml").read_text()
    (folder / "scene.xml").write_text(scene.replace(
        '<geom name="floor"', '<geom name="ramp" type="plane" size="1 1 0.05" pos="3 0 0"/>\n'
        '    <body name="ball" pos="0 2 0.1"><freejoint/><geom size="0.05"/></body>\n'
        '    <geom name="floor"'))
    with pytest.raises(ConfigError, match="2 free bodies") as info:
        load_robot(str(folder))
    assert info.value.field == "base"
    raw = yaml.safe_load((folder / "robot.yaml").read_text())
    raw["base"] = "base"
    (folder / "robot.yaml").write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="2 planes") as info:
        load_robot(str(folder))
    assert info.value.field == "floor"
    raw["floor"] = "floor"
    (folder / "robot.yaml").write_text(yaml.safe_dump(raw))
    sim = Simulation(robot=str(folder))
    assert sim.model.geom(sim.rm.floor_geom).name == "floor"


def test_the_time_step_is_the_sim_configs(tmp_path, capsys):
    robot = load_robot(str(GO2))
    assert robot.mj_model.opt.timestep == 0.002          # the model's (MuJoCo's default)
    sim = Simulation(robot=robot)
    assert sim.model.opt.timestep == 0.001 and sim.control_rate_hz == pytest.approx(1000.0)
    keep = tmp_path / "keep.yaml"
    keep.write_text("timestep: 0\n")
    sim = Simulation(robot=robot, config=str(keep))
    assert sim.model.opt.timestep == 0.002 and sim.control_rate_hz == pytest.approx(500.0)
    assert "runs the control loop every 2 ms" in capsys.readouterr().err


def test_a_collision_only_model_is_drawn_with_its_collision_group():
    assert hidden_groups(load_robot(str(GO2)).mj_model) == (3,)
    for name in ("wheel_biped", "quadruped"):
        assert hidden_groups(load_robot(name).mj_model) == ()


# ---- URDF import on a small robot made here --------------------------------------------

def _stl(path, size):
    """A binary STL box of half-size `size` [m]."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * size
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    data = b"\0" * 80 + struct.pack("<I", len(faces))
    for f in faces:
        data += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *corners[i])
                                                       for i in f) + b"\0\0"
    path.write_bytes(data)


INERTIA = '<inertia ixx="{0}" iyy="{0}" izz="{0}" ixy="0" ixz="0" iyz="0"/>'
MESHES = "package://hopper_description/meshes"
URDF = f"""\
<?xml version="1.0"?>
<robot name="hopper">
  <link name="trunk">
    <inertial><mass value="2.0"/>{INERTIA.format(0.01)}</inertial>
    <visual><geometry><mesh filename="{MESHES}/trunk.dae"/></geometry></visual>
    <collision><geometry><mesh filename="{MESHES}/trunk.stl"/></geometry></collision>
  </link>
  <joint name="hip" type="revolute">
    <parent link="trunk"/><child link="thigh"/><origin xyz="0 0 -0.05"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="12.5" velocity="20"/>
  </joint>
  <link name="thigh">
    <inertial><origin xyz="0 0 -0.1"/><mass value="0.3"/>{INERTIA.format(0.001)}</inertial>
    <collision><origin xyz="0 0 -0.1"/>
      <geometry><cylinder radius="0.01" length="0.2"/></geometry></collision>
  </link>
  <joint name="foot_joint" type="fixed">
    <parent link="thigh"/><child link="foot"/><origin xyz="0 0 -0.2"/>
  </joint>
  <link name="foot">
    <inertial><mass value="0.02"/>{INERTIA.format(1e-6)}</inertial>
    <collision><geometry><mesh filename="{MESHES}/foot.stl"/></geometry></collision>
  </link>
</robot>
"""


@pytest.fixture()
def hopper(tmp_path):
    """A one-legged URDF with package:// meshes (a Collada visual, STL collisions)."""
    meshes = tmp_path / "packages" / "hopper_description" / "meshes"
    meshes.mkdir(parents=True)
    _stl(meshes / "trunk.stl", 0.05)
    _stl(meshes / "foot.stl", 0.015)
    (meshes / "trunk.dae").write_text("<COLLADA/>")
    robot = tmp_path / "robot"
    robot.mkdir()
    (robot / "model.urdf").write_text(URDF)
    return robot


def test_a_urdf_gets_what_mujoco_needs(hopper, monkeypatch, capsys):
    with pytest.raises(ConfigError, match="package 'hopper_description'.*not installed") as info:
        model_import.load("model.urdf", hopper)
    assert info.value.field == "model"
    monkeypatch.setenv(model_import.PACKAGE_PATH_ENV, str(hopper.parent / "packages"))
    loaded = model_import.load("model.urdf", hopper, feet=["foot"])
    m = loaded.model
    assert loaded.urdf_path == str(hopper / "model.urdf") and loaded.floor == "floor"
    err = capsys.readouterr().err
    for words in ("dropped 1 visual meshes", "free joint added to the root link 'trunk'",
                  "1 motors added", "added the plane 'floor'", "foot meshes of foot",
                  "self-collision off"):
        assert words in err
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.body(1).name == "trunk"
    assert m.nu == 1 and m.actuator(0).name == "hip"
    np.testing.assert_allclose(m.actuator_ctrlrange[0], [-12.5, 12.5])
    foot = [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("foot").id]
    assert [m.geom_type[g] for g in foot] == [mujoco.mjtGeom.mjGEOM_SPHERE]
    assert m.geom_size[foot[0], 0] == pytest.approx(0.015, abs=1e-6)
    assert mujoco.mjtGeom.mjGEOM_MESH in m.geom_type          # the trunk's STL is kept
    robot_geoms = m.geom_bodyid != 0
    assert not m.geom_conaffinity[robot_geoms].any()         # the floor only
    # The same through robot.yaml `package_path` (relative to the robot folder).
    monkeypatch.delenv(model_import.PACKAGE_PATH_ENV)
    search = model_import.package_path_field("../packages", hopper)
    assert model_import.load("model.urdf", hopper, package_path=search).model.nu == 1


def test_package_uris_resolve_through_the_ament_index(tmp_path, monkeypatch):
    share = tmp_path / "prefix" / "share" / "my_robot" / "urdf"
    share.mkdir(parents=True)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "prefix"))
    assert model_import.resolve_uri("package://my_robot/urdf/x.urdf", tmp_path) == share / "x.urdf"


# ---- the jumps ---------------------------------------------------------------------------

def _plans(robot):
    planner = JumpPlanner(robot, load_planner_config())
    return {name: planner.solve(planner.create_spec(**kw)) for name, kw in JUMPS.items()}


@pytest.fixture(scope="module")
def go2_plans():
    return _plans(load_robot(str(GO2)))


def _check(plan, robot):
    result = run_jump(plan, keep_log=False, robot=robot, settle_time=1.0)
    assert result.success, result.failed
    assert result.landing_error <= 0.02
    assert abs(result.apex_error_rel) <= 0.05
    return result


@pytest.mark.parametrize("jump", JUMPS)
def test_the_menagerie_go2_jumps_as_scene(go2_plans, jump):
    _check(go2_plans[jump], str(GO2))


@pytest.mark.parametrize("jump", JUMPS)
def test_the_menagerie_go2_jumps_as_robot_file(go2_plans, go2_xml, jump):
    _check(go2_plans[jump], str(go2_xml))


@pytest.fixture(scope="module")
def go2_urdf():
    try:
        return load_robot("go2_urdf")
    except ConfigError as exc:
        if "not installed" in str(exc):
            pytest.skip(f"example-robot-data is not installed ({exc}); pip install "
                        f"example-robot-data==6.0.0")
        raise


def test_the_urdf_go2_loads_in_place(go2_urdf):
    assert go2_urdf.urdf_path.endswith("robots/go2_description/urdf/go2.urdf")
    assert "cmeel.prefix" in go2_urdf.urdf_path           # read where pip put it
    assert go2_urdf.mass == pytest.approx(16.085, abs=1e-3)
    assert go2_urdf.mj_model.nu == 12


@pytest.fixture(scope="module")
def urdf_plans(go2_urdf):
    return _plans(go2_urdf)


@pytest.mark.parametrize("jump", JUMPS)
def test_the_urdf_go2_jumps(go2_urdf, urdf_plans, jump):
    _check(urdf_plans[jump], go2_urdf)


def test_a_servo_on_a_leg_joint_is_refused(tmp_path):
    folder = _folder(tmp_path)
    text = (folder / "go2.xml").read_text()
    (folder / "go2.xml").write_text(text.replace(
        '<motor class="knee" name="FL_calf" joint="FL_calf_joint"/>',
        '<position class="knee" name="FL_calf" joint="FL_calf_joint" kp="50"/>'))
    with pytest.raises(ConfigError, match="'FL_calf' of joint 'FL_calf_joint' is not a motor") \
            as info:
        load_robot(str(folder))
    assert info.value.field == "contacts[0].geom"


def test_a_time_step_that_does_not_divide_the_control_tick_is_refused():
    from sim_bridge.config import load_sim_config

    cfg = load_sim_config()
    assert cfg.timestep == 0.001 and cfg.with_(timestep=0.0005).timestep == 0.0005
    with pytest.raises(ValueError, match="control_dt=0.001 is not a whole number"):
        cfg.with_(timestep=0.0007)
    with pytest.raises(ValueError, match="timestep=0.005 outside"):
        cfg.with_(timestep=0.005)


# ---- a URDF folder: the quadruped's twin -------------------------------------------------

def _urdf_of(model):
    """The URDF of a compiled MJCF robot, written here as a user would.

    Links with their inertia, hinges as revolute joints (limits, effort = motor ctrlrange,
    damping), the colliding spheres and boxes; armature has no place in URDF.
    """
    from scipy.spatial.transform import Rotation

    def origin(pos, quat):
        rpy = Rotation.from_quat([*quat[1:], quat[0]]).as_euler("xyz")
        return (f'<origin xyz="{" ".join(f"{v:.9g}" for v in pos)}" '
                f'rpy="{" ".join(f"{v:.9g}" for v in rpy)}"/>')

    motor = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
    out = [f'<robot name="{model.body(1).name}_twin">']
    for b in range(1, model.nbody):
        out.append(f'<link name="{model.body(b).name}"><inertial>'
                   f'{origin(model.body_ipos[b], model.body_iquat[b])}'
                   f'<mass value="{model.body_mass[b]:.9g}"/>'
                   f'<inertia ixx="{model.body_inertia[b, 0]:.9g}" iyy="'
                   f'{model.body_inertia[b, 1]:.9g}" izz="{model.body_inertia[b, 2]:.9g}" '
                   f'ixy="0" ixz="0" iyz="0"/></inertial>')
        for g in range(model.ngeom):
            if model.geom_bodyid[g] != b or not (model.geom_contype[g] or
                                                   model.geom_conaffinity[g]):
                continue
            size = model.geom_size[g]
            shape = (f'<sphere radius="{size[0]:.9g}"/>'
                     if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE else
                     f'<box size="{" ".join(f"{2 * v:.9g}" for v in size)}"/>')
            out.append(f'<collision>{origin(model.geom_pos[g], model.geom_quat[g])}'
                       f'<geometry>{shape}</geometry></collision>')
        out.append("</link>")
    for b in range(2, model.nbody):
        parent = model.body(int(model.body_parentid[b])).name
        head = (f'<parent link="{parent}"/><child link="{model.body(b).name}"/>'
                f'{origin(model.body_pos[b], model.body_quat[b])}')
        if model.body_jntnum[b]:
            j = int(model.body_jntadr[b])
            lo, hi = model.jnt_range[j]
            effort = float(np.max(np.abs(model.actuator_ctrlrange[motor[j]])))
            out.append(f'<joint name="{model.joint(j).name}" type="revolute">{head}'
                       f'<axis xyz="{" ".join(f"{v:.9g}" for v in model.jnt_axis[j])}"/>'
                       f'<limit lower="{lo:.9g}" upper="{hi:.9g}" effort="{effort:.9g}" '
                       f'velocity="30"/><dynamics damping="{model.dof_damping[j + 5]:.9g}"/>'
                       f'</joint>')
        else:
            out.append(f'<joint name="{model.body(b).name}_fixed" type="fixed">{head}</joint>')
    return "\n".join(out + ["</robot>"]) + "\n"


@pytest.fixture(scope="module")
def quadruped_twin(tmp_path_factory):
    """A URDF robot folder, model.urdf + robot.yaml, of the shipped quadruped."""
    from srb_jump_planner.resources import config_path

    folder = tmp_path_factory.mktemp("twin") / "quadruped_urdf"
    folder.mkdir()
    (folder / "model.urdf").write_text(_urdf_of(load_robot("quadruped").mj_model))
    raw = yaml.safe_load(config_path("robots", "quadruped", "robot.yaml").read_text())
    # URDF has no rotor inertia: robot.yaml gives the MJCF's (config/robots/quadruped).
    raw.update(name="quadruped_urdf", model="model.urdf",
               armature={"*_knee": 0.005, "*_abad": 0.0022, "*_hip": 0.0022})
    (folder / "robot.yaml").write_text(yaml.safe_dump(raw))
    return folder


def test_a_urdf_folder_plans_and_jumps_like_its_mjcf_twin(quadruped_twin):
    mjcf, urdf = load_robot("quadruped"), load_robot(str(quadruped_twin))
    assert urdf.urdf_path == str(quadruped_twin / "model.urdf")
    np.testing.assert_allclose(urdf.mj_model.dof_armature, mjcf.mj_model.dof_armature)
    assert urdf.mass == pytest.approx(mjcf.mass, rel=1e-9)
    np.testing.assert_allclose(urdf.inertia_matrix, mjcf.inertia_matrix, atol=1e-6)
    results = []
    for robot in (mjcf, urdf):
        planner = JumpPlanner(robot, load_planner_config())
        plan = planner.solve(planner.create_spec(height=0.12))
        results.append(_check(plan, robot))
    assert results[1].achieved_apex == pytest.approx(results[0].achieved_apex, abs=0.005)


def test_armature_is_for_urdf_models_and_must_match(quadruped_twin, tmp_path):
    with pytest.raises(ConfigError, match="URDF models only") as info:
        load_robot(str(_folder(tmp_path, armature={"*": 0.01})))
    assert info.value.field == "armature"
    folder = tmp_path / "twin"
    shutil.copytree(quadruped_twin, folder)
    raw = yaml.safe_load((folder / "robot.yaml").read_text())
    raw["armature"]["*_ankle"] = 0.001
    (folder / "robot.yaml").write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="matches no joint") as info:
        load_robot(str(folder))
    assert info.value.field == "armature.*_ankle"
