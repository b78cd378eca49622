"""Leg kinematics from the MJCF model: contact positions, Jacobians and joint torques.

Per contact, the hinge chain from the floating base to the contact body (a wheel's own joint
excluded, as in `mjcf.find_legs`) is read once from the compiled MuJoCo model into plain
numbers (`LegKinematics`: bodies, hinges, ranges, torque limits). CasADi functions generated
from that tree give, in the frame of the base body:

- p(q): the contact body's origin (a wheel's centre, a point foot's sphere centre);
- J(q) = dp/dq and the joint axes (the rotational Jacobian);
- the joint torques that hold a ground force (sign convention in `LegKinematics.joint_torques`);
- the contact point, the sphere's lowest point along world z, for a base rotation R.

The functions are the one definition: called with CasADi symbols they build expressions, called
with NumPy arrays they return arrays. No MuJoCo at import: only `LegKinematics.from_model` reads
a compiled model, and the result holds no reference to it.

Units are SI: m, rad, N, N m. q are the leg's hinge positions as in MuJoCo's qpos, in the order
of `mjcf.Leg.joints` (that of `mjcf.Kinematics.stand`); a hinge turns by q - ref from its body's
rest frame (MJCF `ref`, 0 by default).
"""

import math
import re
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from . import mjcf
from . import rotation as rt
from .errors import ConfigError


@dataclass(frozen=True)
class Hinge:
    """One motorised hinge of a leg, as the MJCF model gives it."""

    name: str               # MJCF joint name
    axis: tuple             # unit axis in its body's frame
    anchor: tuple           # a point of the axis in its body's frame [m]
    ref: float              # qpos at which the body is in its rest frame [rad]
    range: tuple            # (lower, upper) [rad]; (-inf, inf) when not limited
    limited: bool
    torque_range: tuple     # (lower, upper) joint torque its motor can give [N m]
    qpos: int               # address in MuJoCo qpos
    dof: int                # address in MuJoCo qvel
    speed_limit: float | None = None    # [rad/s]; MJCF has none, a robot description may

    @property
    def torque_limit(self):
        """Largest torque magnitude the motor gives in both directions [N m]."""
        return min(-self.torque_range[0], self.torque_range[1])


@dataclass(frozen=True)
class Link:
    """A body on the path from the base to the contact body (with or without hinges)."""

    name: str
    pos: tuple              # origin in the parent body's frame [m]
    quat: tuple             # rest orientation relative to the parent (w, x, y, z)
    joints: tuple           # indices into LegKinematics.joints of its hinges, MJCF order


def _quat_matrix(quat):
    """Rotation matrix of a quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _hinge_matrix(axis, angle):
    """Rotation by `angle` about the unit `axis` (Rodrigues), on a CasADi angle."""
    k = ca.DM(rt.skew(axis))
    return ca.DM.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * (k @ k)


def _evaluate(function, args, vector):
    """CasADi in, CasADi out; otherwise NumPy arrays in, a NumPy array out."""
    if rt.is_symbolic(*args):
        return function(*args)
    out = function(*(np.asarray(a, dtype=float) for a in args)).full()
    return out[:, 0] if vector else out


@dataclass(frozen=True)
class LegKinematics:
    """The hinge chain base -> contact body of one contact, and its kinematics.

    links: every body from the base's child down to the contact body, in that order; joints:
    the hinges in q order. The chain ends at the contact body's origin.
    """

    contact: str            # contact name (robot description)
    body: str               # contact body (MJCF)
    radius: float           # its collision sphere [m]
    links: tuple            # of Link
    joints: tuple           # of Hinge

    @classmethod
    def from_model(cls, model, leg):
        """Read the chain of `leg` (an `mjcf.Leg`) from a compiled MuJoCo model."""
        base = model.body(mjcf.BASE_BODY).id
        path = []
        b = leg.body
        while b != base:
            path.append(b)
            b = int(model.body_parentid[b])
        order = {int(j): n for n, j in enumerate(leg.joints)}
        motor = dict(zip((int(j) for j in leg.joints), (int(a) for a in leg.actuators)))
        links = []
        for b in reversed(path):
            first = int(model.body_jntadr[b])
            on_body = []
            for j in range(first, first + int(model.body_jntnum[b])):
                if j in order:
                    on_body.append(order[j])
                elif np.any(model.jnt_pos[j] != 0.0):
                    # A joint left out of the chain (a wheel's spin) must not move the origin.
                    raise ConfigError(f"model.{model.joint(j).name}", "a wheel joint must turn "
                                      "about its body's origin (pos=\"0 0 0\")")
            links.append(Link(name=model.body(b).name, pos=_floats(model.body_pos[b]),
                              quat=_floats(model.body_quat[b]), joints=tuple(on_body)))
        joints = tuple(_hinge(model, int(j), motor[int(j)]) for j in leg.joints)
        return cls(contact=leg.contact, body=model.body(leg.body).name,
                   radius=float(leg.radius), links=tuple(links), joints=joints)

    # ---- plain numbers -------------------------------------------------------------------

    @property
    def n_joints(self):
        """Number of hinges n."""
        return len(self.joints)

    @property
    def joint_names(self):
        """MJCF joint names in q order."""
        return tuple(h.name for h in self.joints)

    @property
    def lower(self):
        """Lower joint limits [rad] (-inf where not limited)."""
        return np.array([h.range[0] for h in self.joints])

    @property
    def upper(self):
        """Upper joint limits [rad] (inf where not limited)."""
        return np.array([h.range[1] for h in self.joints])

    @property
    def torque_limits(self):
        """Symmetric joint torque limits [N m]."""
        return np.array([h.torque_limit for h in self.joints])

    @property
    def qpos(self):
        """MuJoCo qpos addresses of the hinges."""
        return np.array([h.qpos for h in self.joints])

    @property
    def dof(self):
        """MuJoCo dof (qvel) addresses of the hinges."""
        return np.array([h.dof for h in self.joints])

    # ---- the one definition ---------------------------------------------------------------

    def _chain(self, q):
        """Origin, orientation and hinge axes (columns) of the contact body, base frame."""
        pos, rot = ca.SX.zeros(3), ca.SX.eye(3)
        axes = [None] * self.n_joints
        for link in self.links:
            pos = pos + rot @ ca.DM(link.pos)
            rot = rot @ ca.DM(_quat_matrix(link.quat))
            for j in link.joints:
                hinge = self.joints[j]
                anchor = pos + rot @ ca.DM(hinge.anchor)
                axes[j] = rot @ ca.DM(hinge.axis)
                rot = rot @ _hinge_matrix(hinge.axis, q[j] - hinge.ref)
                pos = anchor - rot @ ca.DM(hinge.anchor)  # the anchor stays where it is
        return pos, rot, ca.horzcat(*axes)

    @cached_property
    def _functions(self):
        tag = "leg_" + re.sub(r"\W", "_", self.contact)
        q = ca.SX.sym("q", self.n_joints)
        force = ca.SX.sym("f", 3)
        rot = ca.SX.sym("R", 3, 3)
        pos, _, axes = self._chain(q)
        jac = ca.jacobian(pos, q)
        # R^T [0, 0, r]: world z in base axes is the third row of R (world from base).
        lowest = -self.radius * rot[2, :].T
        return {
            "position": ca.Function(f"{tag}_position", [q], [pos], ["q"], ["p"]),
            "jacobian": ca.Function(f"{tag}_jacobian", [q], [jac], ["q"], ["J"]),
            "axes": ca.Function(f"{tag}_axes", [q], [axes], ["q"], ["axes"]),
            "torques": ca.Function(f"{tag}_torques", [q, force], [-jac.T @ force],
                                   ["q", "f"], ["tau"]),
            "contact_point": ca.Function(f"{tag}_contact_point", [q, rot], [pos + lowest],
                                         ["q", "R"], ["p"]),
            # At the sphere's lowest point the force also has a moment about the origin.
            "contact_torques": ca.Function(
                f"{tag}_contact_torques", [q, force, rot],
                [-(jac.T @ force + axes.T @ ca.cross(lowest, force))], ["q", "f", "R"], ["tau"]),
        }

    @property
    def position_function(self):
        """ca.Function q (n) -> p (3): the contact body's origin in the base frame [m]."""
        return self._functions["position"]

    @property
    def jacobian_function(self):
        """ca.Function q (n) -> J (3 x n) = dp/dq, base frame [m/rad]."""
        return self._functions["jacobian"]

    @property
    def torque_function(self):
        """ca.Function (q, f) -> tau (n) = -J(q)^T f; see `joint_torques`."""
        return self._functions["torques"]

    def position(self, q):
        """The contact body's origin in the base frame [m]."""
        return _evaluate(self._functions["position"], (q,), vector=True)

    def jacobian(self, q):
        """dp/dq (3 x n), base frame: the linear velocity of the origin per joint speed."""
        return _evaluate(self._functions["jacobian"], (q,), vector=False)

    def axes(self, q):
        """Hinge axes in the base frame (3 x n): the rotational Jacobian of the contact body."""
        return _evaluate(self._functions["axes"], (q,), vector=False)

    def contact_point(self, q, rot):
        """Contact point in the base frame, FK(q) - R^T [0, 0, radius] [m].

        rot: the base's rotation (world from base); the point is the sphere's lowest in world z.
        """
        return _evaluate(self._functions["contact_point"], (q, rot), vector=True)

    def joint_torques(self, q, force, rot=None):
        """Motor torques [N m] that hold the ground's force `force` on the robot (base frame).

        Sign: tau = -J(q)^T f, the torques the motors must produce so that the ground pushes
        the robot with f (equivalently J^T of the force the foot exerts on the ground): in a
        static leg tau + J^T f = 0. rot=None: f acts at the contact body's origin; with the
        base rotation `rot` (world from base) it acts at the contact point and its moment about
        the origin, -(radius z_world) x f, loads the hinges too (a wheel's spin motor passes it
        on to the leg).
        """
        if rot is None:
            return _evaluate(self._functions["torques"], (q, force), vector=True)
        return _evaluate(self._functions["contact_torques"], (q, force, rot), vector=True)

    def max_force(self, q, direction, rot=None):
        """Largest ground force [N] along `direction` (base frame) within the torque limits.

        min over the hinges of limit / |tau per newton|; inf if no hinge is loaded (numeric).
        """
        direction = np.asarray(direction, dtype=float)
        per_newton = np.abs(self.joint_torques(q, direction / np.linalg.norm(direction), rot))
        with np.errstate(divide="ignore"):
            return float(np.min(self.torque_limits / per_newton))


def _floats(values):
    return tuple(float(v) for v in values)


def _torque_range(model, joint, actuator):
    """Joint torque range of a motor: the tightest of ctrl, actuator force and joint limits."""
    import mujoco
    lo, hi = -math.inf, math.inf
    gear = float(model.actuator_gear[actuator, 0])
    bounds = []
    # force = gain * ctrl for a motor (activation, if any, follows ctrl: filter dynamics)
    motor = (int(model.actuator_gaintype[actuator]) == int(mujoco.mjtGain.mjGAIN_FIXED)
             and int(model.actuator_biastype[actuator]) == int(mujoco.mjtBias.mjBIAS_NONE)
             and int(model.actuator_dyntype[actuator]) in (
                 int(mujoco.mjtDyn.mjDYN_NONE), int(mujoco.mjtDyn.mjDYN_FILTER),
                 int(mujoco.mjtDyn.mjDYN_FILTEREXACT)))
    if motor and model.actuator_ctrllimited[actuator]:
        gain = float(model.actuator_gainprm[actuator, 0])
        bounds.append(gear * gain * model.actuator_ctrlrange[actuator])
    if model.actuator_forcelimited[actuator]:
        bounds.append(gear * model.actuator_forcerange[actuator])
    if model.jnt_actfrclimited[joint]:
        bounds.append(model.jnt_actfrcrange[joint])
    for ends in bounds:
        lo, hi = max(lo, float(np.min(ends))), min(hi, float(np.max(ends)))
    return lo, hi


def _hinge(model, joint, actuator):
    limited = bool(model.jnt_limited[joint])
    rng = _floats(model.jnt_range[joint]) if limited else (-math.inf, math.inf)
    qpos = int(model.jnt_qposadr[joint])
    return Hinge(name=model.joint(joint).name, axis=_floats(model.jnt_axis[joint]),
                 anchor=_floats(model.jnt_pos[joint]), ref=float(model.qpos0[qpos]),
                 range=rng, limited=limited,
                 torque_range=_torque_range(model, joint, actuator), qpos=qpos,
                 dof=int(model.jnt_dofadr[joint]))


def leg_kinematics(robot):
    """One LegKinematics per contact of a robot description, in contact order.

    ConfigError for a planning-only description (no MJCF model, so no legs).
    """
    model = robot.mj_model
    if model is None:
        raise ConfigError("model", f"robot '{robot.name}' has no MJCF model: a planning-only "
                          f"description has no leg kinematics")
    return tuple(LegKinematics.from_model(model, leg)
                 for leg in mjcf.find_legs(model, robot.contacts))
