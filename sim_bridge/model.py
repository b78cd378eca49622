"""The MuJoCo wheel-biped model: loading, perturbation, named indices and stand postures.

Nothing here depends on ROS. `RobotModel` wraps an `MjModel`/`MjData` pair with the indices the
controller needs (joint addresses, actuators, wheel bodies) and solves the stand posture for a
given CoM height (CoM straight above the wheel contacts, base level).
"""

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import yaml

from srb_jump_planner.resources import robot_path

MODEL_PATH = Path(__file__).resolve().parent / "models" / "wheel_biped.xml"

SIDES = ("left", "right")
LEG_JOINTS = ("left_hip", "left_knee", "right_hip", "right_knee")
WHEEL_JOINTS = ("left_wheel", "right_wheel")
JOINT_NAMES = ("left_hip", "left_knee", "left_wheel", "right_hip", "right_knee", "right_wheel")


def load_robot_yaml(name="wheel_biped"):
    """Read the planner's robot description (config/robots/NAME.yaml) as a plain dict."""
    with open(robot_path(name), encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict) or "name" not in data:
        raise ValueError(f"robot: '{name}' is not a robot description (no 'name')")
    return data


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


class RobotModel:
    """MuJoCo model of the wheel biped with named indices and stand-posture solver."""

    def __init__(self, perturb=None, robot="wheel_biped", model_path=MODEL_PATH):
        self.robot_path = robot_path(robot)
        self.robot = load_robot_yaml(robot)
        self.perturb = perturb or Perturbation()
        self.model = mujoco.MjModel.from_xml_path(str(model_path))
        model_name = self.model.names[:self.model.names.index(b"\0")].decode()
        if self.robot["name"] != model_name:
            raise ValueError(f"robot '{self.robot['name']}' has no MuJoCo model here (the "
                             f"model {Path(model_path).name} is '{model_name}')")
        self._apply_perturbation()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.base_body = m.body("base").id
        self.floor_geom = m.geom("floor").id
        self.base_geom = m.geom("base").id
        self.wheel_bodies = [m.body(f"{s}_wheel").id for s in SIDES]
        self.wheel_geoms = [m.geom(f"{s}_wheel").id for s in SIDES]
        self.wheel_radius = float(m.geom_size[self.wheel_geoms[0], 0])
        self.joint_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])
        self.joint_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in JOINT_NAMES])
        self.leg_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in LEG_JOINTS])
        self.leg_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in LEG_JOINTS])
        self.wheel_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in WHEEL_JOINTS])
        self.act = np.array([m.actuator(n).id for n in JOINT_NAMES])
        self.leg_act = np.array([m.actuator(n).id for n in LEG_JOINTS])
        self.wheel_act = np.array([m.actuator(n).id for n in WHEEL_JOINTS])
        self.ctrl_limit = m.actuator_ctrlrange[:, 1].copy()
        self.total_mass = float(np.sum(m.body_mass))
        self._stand_cache = {}
        self._scratch = mujoco.MjData(self.model)

    def _apply_perturbation(self):
        m = self.model
        if self.perturb.mass != 1.0:
            m.body_mass[1:] *= self.perturb.mass
            m.body_inertia[1:] *= self.perturb.mass
        mu = self.perturb.friction
        if mu is None:
            mu = float(self.robot["friction"])
        for name in ("floor", "left_wheel", "right_wheel"):
            m.geom_friction[m.geom(name).id, 0] = mu
        self.friction = mu

    # ----------------------------------------------------------------------------- kinematics
    def _leg_geometry(self, hip, knee, pitch=0.0):
        """CoM and wheel centre (world axes) relative to the base origin, base pitched."""
        m, d = self.model, self._scratch
        d.qpos[:] = m.qpos0
        d.qpos[0:3] = 0.0
        d.qpos[3:7] = [np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0]
        for side in range(2):
            d.qpos[self.leg_qpos[2 * side]] = hip
            d.qpos[self.leg_qpos[2 * side + 1]] = knee
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com = d.subtree_com[self.base_body].copy()
        wheel = d.xpos[self.wheel_bodies[0]].copy()
        return com, wheel

    def stand_joints(self, height, pitch=0.0):
        """Hip and knee angles [rad], base height [m] and CoM x offset for a CoM `height`.

        The CoM sits straight above the wheel contacts with the base pitched by `pitch`
        (0: level). Cached per mm of height and per 0.005 rad of pitch.
        """
        key = (round(float(height), 3), round(float(pitch) / 0.005) * 0.005)
        if key in self._stand_cache:
            return self._stand_cache[key]
        height, pitch = key
        r = self.wheel_radius
        a = np.arccos(np.clip((height - r + 0.015) / 0.28, 0.05, 0.999))
        q = np.array([-a - pitch, 2 * a])

        def residual(q):
            com, wheel = self._leg_geometry(q[0], q[1], pitch)
            return np.array([com[0] - wheel[0], com[2] - (wheel[2] - r) - height]), com, wheel

        for _ in range(30):
            res, com, wheel = residual(q)
            if np.max(np.abs(res)) < 1e-7:
                break
            jac = np.zeros((2, 2))
            for i in range(2):
                dq = np.zeros(2)
                dq[i] = 1e-6
                jac[:, i] = (residual(q + dq)[0] - res) / 1e-6
            q = q - np.linalg.solve(jac, res)
        res, com, wheel = residual(q)
        if np.max(np.abs(res)) > 1e-5:
            raise ValueError(f"stand height {height:.3f} m (pitch {pitch:.3f} rad) is not "
                             f"reachable by the legs")
        base_z = r - wheel[2]
        out = (float(q[0]), float(q[1]), float(base_z), float(com[0]))
        self._stand_cache[key] = out
        return out

    def stand_qpos(self, height, x=0.0, y=0.0, yaw=0.0, pitch=0.0, balanced=False):
        """Full qpos of the stand posture with the CoM at (x, y, height).

        pitch: base pitch [rad]. balanced=False keeps the level-stand joint angles (a tilted
        robot, CoM off the wheels); True re-solves the legs so the CoM stays over the wheels.
        """
        hip, knee, base_z, com_x = self.stand_joints(height, pitch if balanced else 0.0)
        q = self.model.qpos0.copy()
        # Base origin so that the CoM lands at (x, y); wheel contact below it.
        cy, sy = np.cos(yaw), np.sin(yaw)
        q[0] = x - cy * com_x
        q[1] = y - sy * com_x
        q[2] = base_z - 0.0005
        quat = np.zeros(4)
        # ZYX intrinsic: yaw about z then pitch about the new y.
        qz = np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        qy = np.array([np.cos(pitch / 2), 0, np.sin(pitch / 2), 0])
        mujoco.mju_mulQuat(quat, qz, qy)
        q[3:7] = quat
        for side in range(2):
            q[self.leg_qpos[2 * side]] = hip
            q[self.leg_qpos[2 * side + 1]] = knee
        return q

    def composite_inertia(self, data=None):
        """Total mass and composite inertia about the CoM (world frame) of the current state."""
        m = self.model
        d = data if data is not None else self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com = d.subtree_com[self.base_body]
        inertia = np.zeros((3, 3))
        mass = 0.0
        for b in range(1, m.nbody):
            mb = m.body_mass[b]
            rot = d.ximat[b].reshape(3, 3)
            ib = rot @ np.diag(m.body_inertia[b]) @ rot.T
            r = d.xipos[b] - com
            inertia += ib + mb * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
            mass += mb
        return mass, inertia
