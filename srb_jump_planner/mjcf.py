"""A robot's MJCF model seen through its robot description: legs, stand postures, mass, inertia.

No ROS here, and MuJoCo is imported only when a model is read. The robot YAML names, per
contact, the collision sphere that touches the ground (a wheel or a round point foot): a geom
(`geom: FL`) or a body (`body: FL_calf`, whose one colliding sphere it is); everything else is
read from the model:

- the contact point is the sphere's centre (its position in its body, e.g. Menagerie's foot
  spheres sit 0.213 m below the calf's origin) minus its radius along world z;
- a wheel's joint is the hinge of the sphere's body itself, its torque limit the ctrlrange of
  the motor on that joint; a wheel's sphere is centred on its body's origin;
- a leg is the chain of hinge joints from the floating base down to the sphere's body;
- the floating base is the body under the world with a free joint (`find_base`), the floor
  the plane geom of the world body (`find_floor`), unless the YAML names them;
- mass and the composite inertia about the CoM come from the bodies at the stand posture.

`Kinematics` solves stand postures (Gauss-Newton on the MuJoCo kinematics, seeded from the
model's `stand` keyframe or the one the YAML names): CoM at a height, base level (or pitched),
each contact on the ground at its nominal offset from the CoM where the leg can reach it.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .safe_io import check_mjcf

STAND_KEY = "stand"


@dataclass(frozen=True)
class Leg:
    """Indices of one contact's chain in the MuJoCo model."""

    contact: str
    body: int               # contact body (wheel or foot): the sphere's body
    radius: float           # collision sphere radius [m]
    geom: int               # collision sphere geom
    base: int               # the floating base body the chain hangs from
    joints: tuple           # hinge joints base -> contact body, wheel joint excluded
    qpos: np.ndarray        # their qpos addresses
    dof: np.ndarray         # their dof addresses
    actuators: np.ndarray   # their motors (same order)
    wheel_joint: int = -1   # the wheel's hinge (wheels only)
    wheel_qpos: int = -1
    wheel_dof: int = -1
    wheel_actuator: int = -1
    wheel_torque: float = 0.0
    offset: tuple = (0.0, 0.0, 0.0)     # the sphere's centre in its body's frame [m]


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


def _colliding(model, g):
    return bool(model.geom_contype[g] or model.geom_conaffinity[g])


def _name(model, obj, i):
    import mujoco
    return mujoco.mj_id2name(model, obj, i) or f"#{i}"


def find_base(model, name=""):
    """Body id of the floating base: body `name`, else the world's one free body.

    ConfigError("base", ...) when there is none, more than one or a bad one.
    """
    import mujoco
    free = mujoco.mjtJoint.mjJNT_FREE

    def has_free(b):
        return model.body_jntnum[b] == 1 and model.jnt_type[model.body_jntadr[b]] == free

    if name:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if b < 0:
            raise ConfigError("base", f"'{name}' is not a body of the model")
        if not has_free(b):
            raise ConfigError("base", f"body '{name}' must have exactly one free joint")
        if model.body_jntadr[b] != 0:
            raise ConfigError("base", f"the free joint of '{name}' must be the model's first "
                              f"joint (qpos 0..6)")
        return b
    roots = [b for b in range(1, model.nbody) if model.body_parentid[b] == 0 and has_free(b)]
    if len(roots) != 1:
        names = ", ".join(_name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in roots)
        raise ConfigError("base", "the model has no body with a free joint under the world "
                          "(the floating base)" if not roots else
                          f"the model has {len(roots)} free bodies ({names}); name the robot's "
                          f"base with `base:`")
    b = roots[0]
    if model.body_jntadr[b] != 0:
        raise ConfigError("base", f"the free joint of '{_name(model, mujoco.mjtObj.mjOBJ_BODY, b)}'"
                          f" must be the model's first joint (qpos 0..6)")
    return b


def find_floor(model, name=""):
    """Geom id of the floor: geom `name`, else the world body's one plane (-1: none).

    ConfigError("floor", ...) for a bad name or several planes.
    """
    import mujoco
    if name:
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if g < 0:
            raise ConfigError("floor", f"'{name}' is not a geom of the model")
        if not _colliding(model, g):
            raise ConfigError("floor", f"geom '{name}' does not collide (contype/conaffinity 0)")
        return g
    planes = [g for g in range(model.ngeom) if model.geom_bodyid[g] == 0
              and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE and _colliding(model, g)]
    if len(planes) > 1:
        names = ", ".join(_name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in planes)
        raise ConfigError("floor", f"the world has {len(planes)} planes ({names}); name the "
                          f"floor with `floor:`")
    return planes[0] if planes else -1


def base_geoms(model, base):
    """The colliding geoms of the base body (their floor contact is a fall)."""
    return tuple(g for g in range(model.ngeom)
                 if model.geom_bodyid[g] == base and _colliding(model, g))


def _sphere(model, c, where):
    """(body, geom, radius) of a contact's collision sphere: its `geom`, else its body's."""
    import mujoco
    sphere = mujoco.mjtGeom.mjGEOM_SPHERE
    if c.geom:
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, c.geom)
        if g < 0:
            raise ConfigError(where + "geom", f"'{c.geom}' is not a geom of the model")
        if model.geom_type[g] != sphere:
            raise ConfigError(where + "geom", f"geom '{c.geom}' is not a sphere (the wheel or "
                              f"foot must be one)")
        if not _colliding(model, g):
            raise ConfigError(where + "geom", f"geom '{c.geom}' does not collide "
                              f"(contype/conaffinity 0)")
        body = int(model.geom_bodyid[g])
        if c.body and _name(model, mujoco.mjtObj.mjOBJ_BODY, body) != c.body:
            raise ConfigError(where + "geom", f"geom '{c.geom}' is on body "
                              f"'{_name(model, mujoco.mjtObj.mjOBJ_BODY, body)}', not on "
                              f"'{c.body}'")
        return body, g, float(model.geom_size[g, 0])
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, c.body)
    if body < 0:
        raise ConfigError(where + "body", f"'{c.body}' is not a body of the model")
    spheres = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body
               and model.geom_type[g] == sphere and _colliding(model, g)]
    if not spheres:
        raise ConfigError(where + "body", f"body '{c.body}' has no colliding sphere geom (the "
                          f"wheel or foot); name the sphere with `geom:`")
    if len(spheres) > 1:
        names = ", ".join(_name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in spheres)
        raise ConfigError(where + "body", f"body '{c.body}' has {len(spheres)} colliding "
                          f"spheres ({names}); name the contact's with `geom:`")
    return body, spheres[0], float(model.geom_size[spheres[0], 0])


def find_legs(model, contacts, base=""):
    """One `Leg` per contact (robot description order); ConfigError names a bad contact.

    base: the floating base's body name ("" finds it, see `find_base`).
    """
    import mujoco
    base = find_base(model, base)
    base_name = _name(model, mujoco.mjtObj.mjOBJ_BODY, base)
    legs = []
    for i, c in enumerate(contacts):
        prefix = f"contacts[{i}]."
        where = prefix + ("geom" if c.geom else "body")
        body, geom, radius = _sphere(model, c, prefix)
        body_name = _name(model, mujoco.mjtObj.mjOBJ_BODY, body)
        offset = tuple(float(v) for v in model.geom_pos[geom])
        wheel = dict(wheel_joint=-1, wheel_qpos=-1, wheel_dof=-1, wheel_actuator=-1,
                     wheel_torque=0.0)
        chain = []
        b = body
        while b not in (base, 0):
            if not model.body(b).name:
                raise ConfigError(where, f"body #{b} of the leg of '{body_name}' has no name "
                                  f"(plans and joint states name the leg's bodies and joints)")
            for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
                if not model.joint(j).name:
                    raise ConfigError(where, f"joint #{j} of the leg of '{body_name}' has no "
                                      f"name (plans and joint states name the joints)")
                if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                    raise ConfigError(where, f"joint '{model.joint(j).name}' of the leg is "
                                      f"not a hinge")
                if b == body and c.rolls:
                    wheel["wheel_joint"] = j
                else:
                    chain.append(j)
            b = model.body_parentid[b]
        if b != base:
            raise ConfigError(where, f"'{body_name}' does not hang below the base "
                              f"'{base_name}'")
        chain.reverse()
        if c.rolls:
            j = wheel["wheel_joint"]
            if j < 0:
                raise ConfigError(where, f"wheel '{body_name}' has no hinge joint of its own")
            if np.any(np.abs(offset) > 1e-9):
                raise ConfigError(where, f"a wheel's sphere must be centred on its body "
                                  f"'{body_name}' (pos=\"0 0 0\"), not at {offset}")
            act = _actuator_of(model, j)
            if act < 0:
                raise ConfigError(where, f"wheel joint '{model.joint(j).name}' has no motor")
            wheel.update(wheel_qpos=int(model.jnt_qposadr[j]), wheel_dof=int(model.jnt_dofadr[j]),
                         wheel_actuator=act,
                         wheel_torque=float(np.max(np.abs(model.actuator_ctrlrange[act]))))
        acts = [_actuator_of(model, j) for j in chain]
        for j, a in zip(chain + [wheel["wheel_joint"]], acts + [wheel["wheel_actuator"]]):
            if a >= 0 and (model.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_NONE
                           or model.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED):
                act = _name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
                raise ConfigError(where, f"the actuator '{act}' of joint "
                                  f"'{model.joint(j).name}' is not a motor (a position or "
                                  f"velocity servo); the controller commands torques")
        if not chain or min(acts) < 0:
            bare = [model.joint(j).name for j, a in zip(chain, acts) if a < 0]
            raise ConfigError(where, f"the leg of '{body_name}' needs motorised hinge joints"
                              + (f" (no motor on {', '.join(bare)})" if bare else
                                 " (it has no hinge)"))
        legs.append(Leg(contact=c.name, body=body, radius=radius, geom=geom, base=base,
                        joints=tuple(chain),
                        qpos=np.array([model.jnt_qposadr[j] for j in chain]),
                        dof=np.array([model.jnt_dofadr[j] for j in chain]),
                        actuators=np.array(acts), offset=offset, **wheel))
    return legs


def robot_kinematics(robot):
    """`Kinematics` of a robot description's model (its base and keyframe)."""
    return Kinematics(robot.mj_model, robot.contacts, robot.base, robot.keyframe)


class Kinematics:
    """Stand postures and composite inertia of a robot model (its own scratch MjData)."""

    def __init__(self, model, contacts, base="", keyframe=""):
        import mujoco
        self.model = model
        self.contacts = tuple(contacts)
        self.legs = find_legs(model, self.contacts, base)
        self.base_body = find_base(model, base)
        self.data = mujoco.MjData(model)
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe or STAND_KEY)
        if keyframe and key < 0:
            raise ConfigError("keyframe", f"the model has no keyframe '{keyframe}'")
        self.seed = model.key_qpos[key].copy() if key >= 0 else model.qpos0.copy()
        self._geoms = np.array([leg.geom for leg in self.legs])
        self._drop = np.array([[0.0, 0.0, leg.radius] for leg in self.legs])
        self.leg_qpos = np.concatenate([leg.qpos for leg in self.legs])
        self.leg_range = model.jnt_range[np.concatenate([leg.joints for leg in self.legs])]
        self._limited = model.jnt_limited[np.concatenate([leg.joints for leg in self.legs])] > 0
        self._cache = {}
        self._last_height = self._height_key = None

    def contact_points(self, data):
        """World contact points (C x 3): each sphere's lowest point (centre less radius)."""
        return data.geom_xpos[self._geoms] - self._drop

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

    def _residual_jacobian(self, x, height, pitch):
        """The residual at x and its forward-difference Jacobian (steps of 1e-6)."""
        res, _ = self._residual(x, height, pitch)
        jac = np.empty((len(res), len(x)))
        for i in range(len(x)):
            dx = np.zeros(len(x))
            dx[i] = 1e-6
            jac[:, i] = (self._residual(x + dx, height, pitch)[0] - res) / 1e-6
        return res, jac

    def _solve_stand(self, x, height, pitch):
        """Gauss-Newton from x = [base height, leg joints] on the stand's residual."""
        lo, hi = self.leg_range[:, 0], self.leg_range[:, 1]
        limited = self._limited
        lstsq, minimum, maximum = np.linalg.lstsq, np.minimum, np.maximum
        for _ in range(60):
            res, jac = self._residual_jacobian(x, height, pitch)
            step = lstsq(jac, -res, rcond=1e-8)[0]
            # np.clip's values, without its per-call overhead
            x = x + minimum(maximum(step, -0.3), 0.3)
            x[1:] = np.where(limited, minimum(maximum(x[1:], lo), hi), x[1:])
            if np.max(np.abs(step)) < 1e-10:
                break
        return x

    def stand(self, height, pitch=0.0):
        """Leg joint positions, base height [m] and CoM offset (x, y) from the base origin.

        CoM `height` above the ground, base pitched by `pitch` (0: level), every contact on
        the ground at its nominal (x, y) from the CoM (heading frame) as far as its leg reaches
        it (a planar leg keeps its lateral offset). Cached per mm and 0.005 rad.
        """
        height = float(height)
        if height != self._last_height:   # round(x, 3) converts to decimal: once per height
            self._last_height, self._height_key = height, round(height, 3)
        key = (self._height_key, round(float(pitch) / 0.005) * 0.005)
        if key in self._cache:
            return self._cache[key]
        height, pitch = key
        x = self._solve_stand(np.concatenate([[height], self.seed[self.leg_qpos]]), height,
                              pitch)
        res, com = self._residual(x, height, pitch)
        # Height and ground contact must hold exactly; the horizontal offsets as far as the
        # legs reach (least squares), within 1 cm.
        exact = np.concatenate([[res[0]], res[3::3]])
        if np.max(np.abs(exact)) > 1e-5 or np.max(np.abs(res)) > 0.01:
            miss = np.abs(res[1:]).reshape(-1, 3).max(axis=1)
            worst = int(np.argmax(miss))
            raise ConfigError("stand_height", f"{height:.3f} m (pitch {pitch:.3f} rad) is not "
                              f"reachable by the legs (residual {np.max(np.abs(res)):.3g} m; "
                              f"contacts[{worst}] '{self.contacts[worst].name}' misses its "
                              f"nominal point on the ground by {miss[worst]:.3g} m)")
        out = (x[1:].copy(), float(x[0]), com[:2].copy())
        self._cache[key] = out
        return out

    def _poses(self, xs):
        """CoM (k x 3) and contact points (k x C x 3) at leg joints xs (k x n), base level."""
        out = [self._pose(x, 0.0, 0.0) for x in xs]
        return np.array([c for c, _ in out]), np.array([p for _, p in out])

    def feet_ik(self, offsets, seed, iterations=30):
        """Leg joints that put each contact at `offsets` (C x 3) from the CoM, body frame.

        Least squares per leg within the joint ranges, from `seed` (legs in contact order);
        a leg that cannot reach its offset ends as close as it gets.
        """
        x = np.array(seed, dtype=float)
        offsets = np.asarray(offsets, dtype=float)
        return self._solve_feet(x, offsets, iterations)

    def _solve_feet(self, x, offsets, iterations):
        """feet_ik's Newton steps from x (a float array, legs' joints)."""
        lo, hi = self.leg_range[:, 0], self.leg_range[:, 1]
        limited = self._limited
        spans = np.cumsum([0] + [len(leg.joints) for leg in self.legs])
        for _ in range(iterations):
            # x, then x + 1e-6 along each joint: one pose each
            xs = np.repeat(x[None], len(x) + 1, axis=0)
            xs[1:] += np.eye(len(x)) * 1e-6
            coms, points = self._poses(xs)
            com, pts = coms[0], points[0]
            res = pts - com - offsets
            if np.max(np.abs(res)) < 1e-6:
                break
            step = np.zeros_like(x)
            for i in range(len(self.legs)):
                cols = range(spans[i], spans[i + 1])
                jac = np.empty((3, len(cols)))
                for n, c in enumerate(cols):
                    com_d, pts_d = coms[1 + c], points[1 + c]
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
        robot = np.flatnonzero(m.body_rootid == self.base_body)  # the base's tree
        for b in robot:
            rot = d.ximat[b].reshape(3, 3)
            r = d.xipos[b] - com
            inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T \
                + m.body_mass[b] * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
        return float(np.sum(m.body_mass[robot])), inertia

    def stand_inertia(self, height):
        """Mass [kg] and composite body-frame inertia about the CoM [kg m^2] at a stand."""
        self.data.qpos[:] = self.stand_qpos(height)
        mass, inertia = self.composite_inertia(self.data)
        return mass, 0.5 * (inertia + inertia.T)  # level base: world axes = body axes
