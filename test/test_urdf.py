"""The URDF generated from an MJCF model: its frames are MuJoCo's, its joints /joint_states'.

Forward kinematics through the generated URDF's joint origins (srb_jump_planner.urdf.UrdfTree,
the computation sim_node's /tf makes) at random joint positions must give MuJoCo's body poses
(xpos, xmat) to 1e-9, for both shipped robots and for a model with what they lack: a joint
`ref`, a joint anchor off the body origin, two hinges on one body, a slide, an unnamed joint,
a body without a joint, a capsule and a mesh.
"""

import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from srb_jump_planner import urdf
from srb_jump_planner.robot import load_robot

ROBOTS = ("wheel_biped", "config/robots/quadruped")


def fk_error(model, text, seed):
    """Largest difference between URDF forward kinematics and MuJoCo's body poses."""
    tree = urdf.UrdfTree(text)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    data.qpos[:] = model.qpos0
    for j in range(model.njnt):
        adr = model.jnt_qposadr[j]
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            quat = rng.normal(size=4)
            data.qpos[adr:adr + 7] = [*rng.uniform(-1, 1, 3), *(quat / np.linalg.norm(quat))]
        elif model.jnt_type[j] in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-3.0, 3.0)
            data.qpos[adr] = rng.uniform(lo, hi)
    mujoco.mj_kinematics(model, data)
    index = {urdf.mjcf_joint_name(model, j): j for j in range(model.njnt)}
    q = [data.qpos[model.jnt_qposadr[index[name]]] for name in tree.moving_names]
    poses = tree.link_poses(q)
    root = urdf.root_body(model)
    base = urdf.Pose(data.xpos[root].copy(), data.xmat[root].reshape(3, 3).copy())
    worst = 0.0
    for b in range(1, model.nbody):
        if model.body_rootid[b] != root:
            continue
        # A link's frame sits at its body's last joint anchor (the body origin in most models).
        joints = range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])
        anchor = model.jnt_pos[joints[-1]] if len(joints) and b != root else np.zeros(3)
        rot = data.xmat[b].reshape(3, 3)
        pose = base * poses[urdf.body_name(model, b)]
        worst = max(worst, np.abs(pose.xyz - (data.xpos[b] + rot @ anchor)).max(),
                    np.abs(pose.rot - rot).max())
    return worst


@pytest.mark.parametrize("name", ROBOTS)
def test_fk_of_the_generated_urdf_is_mujocos(name):
    robot = load_robot(name)
    text = urdf.robot_description(robot)
    for seed in range(5):
        assert fk_error(robot.mj_model, text, seed) < 1e-9


@pytest.mark.parametrize("name", ROBOTS)
def test_generated_urdf_names_links_and_joints_as_the_model(name):
    robot = load_robot(name)
    model = robot.mj_model
    root = ET.fromstring(urdf.robot_description(robot))
    tree = urdf.UrdfTree(ET.tostring(root, encoding="unicode"))
    assert tree.root == "base_link"
    bodies = {model.body(b).name for b in range(1, model.nbody)}
    assert set(tree.links) == bodies | {"base_link"}
    # the moving joints are the actuated ones (each robot's joints all have motors)
    actuated = {model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu)}
    assert set(tree.moving_names) == actuated
    for el in root.findall("joint"):
        if el.get("type") == "fixed":
            continue
        j = model.joint(el.get("name"))
        limit = el.find("limit")
        a = next(a for a in range(model.nu) if model.actuator_trnid[a, 0] == j.id)
        assert float(limit.get("effort")) == pytest.approx(np.max(np.abs(
            model.actuator_ctrlrange[a])))
        if model.jnt_limited[j.id]:
            assert el.get("type") == "revolute"
            assert [float(limit.get("lower")), float(limit.get("upper"))] == \
                pytest.approx(model.jnt_range[j.id])
        else:
            assert el.get("type") == "continuous"
    # every link with mass carries it; collision and visual geometry are there
    masses = {el.get("name"): float(el.find("inertial/mass").get("value"))
              for el in root.findall("link") if el.find("inertial") is not None}
    assert sum(masses.values()) == pytest.approx(float(np.sum(model.body_mass)))
    assert root.findall("link/collision") and root.findall("link/visual")


def write_stl(path, vertices, faces):
    with open(path, "wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", len(faces)))
        for face in faces:
            f.write(struct.pack("<3f", 0, 0, 0))
            for i in face:
                f.write(struct.pack("<3f", *vertices[i]))
            f.write(b"\0\0")


BOX_FACES = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7),
             (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
ODD_MODEL = """
<mujoco model="odd">
  <compiler angle="radian" meshdir="meshes"/>
  <asset><mesh name="block" file="block.stl" scale="1 2 0.5"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="trunk" pos="0 0 1" euler="0.1 0.2 0.3">
      <freejoint/>
      <geom type="box" size="0.1 0.2 0.05"/>
      <body name="arm" pos="0.1 0 0" euler="0.3 -0.2 0.5">
        <joint name="shoulder" axis="0 1 1" pos="0.02 0.01 0" ref="0.4" range="-1 1"/>
        <joint axis="1 0 0" pos="0.05 0 0.03"/>
        <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02"/>
        <body name="slider" pos="0.2 0 0" quat="0.9 0.1 0.3 0.2">
          <joint name="slide" type="slide" axis="1 1 0" ref="0.05" range="-0.1 0.2"/>
          <geom type="mesh" mesh="block" pos="0.01 0 0" euler="0 0.4 0"/>
          <body name="tip" pos="0.05 0.02 0" euler="0 0 1"><geom type="sphere" size="0.01"/></body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="shoulder" ctrlrange="-2 2" gear="3"/></actuator>
</mujoco>
"""


@dataclass
class OddRobot:
    name: str
    mj_model: object
    model_path: str
    urdf_path: str | None = None


@pytest.fixture()
def odd_robot(tmp_path):
    (tmp_path / "meshes").mkdir()
    corners = np.array([[x, y, z] for x in (0, 0.2) for y in (0, 0.1) for z in (0, 0.05)])
    write_stl(tmp_path / "meshes" / "block.stl", corners + [0.1, 0.2, 0.3], BOX_FACES)
    path = tmp_path / "odd.xml"
    path.write_text(ODD_MODEL)
    return OddRobot("odd", mujoco.MjModel.from_xml_path(str(path)), str(path))


def test_fk_with_ref_anchors_two_hinges_a_slide_and_a_fixed_body(odd_robot):
    text = urdf.robot_description(odd_robot)
    for seed in range(5):
        assert fk_error(odd_robot.mj_model, text, seed) < 1e-9
    tree = urdf.UrdfTree(text)
    assert tree.moving_names == ["shoulder", "arm_joint2", "slide"]
    assert {j.child for j in tree.fixed} == {"trunk", "tip"}
    joints = {el.get("name"): el for el in ET.fromstring(text).findall("joint")}
    assert joints["shoulder"].find("limit").get("effort") == "6.0"  # ctrlrange x gear
    assert joints["arm_joint2"].get("type") == "continuous"
    assert joints["arm_joint2"].find("limit").get("effort") == "0"  # no actuator


def test_mesh_and_capsule_are_placed_as_mujoco_places_them(odd_robot):
    model = odd_robot.mj_model
    root = ET.fromstring(urdf.robot_description(odd_robot))
    links = {el.get("name"): el for el in root.findall("link")}
    # the capsule: a cylinder and a sphere at each end
    shapes = sorted(el.find("geometry")[0].tag for el in links["arm"].findall("visual"))
    assert shapes == ["cylinder", "sphere", "sphere"]
    (mesh,) = links["slider"].findall("visual/geometry/mesh")
    assert mesh.get("filename").startswith("file://") and mesh.get("filename").endswith(
        "meshes/block.stl")
    # the file's vertices through the URDF's origin and scale are MuJoCo's, in the link frame
    visual = links["slider"].find("visual")
    origin = visual.find("origin")
    pose = urdf.Pose(np.array([float(x) for x in origin.get("xyz").split()]),
                     urdf.rpy_matrix([float(x) for x in origin.get("rpy").split()]))
    scale = np.array([float(x) for x in mesh.get("scale").split()])
    corners = np.array([[x, y, z] for x in (0, 0.2) for y in (0, 0.1) for z in (0, 0.05)])
    file_vertices = (corners + [0.1, 0.2, 0.3]) * scale
    urdf_vertices = file_vertices @ pose.rot.T + pose.xyz
    g = next(g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH)
    geom = urdf.Pose.of(model.geom_pos[g], model.geom_quat[g])
    m = model.geom_dataid[g]
    verts = model.mesh_vert[model.mesh_vertadr[m]:model.mesh_vertadr[m] + model.mesh_vertnum[m]]
    mujoco_vertices = verts @ geom.rot.T + geom.xyz
    gaps = [np.min(np.linalg.norm(mujoco_vertices - v, axis=1)) for v in urdf_vertices]
    assert max(gaps) < 1e-6  # the STL's float32


def test_a_robot_folders_own_urdf_is_published_as_it_is(odd_robot, tmp_path):
    own = tmp_path / "robot.urdf"
    own.write_text('<robot name="own"><link name="base_link"/></robot>')
    odd_robot.urdf_path = str(own)
    assert urdf.robot_description(odd_robot) == own.read_text()


def test_urdf_tree_refuses_what_is_not_one_tree():
    with pytest.raises(ValueError, match="not XML"):
        urdf.UrdfTree("<robot")
    with pytest.raises(ValueError, match="2 root links"):
        urdf.UrdfTree('<robot name="r"><link name="a"/><link name="b"/></robot>')


@pytest.mark.parametrize("name", ROBOTS)
def test_the_skeleton_stands_on_mujocos_com(name):
    robot = load_robot(name)
    model = robot.mj_model
    tree = urdf.UrdfTree(urdf.robot_description(robot))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    data.qpos[:] = model.qpos0
    data.qpos[7:] += rng.uniform(-0.4, 0.4, model.nq - 7)
    quat = rng.normal(size=4)
    data.qpos[:7] = [0.2, -0.1, 0.4, *(quat / np.linalg.norm(quat))]
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    root = urdf.root_body(model)
    q = [data.qpos[model.joint(n).qposadr[0]] for n in tree.moving_names]
    segments = tree.skeleton(q, data.subtree_com[root], data.xmat[root].reshape(3, 3))
    for joint, (_, child) in zip(tree.joints, segments, strict=True):
        assert np.abs(child - data.xpos[model.body(joint.child).id]).max() < 1e-9
