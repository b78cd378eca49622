"""A robot's MuJoCo model for the simulator: loading, perturbation, named indices, postures.

Nothing here depends on ROS, and nothing names a robot: `RobotModel` takes the robot
description (`srb_jump_planner.robot`, a folder config/robots/<name>/ with its MJCF, compiled
when the description was read), copies its model, applies a `Perturbation` and finds from the
model what the controller needs: each contact's leg (joints, motors, the wheel's joint), the
base, the floor and the contact geoms, by the names `load_robot` found or checked (so nothing
is looked up here that the robot description did not resolve). The physics time step is the
sim config's (`timestep`), not the model's.
Stand postures come from `srb_jump_planner.mjcf.Kinematics`.
"""

from dataclasses import dataclass

import mujoco
import numpy as np

from srb_jump_planner.mjcf import Kinematics, base_geoms, find_floor
from srb_jump_planner.robot import load_robot


@dataclass(frozen=True)
class Perturbation:
    """Model and sensing perturbations of one run.

    mass: scale of every body's mass and inertia against the planner's model [-], 0.5-1.5.
    friction: wheel/ground Coulomb coefficient [-], 0.2-2.0 (None keeps the yaml value).
    tilt: initial base pitch [rad], |tilt| <= 0.2.
    noise: scale of the sensor noise [-], 0-5 (1.0 = a realistic IMU/encoder).
    seed: random seed of the noise.
    """

    mass: float = 1.0
    friction: float | None = None
    tilt: float = 0.0
    noise: float = 0.0
    seed: int = 0

    RANGES = {"mass": (0.5, 1.5), "friction": (0.2, 2.0), "tilt": (-0.2, 0.2),
              "noise": (0.0, 5.0), "seed": (0, 2**31 - 1)}

    @classmethod
    def parse(cls, text):
        """Parse 'mass=1.1,friction=0.7,tilt=0.03,noise=1.0,seed=3'; ValueError names the key."""
        values = {}
        if text:
            for item in text.split(","):
                item = item.strip()
                if not item:
                    continue
                if "=" not in item:
                    raise ValueError(f"perturb: '{item}' is not KEY=VALUE "
                                     f"(keys: {', '.join(cls.RANGES)})")
                key, raw = (s.strip() for s in item.split("=", 1))
                if key not in cls.RANGES:
                    raise ValueError(f"perturb: unknown key '{key}' (allowed: "
                                     f"{', '.join(cls.RANGES)})")
                lo, hi = cls.RANGES[key]
                try:
                    value = int(raw) if key == "seed" else float(raw)
                except ValueError:
                    raise ValueError(f"perturb: {key}='{raw}' is not a number "
                                     f"(allowed range {lo}..{hi})") from None
                if not (lo <= value <= hi) or not np.isfinite(value):
                    raise ValueError(f"perturb: {key}={raw} is out of range (allowed {lo}..{hi})")
                values[key] = value
        return cls(**values)

    def as_dict(self):
        """Plain dict for result files."""
        return {"mass": self.mass, "friction": self.friction, "tilt": self.tilt,
                "noise": self.noise, "seed": self.seed}


def fast_index(idx):
    """`idx` (increasing integers) as a slice where it is a contiguous range, else as it is.

    Indexing with a slice gives the same elements as with the integers, as a view and without
    the cost of fancy indexing (about 1-3 us a time at 1 kHz).
    """
    idx = np.asarray(idx)
    if idx.ndim == 1 and len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class SimKinematics(Kinematics):
    """`Kinematics` whose stand and feet solves pose the model in one kernel call per step.

    The flight and the landing solve a stand for each new pitch (per 0.005 rad), a point-foot
    flight the feet for its touchdown: the residual and its forward differences
    (`kernels.stand_residuals`, `kernels.leg_poses`), the same numbers as
    `Kinematics._residual_jacobian` and `Kinematics._poses`.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        d = self.data
        self._addr = (self.model._address, d._address)
        self._views = (d.qpos, d.subtree_com, d.geom_xpos)
        self._nominal = np.array([[c.nominal[0], c.nominal[1]] for c in self.contacts])
        self._geoms_i = np.asarray(self._geoms, dtype=np.int64)
        self._leg_qpos_i = np.asarray(self.leg_qpos, dtype=np.int64)
        self._base = int(self.base_body)
        self._spans = np.cumsum([0] + [len(leg.joints) for leg in self.legs]).astype(np.int64)
        self._lo = np.ascontiguousarray(self.leg_range[:, 0], dtype=float)
        self._hi = np.ascontiguousarray(self.leg_range[:, 1], dtype=float)

    def _residual_jacobian(self, x, height, pitch):
        from sim_bridge.control import kernels

        out = np.empty((len(x) + 1, 1 + 3 * len(self.contacts)))
        quat = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
        qpos, com, xpos = self._views
        kernels.stand_residuals(*self._addr, qpos, self.seed, self._leg_qpos_i, x, quat,
                                float(height), self._nominal, self._geoms_i, self._drop,
                                self._base, com, xpos, out)
        res = out[0]
        return res, ((out[1:] - res) / 1e-6).T

    def _solve_stand(self, x, height, pitch):
        from sim_bridge.control import kernels

        x = np.array(x, dtype=float)
        quat = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
        qpos, com, xpos = self._views
        kernels.stand_newton(*self._addr, qpos, self.seed, self._leg_qpos_i, x, quat,
                             float(height), self._nominal, self._geoms_i, self._drop,
                             self._base, com, xpos, self._lo, self._hi, self._limited)
        return x

    def _solve_feet(self, x, offsets, iterations):
        from sim_bridge.control import kernels

        qpos, com, xpos = self._views
        kernels.feet_newton(*self._addr, qpos, self.seed, self._leg_qpos_i, x,
                            np.ascontiguousarray(offsets, dtype=float), self._spans, self._base,
                            com, xpos, self._geoms_i, self._drop, self._lo, self._hi,
                            self._limited, int(iterations))
        return x

    def _poses(self, xs):
        from sim_bridge.control import kernels

        xs = np.ascontiguousarray(xs, dtype=float)
        coms = np.empty((len(xs), 3))
        points = np.empty((len(xs), len(self.contacts), 3))
        qpos, com, xpos = self._views
        kernels.leg_poses(*self._addr, qpos, self.seed, self._leg_qpos_i, xs, self._base,
                          com, xpos, self._geoms_i, self._drop, coms, points)
        return coms, points


class RobotModel:
    """MuJoCo model of a robot description, with named indices and stand postures."""

    def __init__(self, perturb=None, robot="wheel_biped", timestep=None):
        self.robot = load_robot(robot)
        if not self.robot.model_path:
            raise ValueError(f"robot '{self.robot.name}' has no MJCF model (a planning-only "
                             f"description cannot be simulated)")
        self.perturb = perturb or Perturbation()
        # The robot's model as compiled when it was loaded; this copy is perturbed.
        self.model = self.robot.compiled_copy()
        m = self.model
        if timestep:
            m.opt.timestep = timestep   # sim.yaml `timestep` [s]: the model's is replaced
        self.kin = SimKinematics(m, self.robot.contacts, self.robot.base,
                                 self.robot.keyframe)
        self.legs = self.kin.legs
        self.base_body = self.kin.base_body
        self.floor_geom = find_floor(m, self.robot.floor)
        # the base's colliding geoms: their floor contact is a fall
        self.base_geoms = base_geoms(m, self.base_body)
        self._apply_perturbation()
        self.data = mujoco.MjData(m)
        self.geom_xpos = self.data.geom_xpos   # a view: it stays the data's
        self.contact_geoms = [leg.geom for leg in self.legs]
        self.contact_bodies = [leg.body for leg in self.legs]
        # geom id -> its contact's index, -1 for the other geoms
        self.contact_of_geom = np.full(m.ngeom, -1)
        self.contact_of_geom[self.contact_geoms] = np.arange(len(self.contact_geoms))
        self.radii = np.array([leg.radius for leg in self.legs])
        # Each contact point is its sphere's lowest point: the body origin less its radius.
        self.contact_drop = np.array([[0.0, 0.0, leg.radius] for leg in self.legs])
        self.contact_geom_index = np.array(self.contact_geoms, dtype=np.int64)
        # Actuated joints in actuator order: the order of every torque vector.
        joints = [int(m.actuator_trnid[a, 0]) for a in range(m.nu)]
        self.joint_names = [m.joint(j).name for j in joints]
        self.joint_qpos = np.array([m.jnt_qposadr[j] for j in joints])
        self.joint_dof = np.array([m.jnt_dofadr[j] for j in joints])
        self.act = np.arange(m.nu)
        self.leg_qpos = np.concatenate([leg.qpos for leg in self.legs])
        self.leg_dof = np.concatenate([leg.dof for leg in self.legs])
        self.leg_act = np.concatenate([leg.actuators for leg in self.legs])
        wheels = [leg for leg in self.legs if leg.wheel_joint >= 0]
        self.wheel_legs = wheels
        self.wheel_qpos = np.array([leg.wheel_qpos for leg in wheels], dtype=int)
        self.wheel_dof = np.array([leg.wheel_dof for leg in wheels], dtype=int)
        self.wheel_act = np.array([leg.wheel_actuator for leg in wheels], dtype=int)
        self.ctrl_limit = np.max(np.abs(m.actuator_ctrlrange), axis=1)
        self.total_mass = float(np.sum(m.body_mass[m.body_rootid == self.base_body]))

    def _apply_perturbation(self):
        m = self.model
        if self.perturb.mass != 1.0:
            m.body_mass[1:] *= self.perturb.mass
            m.body_inertia[1:] *= self.perturb.mass
            # The compiled model caches subtree masses (CoM of subtrees) and inertia-derived
            # constants; recompute them for the scaled masses.
            mujoco.mj_setConst(m, mujoco.MjData(m))
        mu = self.perturb.friction
        if mu is None:
            mu = self.robot.friction
        for g in [self.floor_geom] + [leg.geom for leg in self.legs]:
            m.geom_friction[g, 0] = mu
        self.friction = mu

    def stand(self, height, pitch=0.0):
        """Leg joints (legs in contact order), base height and CoM offset of a stand."""
        return self.kin.stand(height, pitch)

    def stand_qpos(self, height, x=0.0, y=0.0, yaw=0.0, pitch=0.0, balanced=False):
        """Full qpos of the stand posture with the CoM at (x, y, height); see Kinematics."""
        return self.kin.stand_qpos(height, x, y, yaw, pitch, balanced)

    def contact_points(self, data=None):
        """World contact points (C x 3) of the current state."""
        # Kinematics.contact_points: each sphere's centre less its radius.
        xpos = self.geom_xpos if data is None or data is self.data else data.geom_xpos
        return xpos[self.contact_geom_index] - self.contact_drop

    def composite_inertia(self, data=None):
        """Total mass and composite inertia about the CoM (world frame) of the current state."""
        return self.kin.composite_inertia(self.data if data is None else data)
