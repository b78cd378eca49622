"""Joint trajectories of plans: MuJoCo reproduces the contact points, τ is Jᵀf, files keep them.

Each check is against MuJoCo's own kinematics (qpos from the plan's attitude and joint angles,
the base placed so that the whole-robot CoM is the plan's), not against joint_plan's solver.
"""

import csv
import dataclasses
import functools
import json

import mujoco
import numpy as np
import pytest
from reference_plan import reference_plan
from test_planner_support import DEFAULT, FORWARD, TURN, plan, run_c_program

from srb_jump_planner import export
from srb_jump_planner.joint_plan import attach_joints, joint_names, joint_trajectory
from srb_jump_planner.plan import FORMAT, load_plan
from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot
from srb_jump_planner.rotation import euler_zyx_to_quat, rot_z, rotation_zyx
from srb_jump_planner.schedule import Phase

Z = np.array([0.0, 0.0, 1.0])
GOLDEN = "test/golden/default_vertical_plan.json"
REQUESTS = {"vertical": DEFAULT, "forward": FORWARD, "turn": TURN}
QUADRUPED_REQUESTS = {"vertical": (("height", 0.10),),
                      "forward": (("height", 0.10), ("forward", 0.30)),
                      "turn": (("height", 0.08), ("yaw", 1.57))}


@functools.cache
def robot(name):
    return load_robot(name)


@functools.cache
def quadruped_planner():
    return JumpPlanner(robot("quadruped"), load_planner_config(), build_default=False)


@functools.cache
def planned(robot_name, jump):
    """A solved plan with its joint trajectory (attached here, as the planner will)."""
    if robot_name == "wheel_biped":
        p = plan(REQUESTS[jump])
    else:
        planner = quadruped_planner()
        p = planner.solve(planner.create_spec(**dict(QUADRUPED_REQUESTS[jump])),
                          warm_start=False)
    return attach_joints(p, robot(robot_name))


CASES = [(r, j) for r in ("wheel_biped", "quadruped") for j in REQUESTS]


class Posed:
    """MuJoCo at a knot of a plan: attitude from euler, joints by name, CoM at the plan's."""

    def __init__(self, robot_name, p):
        self.robot = robot(robot_name)
        self.model = self.robot.mj_model
        self.data = mujoco.MjData(self.model)
        self.plan = p
        self.base = self.model.body("base").id
        self.qpos = [self.model.joint(n).qposadr[0] for n in p.joints.names]
        self.dofs = [self.model.joint(n).dofadr[0] for n in p.joints.names]
        self.bodies = [self.model.body(c.body).id for c in self.robot.contacts]
        self.radii = [_sphere_radius(self.model, b) for b in self.bodies]

    def at(self, k):
        m, d, p = self.model, self.data, self.plan
        d.qpos[:] = m.qpos0
        d.qpos[0:3] = 0.0
        d.qpos[3:7] = euler_zyx_to_quat(p.euler[k])
        d.qpos[self.qpos] = p.joints.position[k]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        d.qpos[0:3] = p.position[k] - d.subtree_com[self.base]  # base origin p − R c(q)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        return self

    @property
    def com(self):
        return self.data.subtree_com[self.base].copy()

    @property
    def rot(self):
        return self.data.xmat[self.base].reshape(3, 3).copy()

    def contact_points(self):
        return np.array([self.data.xpos[b] - r * Z for b, r in zip(self.bodies, self.radii)])

    def contact_jacobian(self, i):
        """Translational Jacobian (3 x nv) of contact i's point, on its body."""
        jac = np.zeros((3, self.model.nv))
        mujoco.mj_jac(self.model, self.data, jac, None, self.contact_points()[i], self.bodies[i])
        return jac


def _sphere_radius(model, body):
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == body and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE \
                and (model.geom_contype[g] or model.geom_conaffinity[g]):
            return float(model.geom_size[g, 0])
    raise AssertionError(f"body {body} has no collision sphere")


def plan_contacts(p, rob):
    """(N+1, C, 3) contact points: knot 0 the nominal stance under the CoM, then the plan's."""
    nominal = np.array([[c.nominal[0], c.nominal[1], 0.0] for c in rob.contacts])
    first = nominal @ rot_z(p.euler[0, 2]).T + [p.position[0, 0], p.position[0, 1], 0.0]
    return np.concatenate([first[None], p.foot_positions])


def stance_knots(p):
    stance = np.vstack([p.in_contact[:1], p.in_contact])
    return [k for k in range(p.n_knots + 1) if stance[k].all()]


def contact_residuals(robot_name, p):
    """Per stance knot and contact: MuJoCo's contact point − the plan's, in body axes (x, y, z)."""
    posed = Posed(robot_name, p)
    want = plan_contacts(p, posed.robot)
    out = {}
    for k in stance_knots(p):
        posed.at(k)
        assert np.allclose(posed.com, p.position[k], atol=1e-12)
        assert np.allclose(posed.rot, rotation_zyx(p.euler[k]), atol=1e-12)
        out[k] = (posed.contact_points() - want[k]) @ posed.rot  # rows: R^T (error)
    return out


# ---- kinematics: MuJoCo reproduces the plan -------------------------------------------------

@pytest.mark.parametrize("robot_name, jump", CASES)
def test_joint_angles_put_the_contacts_where_the_plan_has_them(robot_name, jump):
    p = planned(robot_name, jump)
    joints = p.joints
    assert joints.names == joint_names(robot(robot_name)) and joints.source == "ik"
    assert joints.position.shape == joints.velocity.shape == joints.effort.shape == \
        (p.n_knots + 1, len(joints.names))
    residuals = contact_residuals(robot_name, p)
    worst = max(float(np.linalg.norm(r, axis=1).max()) for r in residuals.values())
    print(f"{robot_name} {jump}: largest contact point residual {worst:.3g} m")
    assert worst == pytest.approx(joints.max_contact_error, abs=1e-9)
    if robot_name == "wheel_biped" and jump == "turn":
        # A planar hip-knee leg keeps its wheel 0.15 m beside the base: the turn's lateral
        # offsets (the body yaws over the wheels) are out of its reach; in the leg's plane
        # (body x, z) the plan is reproduced.
        in_plane = max(float(np.abs(r[:, [0, 2]]).max()) for r in residuals.values())
        assert in_plane <= 1e-6 and 1e-3 < worst < 0.03
    else:
        assert worst <= 1e-6
    # Within the joint ranges, leg hinges and wheels alike.
    model = robot(robot_name).mj_model
    for j, name in enumerate(joints.names):
        jid = model.joint(name).id
        if model.jnt_limited[jid]:
            lo, hi = model.jnt_range[jid]
            assert lo - 1e-12 <= joints.position[:, j].min() <= joints.position[:, j].max() \
                <= hi + 1e-12, name


@pytest.mark.parametrize("robot_name", ["wheel_biped", "quadruped"])
def test_flight_blends_from_the_takeoff_posture_to_the_touchdown_posture(robot_name):
    p = planned(robot_name, "forward")
    q = p.joints.position
    flight = np.flatnonzero(p.phase_index == Phase.FLIGHT) + 1  # knots of the flight
    before, after = flight[0] - 1, flight[-1] + 1
    legs = slice(0, sum(1 for n in p.joints.names if not n.endswith("wheel")))
    for k in flight:
        lo = np.minimum(q[before, legs], q[after, legs]) - 1e-12
        hi = np.maximum(q[before, legs], q[after, legs]) + 1e-12
        assert np.all((lo <= q[k, legs]) & (q[k, legs] <= hi)), k
    assert np.all(p.joints.effort[flight] == 0.0)   # massless legs carry nothing in the air


def test_wheels_roll_without_slipping():
    """A wheel's absolute turn about its axis times its radius is its contact point's roll."""
    p = planned("wheel_biped", "forward")
    posed = Posed("wheel_biped", p)
    rob = posed.robot
    want = plan_contacts(p, rob)
    rolled_any = 0.0
    for k in range(1, p.n_knots + 1):
        same = k == 1 or p.phase_index[k - 1] == p.phase_index[k - 2]
        if not (same and p.in_contact[k - 1].all() and (k == 1 or p.in_contact[k - 2].all())):
            continue
        frames = []
        for knot in (k - 1, k):
            posed.at(knot)
            frames.append([posed.data.xmat[b].reshape(3, 3).copy() for b in posed.bodies])
        for i, body in enumerate(posed.bodies):
            axis = frames[1][i] @ posed.model.jnt_axis[posed.model.body_jntadr[body]]
            quat, turn = np.zeros(4), np.zeros(3)
            mujoco.mju_mat2Quat(quat, (frames[1][i] @ frames[0][i].T).ravel())
            mujoco.mju_quat2Vel(turn, quat, 1.0)
            roll = (want[k, i] - want[k - 1, i]) @ np.cross(axis, Z)
            assert turn @ axis * posed.radii[i] == pytest.approx(roll, abs=1e-9), (k, i)
            rolled_any = max(rolled_any, abs(roll))
    assert rolled_any > 1e-3  # the forward jump does roll its wheels


# ---- torques ----------------------------------------------------------------------------------

@pytest.mark.parametrize("robot_name, jump", [("wheel_biped", "forward"),
                                              ("wheel_biped", "turn"),
                                              ("quadruped", "forward"),
                                              ("quadruped", "turn")])
def test_efforts_are_the_jacobian_transpose_of_the_planned_forces(robot_name, jump):
    """τ = −J(q)ᵀ f with MuJoCo's Jacobian at the contact point (the motors hold f)."""
    p = planned(robot_name, jump)
    posed = Posed(robot_name, p)
    push = np.flatnonzero(p.phase_index == Phase.PUSH) + 1
    landing = np.flatnonzero(p.phase_index == Phase.LANDING) + 1
    knots = [0, push[0], push[len(push) // 2], push[-1], landing[0], landing[-1]]
    loaded = 0.0
    for k in knots:
        posed.at(k)
        force = p.forces[max(k - 1, 0)]     # row 0 holds the force that acts from t = 0
        tau = np.zeros(posed.model.nv)
        for i in range(p.n_contacts):
            tau -= posed.contact_jacobian(i).T @ force[i]
        np.testing.assert_allclose(p.joints.effort[k], tau[posed.dofs], rtol=0, atol=1e-9,
                                   err_msg=f"knot {k}")
        loaded = max(loaded, float(np.abs(tau[posed.dofs]).max()))
    assert loaded > 1.0


def test_velocities_are_backward_differences_on_the_knot_times():
    p = planned("quadruped", "forward")
    q, dq = p.joints.position, p.joints.velocity
    assert np.all(dq[0] == 0.0)
    np.testing.assert_allclose(q[1:], q[:-1] + np.diff(p.t)[:, None] * dq[1:], rtol=0,
                               atol=1e-12)


# ---- where the joint angles come from ------------------------------------------------------

def test_the_nlp_joint_angles_are_taken_as_they_are():
    rob = robot("wheel_biped")
    p = plan(DEFAULT)
    ik = joint_trajectory(rob, p)
    legs = ik.position[:, :4] + 1e-3       # not a solution: it must not be replaced by one
    nlp = joint_trajectory(rob, p, q=legs)
    assert nlp.source == "nlp" and np.array_equal(nlp.position[:, :4], legs)
    assert nlp.max_contact_error > 1e-4
    assert attach_joints(p, rob, q=legs).joints.source == "nlp"
    with pytest.raises(ValueError, match=r"q: shape \(51, 6\), expected \(51, 4\)"):
        joint_trajectory(rob, p, q=ik.position)


def test_a_planning_only_robot_has_no_joints_and_a_foreign_plan_is_refused():
    rob = robot("wheel_biped")
    p = plan(DEFAULT)
    srb_only = dataclasses.replace(rob, mj_model=None)
    assert joint_trajectory(srb_only, p) is None and joint_names(srb_only) is None
    assert attach_joints(p, srb_only) is p
    with pytest.raises(ValueError, match="plan: contacts"):
        joint_trajectory(robot("quadruped"), p)
    with_joints = attach_joints(p, rob)
    assert attach_joints(with_joints, rob) is with_joints  # the planner's joints are kept


# ---- files and messages ---------------------------------------------------------------------

def test_version_1_files_load_without_joints_and_get_them_on_request():
    old = load_plan(GOLDEN)
    assert json.load(open(GOLDEN))["format"] == "srb_jump_plan/1" and old.joints is None
    ref = load_plan(reference_plan())
    assert ref.joints is None and ref.to_dict()["format"] == FORMAT
    # A /1 file of a known robot gets its joints computed: no file change needed.
    joined = attach_joints(old, robot("wheel_biped"))
    assert joined.joints.max_contact_error <= 1e-6
    # A /1 file that happens to hold a `joints` key does not have them (the key is /2's).
    data = joined.to_dict()
    assert load_plan(dict(data, format="srb_jump_plan/1")).joints is None


def test_version_2_round_trips_every_joint_array_through_json_csv_and_messages(tmp_path):
    from srb_jump_ros.msg_convert import joint_trajectory_msg, msg_to_plan, plan_to_msg

    p = planned("wheel_biped", "forward")
    joints = p.joints
    path = tmp_path / "plan.json"
    p.save_json(path)
    data = json.loads(path.read_text())
    assert data["format"] == FORMAT == "srb_jump_plan/2"
    assert set(data["joints"]) == {"names", "position", "velocity", "effort", "source",
                                   "max_contact_error"}
    back = load_plan(path)
    assert back.joints.names == joints.names and back.joints.source == "ik"
    for key in ("position", "velocity", "effort"):
        assert np.array_equal(getattr(back.joints, key), getattr(joints, key)), key
    assert back.to_dict() == p.to_dict()

    msg = plan_to_msg(p)
    assert list(msg.joint_names) == list(joints.names)
    again = msg_to_plan(msg)
    for key in ("position", "velocity", "effort"):
        assert np.array_equal(getattr(again.joints, key), getattr(joints, key)), key
    assert plan_to_msg(again).points == msg.points

    traj = joint_trajectory_msg(p)
    assert list(traj.joint_names) == list(joints.names) and len(traj.points) == p.n_knots + 1
    for k in (0, 7, p.n_knots):
        point = traj.points[k]
        t = point.time_from_start.sec + 1e-9 * point.time_from_start.nanosec
        assert t == pytest.approx(p.t[k], abs=1e-9)
        assert list(point.positions) == joints.position[k].tolist()
        assert list(point.velocities) == joints.velocity[k].tolist()
        assert list(point.effort) == joints.effort[k].tolist() and not point.accelerations
    assert joint_trajectory_msg(load_plan(GOLDEN)) is None

    csv_path = tmp_path / "plan.csv"
    export.write_csv(p, csv_path)
    with open(csv_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for j, name in enumerate(joints.names):
        for suffix, values in (("q", joints.position), ("dq", joints.velocity),
                               ("tau", joints.effort)):
            column = [float(row[f"{name}_{suffix}"]) for row in rows]
            assert column == values[:, j].tolist(), (name, suffix)


def test_bad_joint_blocks_and_messages_name_the_field():
    from srb_jump_ros.msg_convert import msg_to_plan, plan_to_msg

    data = planned("wheel_biped", "vertical").to_dict()
    joints = data["joints"]
    cases = [
        (dict(joints, position=joints["position"][:-1]),
         "field 'joints.position' has 50 entries, expected 51"),
        (dict(joints, effort=[row[:-1] for row in joints["effort"]]),
         r"field 'joints.effort' has shape \(51, 5\), expected \(51, 6\)"),
        (dict(joints, names=["a"] * 6), "joints.names has duplicate joint names"),
        (dict(joints, names=[]), "joints.names must be a list of 1..256 strings"),
        (dict(joints, source="guess"), "joints.source 'guess' is not one of nlp, ik"),
        ([1, 2], "field 'joints' is a list, not an object"),
    ]
    for block, words in cases:
        with pytest.raises(ValueError, match=words):
            load_plan(dict(data, joints=block))
    msg = plan_to_msg(load_plan(data))
    msg.points[3].joint_efforts = msg.points[3].joint_efforts[:-1]
    with pytest.raises(ValueError, match="point 3 has 5 joint_efforts, expected one per joint"):
        msg_to_plan(msg)
    msg.joint_names = []
    with pytest.raises(ValueError, match="point 0 has joint values but joint_names is empty"):
        msg_to_plan(msg)


def test_c_headers_hold_the_joint_arrays(tmp_path):
    p = planned("quadruped", "forward")
    joints = p.joints
    export.write_c_header(p, tmp_path / "plan.h")
    library = export.c_library_header_text([p, planned("quadruped", "turn")],
                                           [[0.10, 0.30, 0.0], [0.08, 0.0, 1.57]],
                                           [0.02, 0.1, 0.5])
    (tmp_path / "lib.h").write_text(library)
    lines = run_c_program(
        '#include <stdio.h>\n#include "plan.h"\n#include "lib.h"\n'
        "int main(void) {\n"
        "  int k, j;\n"
        '  printf("%d %d %s\\n", SRB_JUMP_PLAN_N_JOINTS, SRB_JUMP_LIBRARY_N_JOINTS,\n'
        "         srb_jump_plan_joint_names[SRB_JUMP_PLAN_JOINT_REAR_RIGHT_KNEE]);\n"
        "  for (k = 0; k <= SRB_JUMP_PLAN_N_KNOTS; ++k)\n"
        "    for (j = 0; j < SRB_JUMP_PLAN_N_JOINTS; ++j)\n"
        '      printf("%.17g %.17g %.17g\\n", srb_jump_plan_joint_position[k][j],\n'
        "             srb_jump_plan_joint_velocity[k][j], srb_jump_plan_joint_effort[k][j]);\n"
        '  printf("%.17g %s\\n", srb_jump_library_joint_effort[1][3][2],\n'
        "         srb_jump_library_joint_names[SRB_JUMP_LIBRARY_JOINT_FRONT_LEFT_HIP]);\n"
        "  return 0;\n}\n", tmp_path).splitlines()
    n_joints, n_library, name = lines[0].split()
    assert int(n_joints) == int(n_library) == 12 and name == "rear_right_knee"
    values = np.array([[float(v) for v in line.split()] for line in lines[1:-1]])
    assert np.array_equal(values.reshape(p.n_knots + 1, 12, 3),
                          np.stack([joints.position, joints.velocity, joints.effort], axis=2))
    effort, name = lines[-1].split()
    assert float(effort) == planned("quadruped", "turn").joints.effort[3, 2]
    assert name == "front_left_hip"
    # A plan without joints: no joint arrays, N_JOINTS 0 (C has no empty arrays).
    text = export.c_header_text(load_plan(GOLDEN))
    assert "#define SRB_JUMP_PLAN_N_JOINTS 0" in text
    assert "srb_jump_plan_joint_position[" not in text
    with pytest.raises(ValueError, match="the same joints in every plan"):
        export.c_library_header_text([p, dataclasses.replace(p, joints=None)],
                                     [[0.1, 0.3, 0.0], [0.1, 0.3, 0.0]], [1, 1, 1])


# ---- the inverse kinematics of all knots at once ---------------------------------------------

@pytest.mark.parametrize("robot_name", ["wheel_biped", "quadruped"])
def test_the_whole_body_com_of_the_legs_is_mujocos(robot_name):
    import casadi as ca

    from srb_jump_planner.joint_plan import _robot_joints
    rj = _robot_joints(robot(robot_name))
    q = ca.SX.sym("q", rj.n_legs)
    com = ca.Function("com", [q], [rj.com_expression(q)])
    lo = np.where(np.isfinite(rj.lower), rj.lower, -np.pi)
    hi = np.where(np.isfinite(rj.upper), rj.upper, np.pi)
    data = mujoco.MjData(rj.model)
    base = rj.model.body("base").id
    for s in np.random.default_rng(3).random((6, rj.n_legs)):
        qq = lo + s * (hi - lo)
        data.qpos[:] = rj.model.qpos0
        data.qpos[0:3], data.qpos[3:7] = 0.0, [1.0, 0.0, 0.0, 0.0]
        data.qpos[rj.leg_qpos] = qq
        mujoco.mj_kinematics(rj.model, data)
        mujoco.mj_comPos(rj.model, data)
        assert np.abs(np.asarray(com(qq)).ravel() - data.subtree_com[base]).max() < 1e-12


@pytest.mark.parametrize("robot_name, jump", [("wheel_biped", "forward"), ("wheel_biped", "turn"),
                                              ("quadruped", "forward")])
def test_all_knots_at_once_give_the_knot_by_knot_angles(robot_name, jump):
    from srb_jump_planner.joint_plan import _robot_joints
    rob = robot(robot_name)
    p = planned(robot_name, jump)
    rj = _robot_joints(rob)
    stance = np.vstack([p.in_contact[:1], p.in_contact])
    feet = np.concatenate([rj._initial_stance(p)[None], p.foot_positions])
    targets = feet - p.position[:, None, :]
    rots = np.array([rotation_zyx(e) for e in p.euler], dtype=float)
    seed = rj._stand_seed(float(p.position[0, 2]))
    at_once = rj._solve_all(rots, targets, stance, seed)
    q = seed
    for k in np.flatnonzero(stance.any(axis=1)):
        q = rj._solve(euler_zyx_to_quat(p.euler[k]), targets[k], np.flatnonzero(stance[k]), q,
                      np.zeros(len(rj.wheels)))
        assert np.abs(at_once[k] - q).max() < 1e-8, k
