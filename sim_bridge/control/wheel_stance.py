"""Stance control of wheel-legged robots: LQR on the wheels, rolling contacts, reaction wheels."""

import math

import mujoco
import numpy as np
import scipy.linalg

from sim_bridge import blas
from sim_bridge.control import kernels
from sim_bridge.control.context import Command
from sim_bridge.control.stance import StanceController
from sim_bridge.model import fast_index
from srb_jump_planner.rotation import rot_z


def null_direction(rows):
    """A vector spanning the null space of `rows` (2 x 3 of rank 2: their cross product).

    Any scale and sign: the rolling term divides it by its own forward displacement. Other
    shapes, or rows nearly parallel, take the SVD's last right singular vector.
    """
    if rows.shape == (2, 3):
        (a0, a1, a2), (b0, b1, b2) = rows.tolist()
        n = np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
        scale = (a0 * a0 + a1 * a1 + a2 * a2) * (b0 * b0 + b1 * b1 + b2 * b2)
        if float(n @ n) > 1e-12 * scale:
            return n
    return np.linalg.svd(rows)[2][-1]


class WheelStance(StanceController):
    """Balance on the wheels (pitch, heading position, yaw); legs hold height and roll.

    Push and landing roll the wheels to the plan's contact points.
    """

    def __init__(self, ctx):
        super().__init__(ctx)
        self._gain_cache = {}
        self._ref_cache = (None,)
        n_legs = len(self.rm.legs)
        self._jacp = np.zeros((n_legs, 3, ctx.model.nv))   # per leg: contact point, wheel
        self._jc = np.zeros((n_legs, 3, ctx.model.nv))
        self._target = np.zeros(3)
        self._general = np.zeros(n_legs, dtype=bool)
        self.g = float(np.linalg.norm(ctx.model.opt.gravity))
        # Roll is held by a longer leg on the low side: +1 for right legs, -1 for left.
        self._roll_sign = np.concatenate([
            np.full(len(leg.joints), -1.0 if c.nominal[1] > 0 else 1.0)
            for leg, c in zip(self.rm.legs, ctx.robot.contacts)])
        self._max_height = ctx.robot.leg_extension - 0.01
        # Per-tick work: index views, preallocated state, the last gain and stand looked up.
        nv = ctx.model.nv
        self._x = np.zeros(2 * nv)              # LQR state [dq; dv], scratch
        self._leg_qpos = fast_index(self.rm.leg_qpos)
        self._last_gains = (None, None)
        self._yaw_cache = (None, None, None)
        self._seed = self.rm.kin.seed.copy()
        # Each leg's joints and motors with its wheel's, and its hip motor.
        self._leg_cols = [np.append(leg.dof, leg.wheel_dof).astype(np.int64)
                          for leg in self.rm.legs]
        self._leg_acts = [np.append(leg.actuators, leg.wheel_actuator).astype(np.int64)
                          for leg in self.rm.legs]
        self._hips = [leg.actuators[0] for leg in self.rm.legs]
        # The same for wheel_contact_torques (rows padded to the longest leg), and the
        # MuJoCo arrays it reads.
        width = max(len(c) for c in self._leg_cols)
        self._n_cols = np.array([len(c) for c in self._leg_cols], dtype=np.int64)
        self._cols = np.zeros((len(self._leg_cols), width), dtype=np.int64)
        self._acts = np.zeros((len(self._leg_cols), width), dtype=np.int64)
        for i, (c, a) in enumerate(zip(self._leg_cols, self._leg_acts)):
            self._cols[i, :len(c)], self._acts[i, :len(a)] = c, a
        self._hips_i = np.array(self._hips, dtype=np.int64)
        self._bodies = np.array([leg.body for leg in self.rm.legs], dtype=np.int64)
        pc = ctx.push
        self._foot_relative = bool(pc.foot_relative)
        self._push_gains = (float(pc.foot_pitch_kp), float(pc.foot_pitch_kd),
                            float(pc.foot_pitch_max), float(pc.foot_kp), float(pc.foot_kd),
                            self._hips_i, float(pc.hip_pitch_kp), float(pc.hip_pitch_kd))
        wheels = self.rm.wheel_legs
        self._wheel_dof = np.array([leg.wheel_dof for leg in wheels], dtype=np.int64)
        self._wheel_act = np.array([leg.wheel_actuator for leg in wheels], dtype=np.int64)
        self._wheel_radius = np.array([leg.radius for leg in wheels], dtype=float)
        d = ctx.data
        self._addr = (ctx.model._address, d._address)
        self._xpos, self._qvel = d.xpos, d.qvel
        m, rm = ctx.model, self.rm
        hinges = range(1, m.njnt)   # joint 0 is the base's free joint (RobotModel)
        self._ints = {name: np.asarray(v, dtype=np.int64) for name, v in (
            ("wheel_qpos", rm.wheel_qpos), ("leg_qpos", rm.leg_qpos), ("leg_dof", rm.leg_dof),
            ("leg_act", rm.leg_act), ("wheel_act", rm.wheel_act),
            ("hinge_qpos", [m.jnt_qposadr[j] for j in hinges]),
            ("hinge_dof", [m.jnt_dofadr[j] for j in hinges]))}
        self._balance_ints = tuple(self._ints[name] for name in (
            "wheel_qpos", "hinge_qpos", "hinge_dof", "leg_qpos", "leg_dof", "leg_act",
            "wheel_act"))
        kinds = mujoco.mjtJoint
        if int(m.jnt_type[0]) != int(kinds.mjJNT_FREE) or any(
                int(m.jnt_type[j]) not in (int(kinds.mjJNT_HINGE), int(kinds.mjJNT_SLIDE))
                for j in hinges):
            raise ValueError(f"robot '{ctx.robot.name}': the wheel balance needs a free base "
                             f"joint first and hinge or slide joints after it")

    # ---- standing --------------------------------------------------------------------
    def _leg_static_torque(self, qpos):
        """Leg torques that hold the weight at posture `qpos` (gravity compensation)."""
        m, rm = self.ctx.model, self.rm
        d = mujoco.MjData(m)
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        tau = d.qfrc_bias[rm.leg_dof].copy()
        jacp = np.zeros((3, m.nv))
        weight = np.array([0, 0, self.ctx.ctrl_mass * self.g / len(rm.legs)])
        for point, leg in zip(rm.contact_points(d), rm.legs):
            mujoco.mj_jac(m, d, jacp, None, point, leg.body)
            tau -= (jacp.T @ weight)[rm.leg_dof]
        return tau

    def gains(self, h):
        """LQR gain on the wheels (and the stand posture) for stand height h, cached per cm."""
        if h == self._last_gains[0]:
            return self._last_gains[1]
        out = self._gains(h)
        self._last_gains = (h, out)
        return out

    def _reference_posture(self, h, pitch, yaw):
        """(qpos, heading frame^T, heading, leg joints) of the balanced stand at the origin.

        rm.stand_qpos(h, yaw=yaw, pitch=pitch, balanced=True) on floats (its numbers): in the
        landing the pitch changes every tick.
        """
        q_legs, base_z, com_xy = self.rm.stand(h, pitch)
        if self._yaw_cache[0] != yaw:
            self._yaw_cache = (yaw, rot_z(yaw).T, np.array([math.cos(yaw), math.sin(yaw)]))
        _, rzt, heading = self._yaw_cache
        q = np.empty(len(self._seed))
        kernels.reference_qpos(q, self._seed, float(yaw), float(pitch), com_xy, float(base_z),
                               q_legs, self._ints["leg_qpos"])
        return q, rzt, heading, q_legs

    def _gains(self, h):
        ctx = self.ctx
        key = round(h * 100) / 100
        key = min(max(key, ctx.height_range[0]), ctx.height_range[1])
        if key in self._gain_cache:
            return self._gain_cache[key]
        with blas.single_threaded():   # a small problem: threads only wait on each other
            out = self._solve_gains(key)
        self._gain_cache[key] = out
        return out

    def _solve_gains(self, key):
        ctx, rm = self.ctx, self.rm
        bc = ctx.balance
        m = ctx.model
        d = mujoco.MjData(m)
        q0 = rm.stand_qpos(key)
        d.qpos[:] = q0
        tau0 = self._leg_static_torque(q0)
        d.ctrl[rm.leg_act] = tau0
        mujoco.mj_forward(m, d)
        nv = m.nv
        a = np.zeros((2 * nv, 2 * nv))
        b = np.zeros((2 * nv, m.nu))
        mujoco.mjd_transitionFD(m, d, 1e-6, True, a, b, None, None)
        # Fold the leg PD (u_leg = tau0 - kp dq - kd dv) into the dynamics.
        kleg = np.zeros((len(rm.leg_dof), 2 * nv))
        for i, dof in enumerate(rm.leg_dof):
            kleg[i, dof] = bc.leg_kp
            kleg[i, nv + dof] = bc.leg_kd
        a_cl = a - b[:, rm.leg_act] @ kleg
        bw = b[:, rm.wheel_act]
        # Drop states that do not influence the rest: lateral position and wheel angles.
        drop = {1} | set(int(x) for x in rm.wheel_dof)
        keep = [i for i in range(2 * nv) if i not in drop]
        qd = np.zeros(2 * nv)
        qd[0] = bc.q_x
        qd[4] = bc.q_pitch
        qd[5] = bc.q_yaw
        qd[nv + 0] = bc.q_vx
        qd[nv + 4] = bc.q_pitch_rate
        qd[nv + 5] = bc.q_yaw_rate
        qd = qd + 1e-4
        ar, br = a_cl[np.ix_(keep, keep)], bw[keep]
        qm = np.diag(qd[keep])
        r_w = np.eye(len(rm.wheel_act)) * bc.r_wheel
        p = scipy.linalg.solve_discrete_are(ar, br, qm, r_w)
        k = np.linalg.solve(r_w + br.T @ p @ br, br.T @ p @ ar)
        kfull = np.zeros((len(rm.wheel_act), 2 * nv))
        kfull[:, keep] = k
        q_legs = rm.stand(key)[0]
        # d q_leg / d h for the roll correction
        h2 = min(key + 0.01, self._max_height)
        dqdh = (rm.stand(h2)[0] - q_legs) / (h2 - key)
        out = {"K": kfull, "minus_K": -kfull, "tau0": tau0, "q0": q0, "dqdh": dqdh,
               "roll_gain": self._roll_sign * dqdh,
               "eig": float(np.max(np.abs(np.linalg.eigvals(ar - br @ k))))}
        return out

    def balance(self, tick, leg_kp=None, leg_kd=None, height=None, pitch_ref=0.0):
        """Wheel LQR for pitch, position, yaw; leg PD for height and roll."""
        sp = tick.setpoint
        bc = self.ctx.balance
        s = tick.meas
        m = self.ctx.model
        h = sp.height if height is None else height
        g = self.gains(h)
        # Regulate the position along the heading only; the wheels cannot move sideways.
        key = (h, pitch_ref, sp.yaw_ref)
        if self._ref_cache[0] != key:
            self._ref_cache = (key, *self._reference_posture(h, pitch_ref, sp.yaw_ref))
        _, q0, rzt, heading, stand_legs = self._ref_cache
        kp = bc.leg_kp if leg_kp is None else leg_kp
        kd = bc.leg_kd if leg_kd is None else leg_kd
        tau = np.empty(m.nu)
        # Wheels: LQR on the posture error (the reference places the CoM at x_ref, the wheel
        # angles as measured, position errors in the heading frame); legs: PD to the stand,
        # a roll correction through their length (kernels.wheel_balance).
        kernels.wheel_balance(
            tau, self._x, q0, s.com, sp.x_ref, heading, rzt, s.qpos, s.qvel,
            float(s.euler[0]), s.omega, s.rot, g["minus_K"], *self._balance_ints, stand_legs,
            g["roll_gain"], g["tau0"], float(bc.roll_kp), float(bc.roll_kd), float(kp),
            float(kd))
        return Command(tau=tau)

    # ---- tracking a stance of the plan -------------------------------------------------
    def contact_torques(self, tick, forces, points, ref):
        """Tau = -J^T f per leg, plus wheel rolling and hip pitch terms.

        A null-space term rolls each wheel to the plan's feet; the hips act on the base-pitch
        error.
        """
        m, d = self.ctx.model, self.ctx.data
        pc = self.ctx.push
        s = tick.meas
        # Wheel targets along the heading: the plan's feet midpoint. The wheels sit side by
        # side on the body's axle line (they cannot slide sideways), so a turning base rolls
        # them around the midpoint instead of holding them where the plan's point feet are.
        # With `foot_relative` the plan's foot offset from the CoM (its lever arm) is kept,
        # not its world position. Pitch through the lever arm: a base pitched back beyond the
        # plan (nose up) puts the wheels further behind the CoM, so that the normal force
        # pitches it forward again. Then per leg -J^T f and the rolling term along the null
        # space of its in-plane contact Jacobian (kernels.wheel_contact_torques).
        mid = ref.feet_mid if ref.feet_mid is not None else ref.feet.mean(axis=0)
        tau = np.empty(m.nu)
        jacp, jc, target, general = self._jacp, self._jc, self._target, self._general
        e = s.euler.tolist()
        hip, any_general = kernels.wheel_contact_torques(
            *self._addr, tau, jacp, jc, np.asarray(points, dtype=float),
            np.asarray(forces, dtype=float), self._xpos, self._bodies, self._cols,
            self._acts, self._n_cols, self._qvel, s.com, mid, ref.p, self._foot_relative,
            e[2], e[1], float(ref.euler[1]), s.omega, s.rot, ref.w, *self._push_gains,
            target, general)
        if not any_general:
            return tau
        heading = s.heading
        rows_xz = abs(heading[0]) > 0.7
        for i in np.flatnonzero(general):
            # the general null space where the leg's in-plane Jacobian is not 2 x 3
            cols, acts = self._leg_cols[i], self._leg_acts[i]
            jl = jacp[i][:, cols]
            jp = jl[[0, 2]] if rows_xz else jl[[1, 2]]
            n = null_direction(jp)
            # wheel-centre displacement per unit motion along n (relative to the base)
            dx_dn = heading @ (jc[i][:, cols] @ n)
            if abs(dx_dn) < 1e-6:
                continue
            n = n / dx_dn  # unit forward wheel-centre displacement
            err = heading @ (target - points[i])
            vel = heading @ (jc[i][:, cols] @ d.qvel[cols])
            tau[acts] += n * (pc.foot_kp * err - pc.foot_kd * vel) / (n @ n)
        # Base pitch held by the hips as well: the legs' own motion rotates the base away from
        # the rigid-body attitude the contact forces control.
        tau[self._hips] += hip
        return tau

    # ---- flight ---------------------------------------------------------------------------
    def flight(self, tick, ref):
        """Legs to the landing posture at the current base pitch, wheels spun up.

        The wheels land under the CoM, spin at the forward speed and act as reaction wheels.
        """
        rm = self.rm
        fc = self.ctx.flight
        s = tick.meas
        pitch = min(fc.max_pitch_comp, max(-fc.max_pitch_comp, float(s.euler[1])))
        target = rm.stand(tick.jump.h_land, pitch)[0]
        tau = np.empty(self.ctx.model.nu)
        # Leg PD to the target; the wheels double as reaction wheels: their torque's reaction
        # pitches the base towards the plan's attitude (the momentum they pick up is small at
        # touchdown), and they spin to the forward speed so that they roll on touchdown
        # (kernels.wheel_flight).
        ints = self._ints
        kernels.wheel_flight(
            tau, target, s.qpos, s.qvel, ints["leg_act"], ints["leg_qpos"], ints["leg_dof"],
            float(fc.leg_kp), float(fc.leg_kd), float(s.euler[1]), float(ref.euler[1]),
            s.omega, s.rot, ref.w, float(s.euler[2]), s.vcom, self._wheel_dof,
            self._wheel_act, self._wheel_radius, float(fc.wheel_speed_kd),
            float(fc.wheel_pitch_kp), float(fc.wheel_pitch_kd), float(fc.wheel_torque))
        return tau
