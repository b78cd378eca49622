"""Joint trajectories of a plan: q, q̇ and feed-forward τ per knot for the robot's MJCF joints.

The SRB plan gives the whole-robot CoM p, the body attitude R = R(α) (the base body's frame)
and the contact points. The planner relates them by `contact.body_offset`: a contact point is
at R (body offset) from the CoM. With the legs' mass the CoM moves relative to the base as the
legs move, so the base origin is p − R c(q), c(q) the CoM in base axes, and a joint vector q
reproduces the plan when, for every contact i in stance,

    contact_point_i(q, R) − c(q) = Rᵀ (foot_i − p)        (both in base axes)

with contact_point_i the sphere's lowest point along world z (`kinematics.LegKinematics`).
`joint_trajectory` solves that per knot (Gauss-Newton within the joint ranges, from the stand
posture; all knots at once on the legs' kinematics with the whole-body CoM c(q) written from
the model's masses, equal to MuJoCo's to round-off; knot by knot on MuJoCo's kinematics, each
seeded from the one before, when some legs are in the air while others stand), or takes the
NLP's joint angles when it has them:

- knot 0 (the given initial state has no contact points in the plan) stands on the nominal
  stance under the CoM, where the planner's push starts;
- knots without a contact in stance (flight) blend from the last stance posture to the next
  one (smoothstep in time: the legs come to rest relative to the body at touchdown); the
  plan's contact points there are the touchdown points, not leg targets;
- a wheel's spin angle follows its rolling: the rolled distance / radius, less the turn of the
  leg about the wheel axis (the joint angle is relative to the leg); held in flight;
- q̇ by backward differences on the knot times, q̇(k) = (q(k) − q(k−1)) / dt(k), as the plan
  integrates p and α (q̇(0) = 0: the plan starts at rest);
- τ = `LegKinematics.joint_torques`(q, Rᵀ f, R) for the leg hinges of a contact in stance,
  r (a × z)·f for its wheel (a the wheel axis, world), 0 in flight (the SRB legs are massless).
  Row k uses the force of knot k, which acts over (t[k−1], t[k]]; row 0 the force of knot 1,
  the one acting from t = 0.

Joint order: the leg hinges of every contact in contact order (base to contact, as
`mjcf.Leg.joints`), then the wheels' spin joints in contact order. A planning-only robot (no
MJCF model) has no joint trajectory: None, not an error.

MuJoCo is imported only when a trajectory is computed.
"""

import collections
import functools
import threading
from dataclasses import replace

import numpy as np

from . import mjcf
from .errors import ConfigError
from .kinematics import leg_kinematics
from .plan import JointTrajectory
from .rotation import euler_zyx_to_quat, rot_z, rotation_zyx

IK_TOLERANCE = 1e-10    # contact point residual at which a knot's solve stops [m]
IK_ITERATIONS = 60      # Gauss-Newton steps per knot (a reachable knot takes 3..8)
MAX_STEP = 0.3          # largest joint step of one iteration [rad]
Z = np.array([0.0, 0.0, 1.0])

__all__ = ["attach_joints", "joint_names", "joint_trajectory", "prepare_joints"]


def joint_names(robot):
    """The joint names of `robot`'s joint trajectories (None for a planning-only robot)."""
    if robot.mj_model is None:
        return None
    return _robot_joints(robot).names


def prepare_joints(robot):
    """Read `robot`'s legs and build its inverse kinematics now (a server's start-up).

    The first joint trajectory then does not pay for it. Nothing for a planning-only robot.
    """
    if robot.mj_model is not None:
        rj = _robot_joints(robot)
        with rj.lock:
            rj._ik_terms  # noqa: B018 - builds the casadi Function


def attach_joints(plan, robot, q=None):
    """`plan` with its joint trajectory (`joint_trajectory`), a new JumpPlan.

    Unchanged for a robot without an MJCF model, and when the plan already has joints and no
    `q` is given (so a second call costs nothing).
    """
    if plan.joints is not None and q is None:
        return plan
    joints = joint_trajectory(robot, plan, q)
    return plan if joints is None else replace(plan, joints=joints)


def joint_trajectory(robot, plan, q=None):
    """The JointTrajectory of `plan` for `robot` (a RobotConfig), None without an MJCF model.

    q: the NLP's leg joint angles, (N+1, J_legs) in the order of `joint_names` without the
    wheels; None: inverse kinematics of the plan's contact points.
    ValueError names a plan that is not the robot's (contacts) or a q of the wrong shape.
    """
    if robot.mj_model is None:
        return None
    if tuple(plan.contact_names) != tuple(robot.contact_names):
        raise ValueError(f"plan: contacts {plan.contact_names} are not those of robot "
                         f"'{robot.name}' {list(robot.contact_names)}")
    rj = _robot_joints(robot)
    with rj.lock:
        return rj.trajectory(plan, q)


class _RobotJoints:
    """A robot's legs read once: chains, limits, MuJoCo addresses and a scratch MjData."""

    def __init__(self, robot):
        import mujoco

        self.robot = robot
        self.model = model = robot.mj_model
        self.legs = mjcf.find_legs(model, robot.contacts, robot.base)
        self.chains = leg_kinematics(robot)
        self.data = mujoco.MjData(model)
        self.lock = threading.Lock()
        self.base = self.legs[0].base
        self.spans = np.cumsum([0] + [len(leg.joints) for leg in self.legs])
        self.leg_qpos = np.concatenate([leg.qpos for leg in self.legs])
        self.leg_dof = np.concatenate([leg.dof for leg in self.legs])
        self.lower = np.concatenate([c.lower for c in self.chains])
        self.upper = np.concatenate([c.upper for c in self.chains])
        self.wheels = [i for i, leg in enumerate(self.legs) if leg.wheel_joint >= 0]
        self.names = tuple(n for c in self.chains for n in c.joint_names) + tuple(
            model.joint(self.legs[i].wheel_joint).name for i in self.wheels)
        self.kin = mjcf.robot_kinematics(robot)
        self._jac_com = np.zeros((3, model.nv))     # scratch Jacobians
        self._jac = np.zeros((3, model.nv))

    @property
    def n_legs(self):
        return int(self.spans[-1])

    # ---- kinematics of one posture -------------------------------------------------------

    def _pose(self, rot_quat, q_legs, wheels):
        """Put the base at the origin with attitude `rot_quat`, the joints at q; forward."""
        import mujoco

        d = self.data
        d.qpos[:] = self.model.qpos0
        d.qpos[3:7] = rot_quat
        d.qpos[self.leg_qpos] = q_legs
        for w, i in enumerate(self.wheels):
            d.qpos[self.legs[i].wheel_qpos] = wheels[w]
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        com = d.subtree_com[self.base].copy()
        points = np.array([d.geom_xpos[leg.geom] - leg.radius * Z for leg in self.legs])
        return com, points

    def _offsets(self, rot_quat, q_legs, wheels):
        """Contact points from the CoM (C x 3), world axes."""
        com, points = self._pose(rot_quat, q_legs, wheels)
        return points - com

    def _jacobian(self, stance):
        """d(contact − CoM)/dq of the stance contacts (3 S x J_legs), world axes."""
        import mujoco

        m, d = self.model, self.data
        jac_com, jac = self._jac_com, self._jac
        mujoco.mj_jacSubtreeCom(m, d, jac_com, self.base)
        rows = []
        for i in stance:
            # The lowest point moves with the sphere's centre (it is not a material point).
            leg = self.legs[i]
            mujoco.mj_jac(m, d, jac, None, d.geom_xpos[leg.geom], leg.body)
            rows.append((jac - jac_com)[:, self.leg_dof])
        return np.vstack(rows)

    # ---- inverse kinematics of all knots at once ------------------------------------------

    def _mass_terms(self):
        """The robot's mass as leg links carry it: (constant part, terms, total mass).

        constant: Σ m_b c_b [kg m] of the bodies fixed to the base (base frame); terms: per
        leg i {link: [(m_b, CoM of b in the link's frame)]} for the bodies a leg link carries.
        """
        import mujoco

        m, d = self.model, self.data
        d.qpos[:] = m.qpos0
        d.qpos[0:3], d.qpos[3:7] = 0.0, [1.0, 0.0, 0.0, 0.0]
        mujoco.mj_kinematics(m, d)
        carrier = {m.body(link.name).id: (i, link.name)
                   for i, chain in enumerate(self.chains) for link in chain.links}
        constant = np.zeros(3)
        terms = [collections.defaultdict(list) for _ in self.chains]
        total = 0.0
        for b in range(1, m.nbody):
            a = b
            while a not in carrier and a not in (self.base, 0):
                a = int(m.body_parentid[a])
            if a == 0 or m.body_mass[b] == 0.0:
                continue        # not the robot's, or massless
            mass = float(m.body_mass[b])
            total += mass
            if a in carrier:
                i, name = carrier[a]
                rot = d.xmat[a].reshape(3, 3)
                terms[i][name].append((mass, rot.T @ (d.xipos[b] - d.xpos[a])))
            else:
                constant += mass * d.xipos[b]
        return constant, terms, total

    def com_expression(self, q):
        """Whole-robot CoM in the base frame (base origin at 0) for symbolic leg joints q."""
        import casadi as ca

        constant, terms, total = self._mass_terms()
        com = ca.DM(constant)
        for i, chain in enumerate(self.chains):
            frames = chain.link_frames(q[int(self.spans[i]):int(self.spans[i + 1])])
            for name, bodies in terms[i].items():
                pos, rot = frames[name]
                for mass, offset in bodies:
                    com = com + mass * (pos + rot @ ca.DM(offset))
        return com / total

    @functools.cached_property
    def _ik_terms(self):
        """The stance legs' residual and its Jacobian at one knot (casadi Function).

        (q, R, target, on) -> (residual (3 C), d residual / dq (3 C x J)): target the contact
        points from the CoM in base axes (3 C), on the stance flags (C, 1 or 0). The
        whole-body CoM moves with every leg.
        """
        import casadi as ca

        c = len(self.chains)
        q = ca.SX.sym("q", self.n_legs)
        rot = ca.SX.sym("R", 3, 3)
        target = ca.SX.sym("target", 3 * c)
        on = ca.SX.sym("on", c)
        com = self.com_expression(q)
        rows = []
        for i, chain in enumerate(self.chains):
            span = slice(int(self.spans[i]), int(self.spans[i + 1]))
            point = chain.contact_point(q[span], rot)
            rows.append(on[i] * (point - com - target[3 * i:3 * i + 3]))
        res = ca.vertcat(*rows)
        return ca.Function("whole_body_ik_terms", [q, rot, target, on],
                           [res, ca.jacobian(res, q)])

    def _solve_all(self, rots, targets, stance, seed):
        """Leg joints (K, J) for K knots at once: `_solve` of every knot, from one seed.

        rots (K, 3, 3) world from base; targets (K, C, 3) contact points from the CoM, world
        axes; stance (K, C) flags; seed (J,). Knots without stance keep the seed. Projected
        Gauss-Newton as `_solve`: a leg in the air keeps its angles, a joint on its stop that
        the step pushes further is held there.
        """
        k, n = len(rots), self.n_legs
        terms = self._ik_terms.map(k)
        target_b = np.einsum("kji,kcj->kci", rots, targets).reshape(k, -1)  # Rᵀ per contact
        args = (np.hstack(list(rots)), target_b.T, stance.T.astype(float))
        legs = np.repeat(stance, np.diff(self.spans), axis=1)         # (K, J) joints that move
        q = np.tile(np.clip(seed, self.lower, self.upper), (k, 1))
        for _ in range(IK_ITERATIONS):
            res, jac = terms(q.T, *args)
            res = np.asarray(res).T                                      # (K, 3 C)
            if np.max(np.abs(res)) < IK_TOLERANCE:
                break
            jac = np.asarray(jac).reshape(-1, k, n).transpose(1, 0, 2)   # (K, 3 C, J)
            dq = _least_squares_step(jac, res, legs)
            held = ((q <= self.lower) & (dq < 0)) | ((q >= self.upper) & (dq > 0))
            again = held.any(axis=1)
            if again.any():
                dq[again] = _least_squares_step(jac, res, legs & ~held)[again]
            dq = np.clip(dq, -MAX_STEP, MAX_STEP)
            q = np.clip(q + dq, self.lower, self.upper)
            if np.max(np.abs(dq)) < 1e-13:
                break
        return q

    def _solve(self, rot_quat, targets, stance, seed, wheels):
        """Leg joints putting the stance contacts at `targets` (C x 3) from the CoM."""
        q = np.clip(seed, self.lower, self.upper)
        # Only the stance legs move; a leg in the air keeps its seed.
        legs = np.zeros(self.n_legs, dtype=bool)
        for i in stance:
            legs[self.spans[i]:self.spans[i + 1]] = True
        for _ in range(IK_ITERATIONS):
            res = (self._offsets(rot_quat, q, wheels) - targets)[stance].ravel()
            if np.max(np.abs(res)) < IK_TOLERANCE:
                break
            jac = self._jacobian(stance)
            free = legs.copy()
            step = np.zeros_like(q)
            step[free] = np.linalg.lstsq(jac[:, free], -res, rcond=1e-9)[0]
            # A joint on its stop that the step pushes further is held there (active set).
            held = ((q <= self.lower) & (step < 0)) | ((q >= self.upper) & (step > 0))
            if held.any():
                free &= ~held
                step[:] = 0.0
                step[free] = np.linalg.lstsq(jac[:, free], -res, rcond=1e-9)[0]
            step = np.clip(step, -MAX_STEP, MAX_STEP)
            q = np.clip(q + step, self.lower, self.upper)
            if np.max(np.abs(step)) < 1e-13:
                break
        return q

    def _stand_seed(self, height):
        try:
            return self.kin.stand(height)[0]
        except ConfigError:  # a stand the legs do not reach: the model's keyframe
            return self.kin.seed[self.leg_qpos]

    # ---- the trajectory ------------------------------------------------------------------

    def trajectory(self, plan, q):
        n = plan.n_knots
        stance = np.vstack([plan.in_contact[:1], plan.in_contact])  # (N+1, C); knot 0 stands
        quats = [euler_zyx_to_quat(e) for e in plan.euler]
        rots = [np.asarray(rotation_zyx(e), dtype=float) for e in plan.euler]
        feet = np.concatenate([self._initial_stance(plan)[None], plan.foot_positions])
        targets = feet - plan.position[:, None, :]      # contact from the CoM, world axes
        zero_wheels = np.zeros(len(self.wheels))
        if q is not None:
            q_legs = np.asarray(q, dtype=float)
            if q_legs.shape != (n + 1, self.n_legs):
                raise ValueError(f"q: shape {q_legs.shape}, expected ({n + 1}, {self.n_legs}) "
                                 f"(the leg joints {list(self.names[:self.n_legs])})")
            source = "nlp"
        else:
            seed = self._stand_seed(float(plan.position[0, 2]))
            if (stance.all(axis=1) | ~stance.any(axis=1)).all():
                # Every knot has all legs or none on the ground: all knots in one solve.
                q_legs = self._solve_all(np.asarray(rots), targets, stance, seed)
            else:
                # A leg in the air keeps its angles of the knot before: knot by knot.
                q_legs = np.zeros((n + 1, self.n_legs))
                for k in range(n + 1):
                    on = np.flatnonzero(stance[k])
                    if on.size:
                        seed = self._solve(quats[k], targets[k], on, seed, zero_wheels)
                    q_legs[k] = seed
            _blend_flight(q_legs, stance.any(axis=1), plan.t)
            source = "ik"
        # Forward pass: contact error, wheel axes and the legs' turn about them.
        error = 0.0
        axes = np.zeros((n + 1, len(self.wheels), 3))
        frames = np.zeros((n + 1, len(self.wheels), 3, 3))
        for k in range(n + 1):
            offsets = self._offsets(quats[k], q_legs[k], zero_wheels)
            on = stance[k]
            if on.any():
                error = max(error, float(np.max(np.linalg.norm(
                    (offsets - targets[k])[on], axis=1))))
            for w, i in enumerate(self.wheels):
                leg = self.legs[i]
                frame = self.data.xmat[leg.body].reshape(3, 3)   # at spin angle 0
                frames[k, w] = frame
                axes[k, w] = frame @ self.model.jnt_axis[leg.wheel_joint]
        spin = self._wheel_angles(plan, stance, feet, axes, frames)
        position = np.hstack([q_legs, spin])
        velocity = np.zeros_like(position)
        velocity[1:] = np.diff(position, axis=0) / np.diff(plan.t)[:, None]
        effort = self._efforts(plan, stance, q_legs, rots, axes)
        return JointTrajectory(names=self.names, position=position, velocity=velocity,
                               effort=effort, source=source, max_contact_error=error)

    def _initial_stance(self, plan):
        """Knot 0's contact points: the nominal stance under the CoM (the push's start)."""
        nominal = np.array([[c.nominal[0], c.nominal[1], 0.0] for c in self.robot.contacts])
        p0 = plan.position[0]
        feet = nominal @ rot_z(plan.euler[0, 2]).T + [p0[0], p0[1], 0.0]
        return feet

    def _wheel_angles(self, plan, stance, feet, axes, frames):
        """Spin angles (N+1, W): rolling / radius less the leg's turn about the wheel axis."""
        import mujoco

        n = plan.n_knots
        spin = np.zeros((n + 1, len(self.wheels)))
        for w, i in enumerate(self.wheels):
            radius = self.legs[i].radius
            for k in range(1, n + 1):
                rolling = stance[k, i] and stance[k - 1, i] and (
                    k == 1 or plan.phase_index[k - 1] == plan.phase_index[k - 2])
                if not rolling:
                    spin[k, w] = spin[k - 1, w]     # in the air or touching down
                    continue
                a = axes[k, w]
                track = _cross_z(a)              # the ground point moves r φ̇ (a × z)
                turn = (feet[k, i] - feet[k - 1, i]) @ track / (radius * (track @ track))
                # The leg's own turn about the axis is part of the wheel's absolute turn.
                quat = np.zeros(4)
                mujoco.mju_mat2Quat(quat, (frames[k, w] @ frames[k - 1, w].T).ravel())
                rotvec = np.zeros(3)
                mujoco.mju_quat2Vel(rotvec, quat, 1.0)
                spin[k, w] = spin[k - 1, w] + turn - rotvec @ a
        return spin

    def _efforts(self, plan, stance, q_legs, rots, axes):
        """Motor torques (N+1, J) holding each stance contact's planned force."""
        n = plan.n_knots
        effort = np.zeros((n + 1, len(self.names)))
        knot = np.maximum(np.arange(n + 1) - 1, 0)  # row 0: the force of knot 1, from t = 0
        rots = np.asarray(rots)
        for i, chain in enumerate(self.chains):
            rows = np.flatnonzero(stance.any(axis=1) & plan.in_contact[knot, i])
            if not rows.size:
                continue
            cols = slice(self.spans[i], self.spans[i + 1])
            f = plan.forces[knot[rows], i]
            f_base = np.einsum("kji,kj->ki", rots[rows], f)       # R^T f per knot
            # One call for all knots (a call costs more than the arithmetic).
            torques = chain.contact_torque_function.map(rows.size)
            out = torques(q_legs[rows, cols].T, f_base.T,
                          np.hstack(list(rots[rows])))
            effort[rows, cols] = np.asarray(out).T
        for w, i in enumerate(self.wheels):
            on = stance.any(axis=1) & plan.in_contact[knot, i]
            tangential = np.stack([axes[:, w, 1], -axes[:, w, 0], np.zeros(n + 1)], axis=1)
            effort[on, self.n_legs + w] = self.legs[i].radius * np.einsum(
                "kj,kj->k", tangential[on], plan.forces[knot[on], i])
        return effort


def _least_squares_step(jac, res, free):
    """Per knot the step dq of the `free` joints that best cancels `res` (K, J).

    jac (K, R, J), res (K, R), free (K, J) booleans; the others do not move.
    """
    jm = jac * free[:, None, :]
    lhs = np.einsum("kri,krj->kij", jm, jm) + 1e-12 * np.eye(jac.shape[2])
    return -np.linalg.solve(lhs, np.einsum("kri,kr->ki", jm, res)[..., None])[..., 0]


def _cross_z(a):
    """The cross product a × z (np.cross costs 10 µs a call)."""
    return np.array([a[1], -a[0], 0.0])


def _blend_flight(q, stance, t):
    """Knots without stance: smoothstep in time from the posture before to the one after."""
    k, n = 0, len(q)
    while k < n:
        if stance[k]:
            k += 1
            continue
        end = k
        while end < n and not stance[end]:
            end += 1
        before = q[k - 1] if k > 0 else q[end] if end < n else q[k]
        after = q[end] if end < n else before
        t0 = t[k - 1] if k > 0 else t[k]
        t1 = t[end] if end < n else t[end - 1]
        for j in range(k, end):
            s = (t[j] - t0) / (t1 - t0) if t1 > t0 else 1.0
            q[j] = before + (3 * s * s - 2 * s ** 3) * (after - before)
        k = end


_CACHE = collections.OrderedDict()     # (model id, contact bodies and stance) -> _RobotJoints
_CACHE_LOCK = threading.Lock()


def _robot_joints(robot):
    """The legs of a robot, read once per model and contact set (the 8 most recent kept).

    Keyed by the model's identity: the cached object holds the model, so the id is not reused
    while it is cached.
    """
    key = (id(robot.mj_model), tuple((c.name, c.body, c.geom, c.kind, tuple(c.nominal))
                                     for c in robot.contacts))
    with _CACHE_LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
        joints = _CACHE[key] = _RobotJoints(robot)
        while len(_CACHE) > 8:
            _CACHE.popitem(last=False)
        return joints
