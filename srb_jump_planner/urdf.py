"""The robot as URDF: generated from its MJCF model, and a URDF's frame tree as numbers.

`robot_description(robot)` is the text sim_node publishes on /robot_description: the robot
folder's own URDF when it has one (`robot.urdf_path`), else `urdf_from_mjcf` of its compiled
MJCF. `UrdfTree` reads any URDF and gives what robot_state_publisher computes: the fixed
joints' transforms once, and every moving joint's parent -> child transform from its position
(joint origin x motion), vectorised over the joints.

The generated URDF (REP 105 names):
- links are the MJCF bodies of the robot (the subtree of the free root body) with their mass
  and inertia (principal axes as the inertial origin's rpy); a massless `base_link` is the
  root, joined to the root body by a fixed joint (KDL wants a root without inertia), unless
  the root body is itself named `base_link`;
- joints are the hinges (`revolute`, or `continuous` without a range) and slides (`prismatic`),
  with the MJCF axis, the range as limits and the effort from the actuators on the joint
  (ctrlrange x gear x gain of a motor, forcerange, the joint's actuatorfrcrange: the smallest
  bound); MJCF has no velocity limit, so `velocity` is a large number. A body without a joint
  is a fixed joint; ball and free joints inside the robot are fixed too (URDF has no such
  joint). Joint names are the MJCF's (`mjcf_joint_name` names unnamed ones), so they match
  /joint_states. A joint's `ref` is folded into its origin: URDF angle = MJCF qpos;
- geoms that collide (contype or conaffinity set) are <collision>, geoms of the groups MuJoCo
  shows by default (0-2) are <visual>; a model with no visible geom shows its collision geoms.
  Boxes, spheres and cylinders are URDF primitives, a capsule is a cylinder and two spheres,
  an ellipsoid a sphere of its largest radius; a mesh is its file (file:// URI, with MuJoCo's
  re-centring of the vertices undone and its scale), left out when the file is missing;
  planes and height fields are left out.

No ROS and no MuJoCo import: the compiled model's arrays are read with NumPy.
"""

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError

BASE_LINK = "base_link"
VELOCITY_LIMIT = 1000.0  # [rad/s or m/s] the MJCF has none; URDF's <limit> needs one
MAX_URDF_BYTES = 20_000_000

# mjtGeom, mjtJoint, mjtTrn, mjtGain, mjtBias
_PLANE, _HFIELD, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = range(8)
_FREE, _BALL, _SLIDE, _HINGE = range(4)
_TRN_JOINT, _GAIN_FIXED, _BIAS_NONE = 0, 0, 0


# ------------------------------------------------------------------ rotations (w, x, y, z)
def quat_mul(a, b):
    """Hamilton product of quaternions (w, x, y, z); both may be (..., 4) arrays."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], -1)


def quat_matrix(q):
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def matrix_quat(r):
    """Unit quaternion (w, x, y, z, w >= 0) of a rotation matrix."""
    r = np.asarray(r, float)
    t = np.trace(r)
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 1e-300))
        q = [0.0] * 4
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.array(q) / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def rpy_matrix(rpy):
    """URDF rpy (fixed axes x, y, z): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_rpy(r):
    """URDF rpy of a rotation matrix (exact at pitch = +-pi/2 too)."""
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) < 1e-12:  # gimbal lock: roll folded into yaw
        return 0.0, pitch, math.atan2(-r[0, 1], r[1, 1])
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


@dataclass(frozen=True)
class Pose:
    """A rigid transform: translation and rotation matrix (child in parent)."""

    xyz: np.ndarray
    rot: np.ndarray

    @classmethod
    def of(cls, xyz=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)):
        """The pose of a translation and a quaternion (w, x, y, z)."""
        return cls(np.asarray(xyz, float), quat_matrix(quat))

    def __mul__(self, other):
        return Pose(self.xyz + self.rot @ other.xyz, self.rot @ other.rot)

    def inverse(self):
        """The parent in the child frame."""
        return Pose(-self.rot.T @ self.xyz, self.rot.T)


def _num(x):
    return repr(float(x)) if x != 0 else "0"


def _vec(v):
    return " ".join(_num(x) for x in v)


def _origin(parent, pose):
    if np.any(pose.xyz != 0) or np.any(pose.rot != np.eye(3)):
        ET.SubElement(parent, "origin", xyz=_vec(pose.xyz), rpy=_vec(matrix_rpy(pose.rot)))


# ------------------------------------------------------------------------ MJCF -> URDF
def _name(model, kind, i):
    from_adr = {"body": model.name_bodyadr, "jnt": model.name_jntadr,
                "mesh": model.name_meshadr}[kind]
    adr = int(from_adr[i])
    return model.names[adr:model.names.index(b"\0", adr)].decode()


def body_name(model, b):
    """The URDF link name of MJCF body `b` (its name, `body<b>` when unnamed)."""
    return _name(model, "body", b) or f"body{b}"


def mjcf_joint_name(model, j):
    """The URDF joint name of MJCF joint `j` (its name; unnamed: `<body>_joint<j>`)."""
    return _name(model, "jnt", j) or f"{body_name(model, int(model.jnt_bodyid[j]))}_joint{j}"


def root_body(model):
    """The robot's root: the world's child body with a free joint (the largest subtree)."""
    tops = [b for b in range(1, model.nbody) if model.body_parentid[b] == 0]
    if not tops:
        raise ConfigError("model", "the MJCF has no body below the world")
    free = [b for b in tops if model.body_jntnum[b] > 0
            and model.jnt_type[model.body_jntadr[b]] == _FREE]

    def size(b):
        return int(np.sum(model.body_rootid == b))

    return max(free or tops, key=size)


def _effort(model, j):
    """The joint's torque (force) bound from its actuators and actuatorfrcrange; 0 if none."""
    total = 0.0
    for a in range(model.nu):
        if model.actuator_trntype[a] != _TRN_JOINT or model.actuator_trnid[a, 0] != j:
            continue
        bounds = []
        if model.actuator_forcelimited[a]:
            bounds.append(float(np.max(np.abs(model.actuator_forcerange[a]))))
        if (model.actuator_ctrllimited[a] and model.actuator_gaintype[a] == _GAIN_FIXED
                and model.actuator_biastype[a] == _BIAS_NONE):
            bounds.append(float(np.max(np.abs(model.actuator_ctrlrange[a]))
                                * abs(model.actuator_gear[a, 0])
                                * abs(model.actuator_gainprm[a, 0])))
        total += min(bounds) if bounds else 0.0
    if model.jnt_actfrclimited[j]:
        total = min(total, float(np.max(np.abs(model.jnt_actfrcrange[j]))))
    return total


def _mesh_dir(model_path):
    """The folder the MJCF's mesh files are relative to (compiler meshdir / assetdir)."""
    if not model_path:
        return None
    path = Path(model_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return path.parent
    for compiler in root.iter("compiler"):
        sub = compiler.get("meshdir") or compiler.get("assetdir")
        if sub:
            return path.parent / sub
    return path.parent


def _geometry(parent, model, g, mesh_dir):
    """<geometry> children and the geom frame correction of geom g; None if not expressible."""
    kind, size = int(model.geom_type[g]), model.geom_size[g]
    geo = ET.SubElement(parent, "geometry")
    if kind == _BOX:
        ET.SubElement(geo, "box", size=_vec(2 * size))
    elif kind == _SPHERE:
        ET.SubElement(geo, "sphere", radius=_num(size[0]))
    elif kind == _ELLIPSOID:
        ET.SubElement(geo, "sphere", radius=_num(max(size)))
    elif kind in (_CYLINDER, _CAPSULE):
        ET.SubElement(geo, "cylinder", radius=_num(size[0]), length=_num(2 * size[1]))
    elif kind == _MESH:
        m = int(model.geom_dataid[g])
        adr = int(model.mesh_pathadr[m])
        rel = model.paths[adr:model.paths.index(b"\0", adr)].decode() if adr >= 0 else ""
        file = (Path(rel) if Path(rel).is_absolute() else Path(mesh_dir or ".") / rel) \
            if rel else None
        if file is None or not file.is_file():
            return None
        ET.SubElement(geo, "mesh", filename=file.resolve().as_uri(),
                      scale=_vec(model.mesh_scale[m]))
        # MuJoCo moves a mesh's vertices to its inertial frame and the geom with them.
        return Pose.of(model.mesh_pos[m], model.mesh_quat[m]).inverse()
    else:
        return None
    return Pose.of()


def _add_geom(link, tag, model, g, frame, mesh_dir, rgba=None):
    """<visual>/<collision> elements of geom g in the link frame (a capsule is three)."""
    pose = frame * Pose.of(model.geom_pos[g], model.geom_quat[g])
    parts = [(pose, None)]
    if model.geom_type[g] == _CAPSULE:
        r, half = model.geom_size[g][:2]
        for end in (-half, half):
            parts.append((pose * Pose.of((0.0, 0.0, end)), r))
    for i, (part_pose, sphere) in enumerate(parts):
        el = ET.Element(tag)
        if sphere is None:
            fix = _geometry(el, model, g, mesh_dir)
            if fix is None:
                return
            part_pose = part_pose * fix
        else:
            ET.SubElement(ET.SubElement(el, "geometry"), "sphere", radius=_num(sphere))
        geo = el.find("geometry")
        el.remove(geo)
        _origin(el, part_pose)
        el.append(geo)
        if rgba is not None:
            mat = ET.SubElement(el, "material", name=f"geom{g}_{i}")
            ET.SubElement(mat, "color", rgba=" ".join(f"{x:.6g}" for x in rgba))
        link.append(el)


def _rgba(model, g):
    m = int(model.geom_matid[g])
    return model.mat_rgba[m] if m >= 0 else model.geom_rgba[g]


def urdf_from_mjcf(model, name="robot", model_path=None):
    """URDF text of the robot in a compiled MuJoCo model (see the module docstring)."""
    root = root_body(model)
    bodies = [b for b in range(1, model.nbody) if model.body_rootid[b] == root]
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in set(bodies)]
    visible = [g for g in geoms if model.geom_group[g] <= 2 and model.geom_rgba[g][3] > 0]
    collide = {g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]}
    visual = set(visible) if visible else set(collide)
    mesh_dir = _mesh_dir(model_path)
    robot = ET.Element("robot", name=name)
    source = f" {Path(model_path).name}" if model_path else ""
    robot.append(ET.Comment(f" generated from the MJCF model{source} by srb_jump_planner.urdf "))
    root_name = body_name(model, root)
    if root_name != BASE_LINK:
        ET.SubElement(robot, "link", name=BASE_LINK)
        joint = ET.SubElement(robot, "joint", name=f"{BASE_LINK}_to_{root_name}", type="fixed")
        ET.SubElement(joint, "parent", link=BASE_LINK)
        ET.SubElement(joint, "child", link=root_name)
    shift = {}  # body -> its link frame in the body frame (at the last joint's anchor)
    for b in bodies:
        bname = body_name(model, b)
        first = int(model.body_jntadr[b])
        joints = [] if b == root else [
            j for j in range(first, first + int(model.body_jntnum[b]))
            if model.jnt_type[j] in (_HINGE, _SLIDE)]
        parent_link = None
        if b != root:
            pb = int(model.body_parentid[b])
            parent_link = body_name(model, pb)
            offset = shift[pb].inverse() * Pose.of(model.body_pos[b], model.body_quat[b])
        anchor = Pose.of()
        for i, j in enumerate(joints):
            last = i == len(joints) - 1
            child = bname if last else f"{bname}__{mjcf_joint_name(model, j)}"
            if not last:
                ET.SubElement(robot, "link", name=child)
            jpos = np.asarray(model.jnt_pos[j], float)
            axis = np.asarray(model.jnt_axis[j], float)
            ref = float(model.qpos0[model.jnt_qposadr[j]])
            if model.jnt_type[j] == _HINGE:
                motion = Pose(np.zeros(3), quat_matrix([math.cos(-ref / 2),
                                                        *(axis * math.sin(-ref / 2))]))
            else:
                motion = Pose(-ref * axis, np.eye(3))
            origin = offset * Pose(jpos - anchor.xyz, np.eye(3)) * motion
            anchor = Pose(jpos, np.eye(3))
            limited = bool(model.jnt_limited[j])
            kind = ("revolute" if limited else "continuous") if model.jnt_type[j] == _HINGE \
                else "prismatic"
            el = ET.SubElement(robot, "joint", name=mjcf_joint_name(model, j), type=kind)
            _origin(el, origin)
            ET.SubElement(el, "parent", link=parent_link)
            ET.SubElement(el, "child", link=child)
            ET.SubElement(el, "axis", xyz=_vec(axis))
            lim = {"effort": _num(_effort(model, j)), "velocity": _num(VELOCITY_LIMIT)}
            if limited or kind == "prismatic":
                lo, hi = model.jnt_range[j] if limited else (-1e3, 1e3)
                lim.update(lower=_num(lo), upper=_num(hi))
            ET.SubElement(el, "limit", **lim)
            damping = model.dof_damping[model.jnt_dofadr[j]]
            if damping:
                ET.SubElement(el, "dynamics", damping=_num(damping))
            parent_link, offset = child, Pose.of()
        if b != root and not joints:
            el = ET.SubElement(robot, "joint", name=f"{bname}_fixed", type="fixed")
            _origin(el, offset)
            ET.SubElement(el, "parent", link=parent_link)
            ET.SubElement(el, "child", link=bname)
        shift[b] = anchor
        link = ET.SubElement(robot, "link", name=bname)
        frame = anchor.inverse()  # body frame -> link frame
        if model.body_mass[b] > 0:
            inertial = ET.SubElement(link, "inertial")
            _origin(inertial, frame * Pose.of(model.body_ipos[b], model.body_iquat[b]))
            ET.SubElement(inertial, "mass", value=_num(model.body_mass[b]))
            ix, iy, iz = model.body_inertia[b]
            ET.SubElement(inertial, "inertia", ixx=_num(ix), ixy="0", ixz="0", iyy=_num(iy),
                          iyz="0", izz=_num(iz))
        for g in geoms:
            if model.geom_bodyid[g] != b:
                continue
            if g in visual:
                _add_geom(link, "visual", model, g, frame, mesh_dir, _rgba(model, g))
            if g in collide:
                _add_geom(link, "collision", model, g, frame, mesh_dir)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def robot_description(robot):
    """The robot's URDF text: the folder's own (`robot.urdf_path`) or one made from its MJCF."""
    path = getattr(robot, "urdf_path", None)
    if path:
        from .safe_io import read_bounded

        return read_bounded(path, MAX_URDF_BYTES, "robot URDF").decode()
    model = getattr(robot, "mj_model", None)
    if model is None:
        raise ConfigError("model", f"robot '{robot.name}' has neither a URDF nor an MJCF model "
                                   f"to describe it")
    return urdf_from_mjcf(model, robot.name, getattr(robot, "model_path", None))


# ------------------------------------------------------------------------- URDF -> frames
@dataclass(frozen=True)
class Joint:
    """One URDF joint: its type, links, origin (translation, quaternion w x y z) and axis."""

    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    quat: np.ndarray
    axis: np.ndarray


def _floats(text, n, default):
    if text is None:
        return np.array(default, float)
    values = [float(x) for x in text.split()]
    if len(values) != n:
        raise ValueError(f"'{text}' has {len(values)} numbers, needs {n}")
    return np.array(values)


class UrdfTree:
    """A URDF's links and joints, and its transforms as robot_state_publisher computes them.

    `root` is the link that is nobody's child; `fixed` the fixed joints (and floating/planar
    ones, at their origin); `moving` the revolute, continuous and prismatic joints, in file
    order, whose `transforms(positions)` are parent -> child: origin x motion (a rotation by the
    position about the axis, or a translation along it).
    """

    MOVING = ("revolute", "continuous", "prismatic")

    def __init__(self, text):
        try:
            root = ET.fromstring(text)
        except ET.ParseError as exc:
            raise ValueError(f"robot description: not XML ({exc})") from None
        if root.tag != "robot":
            raise ValueError(f"robot description: root element <{root.tag}>, not <robot>")
        self.name = root.get("name", "")
        self.links = [link.get("name") for link in root.findall("link")]
        joints = []
        for el in root.findall("joint"):
            origin = el.find("origin")
            axis = el.find("axis")
            rpy = _floats(origin.get("rpy") if origin is not None else None, 3, (0, 0, 0))
            a = _floats(axis.get("xyz") if axis is not None else None, 3, (1, 0, 0))
            joints.append(Joint(
                name=el.get("name"), type=el.get("type"), parent=el.find("parent").get("link"),
                child=el.find("child").get("link"),
                xyz=_floats(origin.get("xyz") if origin is not None else None, 3, (0, 0, 0)),
                quat=matrix_quat(rpy_matrix(rpy)), axis=a / np.linalg.norm(a)))
        self.joints = joints
        # (mass, centre in the link frame) of every link with an <inertial>
        self.inertials = {}
        for link in root.findall("link"):
            inertial, mass = link.find("inertial"), link.find("inertial/mass")
            if inertial is not None and mass is not None and float(mass.get("value", 0)) > 0:
                origin = inertial.find("origin")
                self.inertials[link.get("name")] = (float(mass.get("value")), _floats(
                    origin.get("xyz") if origin is not None else None, 3, (0, 0, 0)))
        children = {j.child for j in joints}
        roots = [name for name in self.links if name not in children]
        if len(roots) != 1:
            raise ValueError(f"robot description: {len(roots)} root links {roots[:5]}, needs 1")
        self.root = roots[0]
        self.fixed = [j for j in joints if j.type not in self.MOVING]
        self.moving = [j for j in joints if j.type in self.MOVING]
        self.moving_names = [j.name for j in self.moving]
        m = self.moving
        self._xyz = np.array([j.xyz for j in m]).reshape(-1, 3)
        # origin x (cos(q/2), axis sin(q/2)) = _cos cos(q/2) + _sin sin(q/2): the quaternion
        # product is linear in the motion's quaternion, so its two columns are precomputed
        origin = np.array([j.quat for j in m]).reshape(-1, 4)
        axis = np.array([np.concatenate([[0.0], j.axis]) for j in m]).reshape(-1, 4)
        self._cos, self._sin = origin, quat_mul(origin, axis)
        self._turns = np.array([j.type != "prismatic" for j in m], float)
        # a prismatic joint moves along its axis expressed in the parent frame
        self._slide_dir = np.array([quat_matrix(j.quat) @ j.axis if j.type == "prismatic"
                                    else np.zeros(3) for j in m]).reshape(-1, 3)

    def transforms(self, positions):
        """Translations (n, 3) and quaternions (n, 4; w x y z) of the moving joints."""
        q = np.asarray(positions, float)
        half = (0.5 * q * self._turns)[:, None]
        quat = self._cos * np.cos(half) + self._sin * np.sin(half)
        xyz = self._xyz + self._slide_dir * q[:, None]
        return xyz, quat

    def link_poses(self, positions):
        """Every link's pose in the root frame (name -> Pose): forward kinematics, for tests."""
        xyz, quat = self.transforms(positions)
        step = {j.child: (j.parent, Pose.of(j.xyz, j.quat)) for j in self.fixed}
        step.update({j.child: (j.parent, Pose.of(xyz[i], quat[i]))
                     for i, j in enumerate(self.moving)})
        poses = {self.root: Pose.of()}

        def pose(link):
            if link not in poses:
                parent, rel = step[link]
                poses[link] = pose(parent) * rel
            return poses[link]

        for link in self.links:
            pose(link)
        return poses

    def com(self, poses):
        """The CoM of the links with mass in the root frame, from `link_poses`."""
        total = sum(m for m, _ in self.inertials.values())
        if total <= 0:
            return np.zeros(3)
        return sum(m * (poses[name].xyz + poses[name].rot @ c)
                   for name, (m, c) in self.inertials.items()) / total

    def skeleton(self, positions, com, rot):
        """Segments (n, 2, 3) from each joint's parent link origin to its child's (world).

        The robot is placed with its CoM at `com` and the root's attitude `rot`.
        """
        poses = self.link_poses(positions)
        root = Pose(np.asarray(com, float) - rot @ self.com(poses), np.asarray(rot, float))
        return np.array([[(root * poses[j.parent]).xyz, (root * poses[j.child]).xyz]
                         for j in self.joints]).reshape(-1, 2, 3)
