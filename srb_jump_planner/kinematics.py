"""Leg kinematics from the MJCF model: contact positions, Jacobians and joint torques.

Per contact, the hinge chain from the floating base to the contact body (a wheel's own joint
excluded, as in `mjcf.find_legs`) is read once from the compiled MuJoCo model into plain
numbers (`LegKinematics`: bodies, hinges, ranges, torque limits). CasADi functions generated
from that tree give, in the frame of the base body:

- p(q): the contact body's origin (a wheel's centre, a point foot's sphere centre);
- J(q) = dp/dq and the joint axes (the rotational Jacobian);
- the joint torques that hold a ground force (sign convention in `LegKinematics.joint_torques`);
- the contact point, the sphere's lowest point along world z, for a base rotation R;
- the contact point relative to the robot's CoM (`offset_from_com`, with the base origin's
  offset from the CoM, `base_from_com`) and its inverse, a few damped Gauss-Newton steps
  (`inverse`), vectorised over knots.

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

IK_ITERATIONS = 8  # Gauss-Newton steps of `LegKinematics.inverse` (a guess, not a solve)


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
    the hinges in q order. The chain ends at the contact sphere's centre, `offset` from the
    contact body's origin in its frame (0 for a wheel and for a sphere at the origin).
    """

    contact: str            # contact name (robot description)
    body: str               # contact body (MJCF)
    radius: float           # its collision sphere [m]
    links: tuple            # of Link
    joints: tuple           # of Hinge
    offset: tuple = (0.0, 0.0, 0.0)     # the sphere's centre in the contact body's frame [m]

    @classmethod
    def from_model(cls, model, leg):
        """Read the chain of `leg` (an `mjcf.Leg`) from a compiled MuJoCo model."""
        base = leg.base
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
                   radius=float(leg.radius), links=tuple(links), joints=joints,
                   offset=tuple(float(v) for v in leg.offset))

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
        """Sphere centre, contact body orientation and hinge axes (columns), base frame."""
        frames, axes = self._walk(q)
        pos, rot = frames[-1]
        if any(self.offset):
            pos = pos + rot @ ca.DM(self.offset)
        return pos, rot, ca.horzcat(*axes)

    def _walk(self, q):
        """(origin, orientation) of every link (base frame) and the hinge axes, symbolic."""
        pos, rot = ca.SX.zeros(3), ca.SX.eye(3)
        axes = [None] * self.n_joints
        frames = []
        for link in self.links:
            pos = pos + rot @ ca.DM(link.pos)
            rot = rot @ ca.DM(_quat_matrix(link.quat))
            for j in link.joints:
                hinge = self.joints[j]
                anchor = pos + rot @ ca.DM(hinge.anchor)
                axes[j] = rot @ ca.DM(hinge.axis)
                rot = rot @ _hinge_matrix(hinge.axis, q[j] - hinge.ref)
                pos = anchor - rot @ ca.DM(hinge.anchor)  # the anchor stays where it is
            frames.append((pos, rot))
        return frames, axes

    def link_frames(self, q):
        """{link name: (origin, orientation)} in the base frame, for symbolic q (n)."""
        frames, _ = self._walk(q)
        return {link.name: frame for link, frame in zip(self.links, frames)}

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

    @property
    def contact_torque_function(self):
        """ca.Function (q, f, rot) -> tau (n): f at the contact point; see `joint_torques`."""
        return self._functions["contact_torques"]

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

    @cached_property
    def in_plane(self):
        """Whether the leg moves its contact body only in its base x-z plane (no abduction).

        True when every hinge turns about the base's lateral axis: then the contact's lateral
        offset is fixed by the model (`lateral_offset`) and the leg cannot move it sideways.
        """
        lo = np.where(np.isfinite(self.lower), self.lower, -np.pi)
        hi = np.where(np.isfinite(self.upper), self.upper, np.pi)
        return all(np.max(np.abs(self.jacobian(lo + s * (hi - lo))[1])) < 1e-12
                   for s in (0.2, 0.5, 0.8))

    def lateral_offset(self, base):
        """Lateral offset [m] from the CoM, base frame, of an in-plane leg's contact body."""
        q = np.where(np.isfinite(self.lower), 0.5 * (self.lower + self.upper), 0.0)
        return float(self.position(q)[1] + np.asarray(base, float)[1])

    def offset_from_com(self, q, rot, base):
        """Contact point relative to the robot's CoM in the base frame [m].

        contact_point(q, rot) + base, with `base` the base origin relative to the CoM in the
        base frame (`base_from_com`): what the SRB planner calls a contact's body offset.
        """
        point = self.contact_point(q, rot)
        return point + (ca.DM(base) if rt.is_symbolic(point) else np.asarray(base, float))

    def inverse(self, target, rot, seed, iterations=IK_ITERATIONS, margin=0.0):
        """Joint angles (K, n) that put the contact point at `target` (K, 3), base frame.

        target: contact points relative to the base origin (`contact_point`'s frame); rot:
        (K, 3, 3) base rotations (world from base); seed: (K, n) or (n,) start. Damped
        Gauss-Newton, steps clipped to 0.3 rad, kept `margin` inside the joint ranges; an
        unreachable target ends as close as the leg gets (least squares).
        """
        target = np.atleast_2d(np.asarray(target, dtype=float))
        k = target.shape[0]
        rot = np.broadcast_to(np.asarray(rot, dtype=float), (k, 3, 3))
        seed = np.broadcast_to(np.asarray(seed, dtype=float), (k, self.n_joints))
        step = self._ik_steps(int(iterations), float(margin)).map(k)
        out = step(seed.T, np.concatenate(list(rot), axis=1), target.T)
        return np.array(out.full()).T

    @cached_property
    def _ik_cache(self):
        return {}

    def _ik_steps(self, iterations, margin):
        key = (iterations, margin)
        if key not in self._ik_cache:
            q0 = ca.SX.sym("q0", self.n_joints)
            rot = ca.SX.sym("R", 3, 3)
            target = ca.SX.sym("target", 3)
            lo = np.where(np.isfinite(self.lower), self.lower + margin, -1e9)
            hi = np.where(np.isfinite(self.upper), self.upper - margin, 1e9)
            q = q0
            for _ in range(iterations):
                res = target - self._functions["contact_point"](q, rot)
                jac = self._functions["jacobian"](q)
                dq = ca.solve(jac.T @ jac + 1e-6 * ca.DM.eye(self.n_joints), jac.T @ res)
                q = ca.fmin(ca.fmax(q + ca.fmin(ca.fmax(dq, -0.3), 0.3), lo), hi)
            self._ik_cache[key] = ca.Function("leg_ik", [q0, rot, target], [q])
        return self._ik_cache[key]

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
                 for leg in mjcf.find_legs(model, robot.contacts, robot.base))


def joint_spans(legs):
    """Slices of each leg's joints in the stacked joint vector of all legs (contact order)."""
    ends = np.cumsum([0] + [leg.n_joints for leg in legs])
    return [slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:])]


def base_from_com(robot):
    """The base origin relative to the robot's CoM, base frame [m], at the default stand.

    The single rigid body is the robot at its default stand posture (where its mass and
    inertia are taken, `robot.mjcf`), so its CoM sits at this fixed offset from the base; the
    legs' own motion moves the true CoM by a few mm, which the SRB model leaves out.
    """
    stand = robot.stand_height.default
    _, base_z, com_xy = _stand(robot)
    return np.array([-com_xy[0], -com_xy[1], base_z - stand])


def stand_joints(robot):
    """The legs' joint angles at the default stand (all legs, contact order) [rad]."""
    return _stand(robot)[0]


def _stand(robot):
    if robot.mj_model is None:
        raise ConfigError("model", f"robot '{robot.name}' has no MJCF model: a planning-only "
                          f"description has no leg kinematics")
    return mjcf.robot_kinematics(robot).stand(robot.stand_height.default)
