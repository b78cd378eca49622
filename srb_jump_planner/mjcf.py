"""A robot's MJCF model seen through its robot description: legs, stand postures, mass, inertia.

No ROS here, and MuJoCo is imported only when a model is read. The robot YAML names, per
contact, the MJCF body whose collision sphere touches the ground (a wheel or a round point
foot); everything else is read from the model:

- the contact point is that body's origin minus the sphere radius along world z;
- a wheel's joint is the hinge of the contact body itself, its torque limit the ctrlrange of the
  motor on that joint;
- a leg is the chain of hinge joints from the floating base down to the contact body;
- mass and the composite inertia about the CoM come from the bodies at the stand posture.

`Kinematics` solves stand postures (Gauss-Newton on the MuJoCo kinematics, seeded from the
model's `stand` keyframe): CoM at a height, base level (or pitched), each contact on the ground
at its nominal offset from the CoM where the leg can reach it.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .safe_io import check_mjcf

BASE_BODY = "base"
STAND_KEY = "stand"


@dataclass(frozen=True)
class Leg:
    """Indices of one contact's chain in the MuJoCo model."""

    contact: str
    body: int               # contact body (wheel or foot)
    radius: float           # collision sphere radius [m]
    geom: int               # collision sphere geom
    joints: tuple           # hinge joints base -> contact body, wheel joint excluded
    qpos: np.ndarray        # their qpos addresses
    dof: np.ndarray         # their dof addresses
    actuators: np.ndarray   # their motors (same order)
    wheel_joint: int = -1   # the wheel's hinge (wheels only)
    wheel_qpos: int = -1
    wheel_dof: int = -1
    wheel_actuator: int = -1
    wheel_torque: float = 0.0


def load_model(path):
    """Compile an MJCF file; ConfigError names the file and MuJoCo's message.

    The file and its <include>s are refused above safe_io.MAX_MJCF_BYTES each before MuJoCo
    reads them.
    """
    import mujoco
    path = Path(path)
    if not path.is_file():
        raise ConfigError("model", f"no such MJCF file '{path}'")
    check_mjcf(path, "model")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ConfigError("model", f"'{path.name}' does not compile: {exc}") from None


def model_name(model):
    """The `<mujoco model="...">` name."""
    return model.names[:model.names.index(b"\0")].decode()


def _actuator_of(model, joint):
    import mujoco
    for a in range(model.nu):
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and \
                model.actuator_trnid[a, 0] == joint:
            return a
    return -1


def _sphere(model, body, where):
    import mujoco
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == body and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE \
                and (model.geom_contype[g] or model.geom_conaffinity[g]):
            return g, float(model.geom_size[g, 0])
    raise ConfigError(where, "the body has no colliding sphere geom (the wheel or foot)")


def find_legs(model, contacts):
    """One `Leg` per contact (robot description order); ConfigError names a bad contact."""
    import mujoco
    try:
        base = model.body(BASE_BODY).id
    except KeyError:
        raise ConfigError("model", f"no body '{BASE_BODY}' (the floating base)") from None
    if model.body_jntnum[base] != 1 or model.jnt_type[model.body_jntadr[base]] != \
            mujoco.mjtJoint.mjJNT_FREE:
        raise ConfigError("model", f"body '{BASE_BODY}' must have exactly one free joint")
    legs = []
    for i, c in enumerate(contacts):
        where = f"contacts[{i}].body"
        try:
            body = model.body(c.body).id
        except KeyError:
            raise ConfigError(where, f"'{c.body}' is not a body of the model") from None
        geom, radius = _sphere(model, body, where)
        wheel = dict(wheel_joint=-1, wheel_qpos=-1, wheel_dof=-1, wheel_actuator=-1,
                     wheel_torque=0.0)
        chain = []
        b = body
        while b not in (base, 0):
            for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
                if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                    raise ConfigError(where, f"joint '{model.joint(j).name}' of the leg is "
                                      f"not a hinge")
                if b == body and c.rolls:
                    wheel["wheel_joint"] = j
                else:
                    chain.append(j)
            b = model.body_parentid[b]
        if b != base:
            raise ConfigError(where, f"'{c.body}' does not hang below '{BASE_BODY}'")
        chain.reverse()
        if c.rolls:
            j = wheel["wheel_joint"]
            if j < 0:
                raise ConfigError(where, f"wheel '{c.body}' has no hinge joint of its own")
            act = _actuator_of(model, j)
            if act < 0:
                raise ConfigError(where, f"wheel joint '{model.joint(j).name}' has no motor")
            wheel.update(wheel_qpos=int(model.jnt_qposadr[j]), wheel_dof=int(model.jnt_dofadr[j]),
                         wheel_actuator=act,
                         wheel_torque=float(np.max(np.abs(model.actuator_ctrlrange[act]))))
        acts = [_actuator_of(model, j) for j in chain]
        if not chain or min(acts) < 0:
            raise ConfigError(where, f"the leg of '{c.body}' needs motorised hinge joints")
        legs.append(Leg(contact=c.name, body=body, radius=radius, geom=geom,
                        joints=tuple(chain),
                        qpos=np.array([model.jnt_qposadr[j] for j in chain]),
                        dof=np.array([model.jnt_dofadr[j] for j in chain]),
                        actuators=np.array(acts), **wheel))
    return legs


class Kinematics:
    """Stand postures and composite inertia of a robot model (its own scratch MjData)."""

    def __init__(self, model, contacts):
        import mujoco
        self.model = model
        self.contacts = tuple(contacts)
        self.legs = find_legs(model, self.contacts)
        self.base_body = model.body(BASE_BODY).id
        self.data = mujoco.MjData(model)
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, STAND_KEY)
        self.seed = model.key_qpos[key].copy() if key >= 0 else model.qpos0.copy()
        self.leg_qpos = np.concatenate([leg.qpos for leg in self.legs])
        self.leg_range = model.jnt_range[np.concatenate([leg.joints for leg in self.legs])]
        self._cache = {}

    def contact_points(self, data):
        """World contact points (C x 3): each sphere's lowest point."""
        return np.array([data.xpos[leg.body] - [0.0, 0.0, leg.radius] for leg in self.legs])

    def _pose(self, q_legs, base_z, pitch):
        import mujoco
        m, d = self.model, self.data
        d.qpos[:] = self.seed
        d.qpos[0:3] = [0.0, 0.0, base_z]
        d.qpos[3:7] = [np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0]
        d.qpos[self.leg_qpos] = q_legs
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        return d.subtree_com[self.base_body].copy(), self.contact_points(d)

    def _residual(self, x, height, pitch):
        com, pts = self._pose(x[1:], x[0], pitch)
        res = [com[2] - height]
        for c, p in zip(self.contacts, pts):
            res.extend([p[0] - com[0] - c.nominal[0], p[1] - com[1] - c.nominal[1], p[2]])
        return np.array(res), com

    def stand(self, height, pitch=0.0):
        """Leg joint positions, base height [m] and CoM offset (x, y) from the base origin.

        CoM `height` above the ground, base pitched by `pitch` (0: level), every contact on
        the ground at its nominal (x, y) from the CoM (heading frame) as far as its leg reaches
        it (a planar leg keeps its lateral offset). Cached per mm and 0.005 rad.
        """
        key = (round(float(height), 3), round(float(pitch) / 0.005) * 0.005)
        if key in self._cache:
            return self._cache[key]
        height, pitch = key
        lo, hi = self.leg_range[:, 0], self.leg_range[:, 1]
        limited = self.model.jnt_limited[np.concatenate([leg.joints for leg in self.legs])] > 0
        x = np.concatenate([[height], self.seed[self.leg_qpos]])
        for _ in range(60):
            res, _ = self._residual(x, height, pitch)
            jac = np.empty((len(res), len(x)))
            for i in range(len(x)):
                dx = np.zeros(len(x))
                dx[i] = 1e-6
                jac[:, i] = (self._residual(x + dx, height, pitch)[0] - res) / 1e-6
            step = np.linalg.lstsq(jac, -res, rcond=1e-8)[0]
            x = x + np.clip(step, -0.3, 0.3)
            x[1:] = np.where(limited, np.clip(x[1:], lo, hi), x[1:])
            if np.max(np.abs(step)) < 1e-10:
                break
        res, com = self._residual(x, height, pitch)
        # Height and ground contact must hold exactly; the horizontal offsets as far as the
        # legs reach (least squares), within 1 cm.
        exact = np.concatenate([[res[0]], res[3::3]])
        if np.max(np.abs(exact)) > 1e-5 or np.max(np.abs(res)) > 0.01:
            raise ConfigError("stand_height", f"{height:.3f} m (pitch {pitch:.3f} rad) is not "
                              f"reachable by the legs (residual {np.max(np.abs(res)):.3g} m)")
        out = (x[1:].copy(), float(x[0]), com[:2].copy())
        self._cache[key] = out
        return out

    def feet_ik(self, offsets, seed, iterations=30):
        """Leg joints that put each contact at `offsets` (C x 3) from the CoM, body frame.

        Least squares per leg within the joint ranges, from `seed` (legs in contact order);
        a leg that cannot reach its offset ends as close as it gets.
        """
        lo, hi = self.leg_range[:, 0], self.leg_range[:, 1]
        limited = self.model.jnt_limited[np.concatenate([leg.joints for leg in self.legs])] > 0
        x = np.array(seed, dtype=float)
        offsets = np.asarray(offsets, dtype=float)
        spans = np.cumsum([0] + [len(leg.joints) for leg in self.legs])
        for _ in range(iterations):
            com, pts = self._pose(x, 0.0, 0.0)
            res = pts - com - offsets
            if np.max(np.abs(res)) < 1e-6:
                break
            step = np.zeros_like(x)
            for i in range(len(self.legs)):
                cols = range(spans[i], spans[i + 1])
                jac = np.empty((3, len(cols)))
                for n, c in enumerate(cols):
                    dx = x.copy()
                    dx[c] += 1e-6
                    com_d, pts_d = self._pose(dx, 0.0, 0.0)
                    jac[:, n] = ((pts_d[i] - com_d) - (pts[i] - com)) / 1e-6
                step[spans[i]:spans[i + 1]] = np.linalg.lstsq(jac, -res[i], rcond=1e-6)[0]
            x = x + np.clip(step, -0.3, 0.3)
            x = np.where(limited, np.clip(x, lo, hi), x)
        return x

    def stand_qpos(self, height, x=0.0, y=0.0, yaw=0.0, pitch=0.0, balanced=False):
        """Full qpos of the stand posture with the CoM at (x, y, height).

        pitch: base pitch [rad]. balanced=False keeps the level stand's joint angles (a tilted
        robot, CoM off its support); True re-solves the legs for the pitched base.
        """
        import mujoco
        q_legs, base_z, com_xy = self.stand(height, pitch if balanced else 0.0)
        q = self.seed.copy()
        cy, sy = np.cos(yaw), np.sin(yaw)
        q[0] = x - (cy * com_xy[0] - sy * com_xy[1])
        q[1] = y - (sy * com_xy[0] + cy * com_xy[1])
        q[2] = base_z - 0.0005
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]),
                           np.array([np.cos(pitch / 2), 0, np.sin(pitch / 2), 0]))
        q[3:7] = quat
        q[self.leg_qpos] = q_legs
        return q

    def composite_inertia(self, data=None):
        """Total mass and composite inertia about the CoM (world frame) of a state."""
        import mujoco
        m = self.model
        d = self.data if data is None else data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com = d.subtree_com[self.base_body]
        inertia = np.zeros((3, 3))
        for b in range(1, m.nbody):
            rot = d.ximat[b].reshape(3, 3)
            r = d.xipos[b] - com
            inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T \
                + m.body_mass[b] * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
        return float(np.sum(m.body_mass[1:])), inertia

    def stand_inertia(self, height):
        """Mass [kg] and composite body-frame inertia about the CoM [kg m^2] at a stand."""
        self.data.qpos[:] = self.stand_qpos(height)
        mass, inertia = self.composite_inertia(self.data)
        return mass, 0.5 * (inertia + inertia.T)  # level base: world axes = body axes
