"""State estimation: what the controller measures (with sensor noise) and the ground truth."""

from dataclasses import dataclass

import mujoco
import numpy as np

from srb_jump_planner.rotation import quat_to_euler_zyx


@dataclass
class Measurement:
    """Robot state as the controller sees it (world frame unless noted)."""

    qpos: np.ndarray
    qvel: np.ndarray
    com: np.ndarray         # whole-robot CoM [m]
    vcom: np.ndarray        # its velocity [m/s]
    angmom: np.ndarray      # centroidal angular momentum [kg m^2/s]
    euler: np.ndarray       # base ZYX angles [rad]
    omega: np.ndarray       # base angular velocity [rad/s]
    rot: np.ndarray         # base rotation, body -> world

    @property
    def pitch_rate(self):
        """Angular velocity about the base's y axis [rad/s]."""
        return float(self.omega @ self.rot[:, 1])

    @property
    def heading(self):
        """Unit vector of the base's yaw in the ground plane (3,)."""
        return np.array([np.cos(self.euler[2]), np.sin(self.euler[2]), 0.0])


@dataclass
class Truth:
    """Ground truth for the evaluation (results, settling, falls)."""

    com: np.ndarray
    vcom: np.ndarray
    euler: np.ndarray
    omega: np.ndarray


class Estimator:
    """Reads MuJoCo's state; adds noise scaled by `noise` (1.0 = a realistic IMU/encoder)."""

    def __init__(self, robot_model, noise, rng):
        self.rm = robot_model
        self.noise = noise
        self.rng = rng

    def update(self, model, data):
        """(Measurement, Truth) of the current state."""
        rm, noise = self.rm, self.noise
        mujoco.mj_subtreeVel(model, data)
        qpos = data.qpos.copy()
        qvel = data.qvel.copy()
        com = data.subtree_com[rm.base_body].copy()
        vcom = data.subtree_linvel[rm.base_body].copy()
        angmom = data.subtree_angmom[rm.base_body].copy()
        n_joints = len(rm.joint_qpos)
        if noise > 0:
            rn = self.rng.normal
            angmom += rn(0, 0.01 * noise * 0.1, 3)
            qvel[3:6] += rn(0, 0.01 * noise, 3)
            qvel[0:3] += rn(0, 0.005 * noise, 3)
            qpos[rm.joint_qpos] += rn(0, 0.0005 * noise, n_joints)
            qvel[rm.joint_dof] += rn(0, 0.01 * noise, n_joints)
            dq = rn(0, 0.002 * noise, 3)
            quat = qpos[3:7].copy()
            mujoco.mju_quatIntegrate(quat, dq, 1.0)
            qpos[3:7] = quat
            com += rn(0, 0.001 * noise, 3)
            vcom += rn(0, 0.005 * noise, 3)
        rot = data.xmat[rm.base_body].reshape(3, 3).copy()
        true_euler = quat_to_euler_zyx(data.qpos[3:7])
        truth = Truth(com=data.subtree_com[rm.base_body].copy(),
                      vcom=data.subtree_linvel[rm.base_body].copy(),
                      euler=true_euler, omega=rot @ data.qvel[3:6])
        meas = Measurement(qpos=qpos, qvel=qvel, com=com, vcom=vcom, angmom=angmom,
                           euler=quat_to_euler_zyx(qpos[3:7]) if noise > 0 else true_euler,
                           omega=rot @ qvel[3:6], rot=rot)
        return meas, truth
