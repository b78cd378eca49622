"""Stance control of robots on point feet: a PD wrench distributed over the feet by the QP."""

import mujoco
import numpy as np

from sim_bridge.control.stance import StanceController
from srb_jump_planner.rotation import euler_zyx_to_quat


def attitude_error(euler_des, euler):
    """World-frame rotation vector from the attitude `euler` to `euler_des` (small angles)."""
    q_des = euler_zyx_to_quat(euler_des)
    q_cur = euler_zyx_to_quat(euler)
    q_err = np.zeros(4)
    mujoco.mju_mulQuat(q_err, q_des, np.array([q_cur[0], -q_cur[1], -q_cur[2], -q_cur[3]]))
    if q_err[0] < 0:
        q_err = -q_err
    return 2.0 * q_err[1:4]


class PointStance(StanceController):
    """Feet stay where they are; the CoM and the base attitude are held by contact forces."""

    def __init__(self, sim):
        super().__init__(sim)
        self._jacp = np.zeros((3, sim.model.nv))
        self.gravity = sim.model.opt.gravity.copy()

    def balance(self, leg_kp=None, leg_kd=None, height=None, pitch_ref=0.0):
        """CoM at (x_ref, commanded height over the feet), base level at yaw_ref.

        leg_kp/leg_kd do not apply: the legs are torque-controlled through the contact
        forces, whose PD gains are the `stance` section's.
        """
        sim, sc = self.sim, self.cfg.stance
        s = sim.meas
        h = sim.height_cmd if height is None else height
        points = self.rm.contact_points(sim.data)
        p_ref = np.array([sim.x_ref[0], sim.x_ref[1], float(np.mean(points[:, 2])) + h])
        a_des = np.multiply(sc.kp_pos, p_ref - s.com) - np.multiply(sc.kd_pos, s.vcom)
        e_rot = attitude_error(np.array([0.0, pitch_ref, sim.yaw_ref]), s.euler)
        iw = s.rot @ sim.ctrl_inertia @ s.rot.T
        wd_des = np.multiply(sc.kp_att, e_rot) - np.multiply(sc.kd_att, s.omega)
        b = np.concatenate([sim.ctrl_mass * (a_des - self.gravity), iw @ wd_des])
        n = len(points)
        share = np.tile(-self.gravity * sim.ctrl_mass / n, (n, 1))
        forces = sim.qp.solve([p - s.com for p in points], b, share, np.ones(n, bool),
                              s.euler[2], self.cfg.push.min_normal_force)
        sim.last_forces = forces
        tau = self.contact_torques(forces, points, None)
        tau[self.rm.leg_act] -= sc.joint_kd * s.qvel[self.rm.leg_dof]
        return tau

    def contact_torques(self, forces, points, ref):
        """Tau = -J^T f per leg."""
        sim, rm = self.sim, self.rm
        tau = np.zeros(sim.model.nu)
        for i, leg in enumerate(rm.legs):
            mujoco.mj_jac(sim.model, sim.data, self._jacp, None, points[i], leg.body)
            tau[leg.actuators] = -(self._jacp[:, leg.dof].T @ forces[i])
        return tau

    def flight(self, jump, ref):
        """Legs to the stand posture of the landing height (feet at their nominal offsets)."""
        sim, rm = self.sim, self.rm
        fc = self.cfg.flight
        s = sim.meas
        target = rm.stand(jump.h_land)[0]
        tau = np.zeros(sim.model.nu)
        tau[rm.leg_act] = -fc.leg_kp * (s.qpos[rm.leg_qpos] - target) \
            - fc.leg_kd * s.qvel[rm.leg_dof]
        return tau
