"""Stance control of robots on point feet: a wrench on the CoM distributed over the feet.

Standing, pushing and landing, the force QP turns a desired wrench on the CoM and the base into
foot forces (standing: a PD on the CoM and the attitude with the `stance` gains; push and
landing: the plan's forces plus the `push` feedback, `phases.track_plan`). Each leg applies
its foot's force and carries itself:

    tau_leg = -J_foot^T f + (M(q) qdd + c(q, qd) - passive(qd))_leg - joint_kd qd_leg

M, the bias forces c (gravity, Coriolis) and the model's own joint damping come from the
controller's model of the robot (its MJCF as described: a perturbed run's masses are not known
to it) at the measured state; qdd is a filtered finite difference of the measured velocities.
The legs' rows of M qdd are the torques that accelerate the legs and their rotors with the
body: without them the quadruped's 0.15 m jump rose 6 % short, with plain -J^T f 9 %. The
damping (`stance.joint_kd`) acts while standing only: in the push it brakes the extending legs
(0.3 N m s/rad is a third of the knee torque near take-off; the jump rose 22 % short).

A leg whose foot is in the air (not touched down yet in the landing, or lifted) leaves out the
inertia term: M qdd of a free leg feeds its own acceleration back (the torques ran into their
limits on a diagonal jump's landing); its -J^T f then drives the foot to the ground.

In flight the legs swing from the posture they took off with to the plan's touchdown posture
(the feet where the plan puts them relative to its CoM, in its touchdown attitude) along a
smooth step over the first `stance.swing_fraction` of the planned flight, the feet raised by
`stance.swing_lift` in the middle, with the `flight` joint PD. Snapping the legs to the
touchdown posture at take-off pitches the body over (their reaction torque).

The CoM the standing balance regulates is the controller's model's at the measured state, not
the simulator's (a perturbed run's masses are not known to the controller).
"""

from dataclasses import dataclass

import mujoco
import numpy as np

from sim_bridge.control.stance import StanceController
from srb_jump_planner.rotation import attitude_error, rotation_zyx


def smooth_step(s):
    """Quintic from 0 to 1 over s in [0, 1], zero slope and curvature at both ends."""
    s = min(1.0, max(0.0, s))
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass
class SwingPlan:
    """The legs of one jump's flight (leg joints in contact order) [rad], [s]."""

    q_takeoff: np.ndarray     # measured at lift-off
    q_touchdown: np.ndarray   # the plan's touchdown posture
    q_lift: np.ndarray        # joint offset that raises the touchdown feet by swing_lift
    t_liftoff: float          # simulation time of the lift-off
    t_swing: float            # duration of the swing


class PointStance(StanceController):
    """Feet stay where they are; the CoM and the base attitude are held by contact forces."""

    def __init__(self, sim):
        super().__init__(sim)
        # The robot's model as loaded (shared, read only here): what the controller believes.
        self.model = sim.robot.mj_model
        self.data = mujoco.MjData(self.model)
        nv = self.model.nv
        self.gravity = self.model.opt.gravity.copy()
        self.com = np.zeros(3)              # the model's CoM at the measured state [m]
        self.vcom = np.zeros(3)             # its velocity [m/s]
        self.down = np.zeros(len(self.rm.legs), dtype=bool)   # feet on the ground
        self._jacp = np.zeros((3, nv))
        self._mass_matrix = np.zeros((nv, nv))
        self._bias = np.zeros(nv)
        self._qacc = np.zeros(nv)
        self._qvel_prev = np.zeros(nv)
        self._t_prev = None
        self._seen = None                   # the measurement observed last
        self._dt = sim.n_sub * sim.model.opt.timestep

    # ---- the controller's model at the measured state ----------------------------------
    def _observe(self):
        """Kinematics, M, bias, CoM, feet on the ground and the acceleration estimate.

        Once per measurement (control tick), from whichever call comes first.
        """
        sim, m, d = self.sim, self.model, self.data
        s = sim.meas
        if s is self._seen:
            return
        self._seen = s
        now = sim.time
        d.qpos[:] = s.qpos
        d.qvel[:] = s.qvel
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)
        mujoco.mj_passive(m, d)
        self._bias -= d.qfrc_passive
        mujoco.mj_fullM(m, d, self._mass_matrix)
        mujoco.mj_subtreeVel(m, d)
        self.com = d.subtree_com[self.rm.base_body].copy()
        self.vcom = d.subtree_linvel[self.rm.base_body].copy()
        self.down = np.array([f[2] > 0.0 for f in sim.contact_forces().values()])
        # Accelerations: finite difference of the measured velocities, low-pass filtered,
        # restarted after a gap (a reset).
        if self._t_prev is None or abs(now - self._t_prev - self._dt) > 1e-9:
            self._qacc[:] = 0.0
        else:
            raw = (s.qvel - self._qvel_prev) / self._dt
            self._qacc += self.cfg.stance.accel_filter * (raw - self._qacc)
        self._qvel_prev[:] = s.qvel
        self._t_prev = now

    def _leg_torques(self, forces, damping=0.0):
        """Joint torques that apply `forces` (C x 3) at the feet, the legs carrying themselves.

        A leg whose foot is in the air gets no inertia torques (M qdd would feed its own
        acceleration back into it): its force then drives the foot to the ground.
        """
        sim, d = self.sim, self.data
        tau = np.zeros(sim.model.nu)
        for f, leg, down in zip(forces, self.rm.legs, self.down):
            point = d.xpos[leg.body] - [0.0, 0.0, leg.radius]
            mujoco.mj_jac(self.model, d, self._jacp, None, point, leg.body)
            tau[leg.actuators] = -(self._jacp[:, leg.dof].T @ f) + self._bias[leg.dof] \
                - damping * sim.meas.qvel[leg.dof]
            if down:
                tau[leg.actuators] += self._mass_matrix[leg.dof] @ self._qacc
        return tau

    def _joint_pd(self, q_des):
        """The `flight` joint PD of every leg towards `q_des` [N m]."""
        fc, s, rm = self.cfg.flight, self.sim.meas, self.rm
        return fc.leg_kp * (q_des - s.qpos[rm.leg_qpos]) - fc.leg_kd * s.qvel[rm.leg_dof]

    # ---- the StanceController interface -------------------------------------------------
    def balance(self, leg_kp=None, leg_kd=None, height=None, pitch_ref=0.0):
        """CoM at (x_ref, commanded height over the feet), base at (0, pitch_ref, yaw_ref).

        leg_kp/leg_kd do not apply: the legs are torque-controlled through the contact
        forces, whose PD gains are the `stance` section's.
        """
        self._observe()
        sim, sc = self.sim, self.cfg.stance
        s = sim.meas
        h = sim.height_cmd if height is None else height
        points = self.rm.contact_points(sim.data)
        p_ref = np.array([sim.x_ref[0], sim.x_ref[1], float(np.mean(points[:, 2])) + h])
        a_des = np.multiply(sc.kp_pos, p_ref - self.com) - np.multiply(sc.kd_pos, self.vcom)
        e_rot = attitude_error(np.array([0.0, pitch_ref, sim.yaw_ref]), s.euler)
        iw = s.rot @ sim.ctrl_inertia @ s.rot.T
        wd_des = np.multiply(sc.kp_att, e_rot) - np.multiply(sc.kd_att, s.omega)
        b = np.concatenate([sim.ctrl_mass * (a_des - self.gravity), iw @ wd_des])
        n = len(points)
        share = np.tile(-self.gravity * sim.ctrl_mass / n, (n, 1))
        forces = sim.qp.solve([p - self.com for p in points], b, share, np.ones(n, bool),
                              s.euler[2], self.cfg.push.min_normal_force)
        sim.last_forces = forces
        return self._leg_torques(forces, sc.joint_kd)

    def contact_torques(self, forces, points, ref):
        """The legs' torques that apply `forces` in the push and the landing's tracking."""
        self._observe()
        return self._leg_torques(forces)

    def flight(self, jump, ref):
        """Legs along the swing from the take-off posture to the plan's touchdown posture."""
        self._observe()
        swing = self.swing_plan(jump)
        s = (self.sim.time - swing.t_liftoff) / swing.t_swing
        q_des = swing.q_takeoff + smooth_step(s) * (swing.q_touchdown - swing.q_takeoff)
        if s < 1.0:
            q_des = q_des + np.sin(np.pi * s) * swing.q_lift
        tau = np.zeros(self.sim.model.nu)
        tau[self.rm.leg_act] = self._joint_pd(q_des)
        return tau

    # ---- flight -------------------------------------------------------------------------
    def touchdown_posture(self, jump, lift=0.0):
        """Leg joints that put the feet where the plan touches down, `lift` [m] higher.

        Each foot at the plan's touchdown point relative to its CoM, in the body frame of its
        touchdown attitude, no lower than the landing posture's CoM height (`h_land`).
        """
        ref = jump.reference(jump.t_td_plan)
        offsets = (ref.feet - ref.p) @ rotation_zyx(ref.euler)
        offsets[:, 2] = np.maximum(offsets[:, 2], -jump.h_land) + lift
        seed = self.rm.stand(float(np.clip(jump.h_land, *self.sim.height_range)))[0]
        return self.rm.kin.feet_ik(offsets, seed)

    def swing_plan(self, jump):
        """The jump's `SwingPlan`, made at its first flight tick and kept in the jump state."""
        if jump.stance_data is None:
            sc = self.cfg.stance
            q_td = self.touchdown_posture(jump)
            t_flight = jump.t_td_plan - jump.t_push_end
            jump.stance_data = SwingPlan(
                q_takeoff=self.sim.meas.qpos[self.rm.leg_qpos].copy(), q_touchdown=q_td,
                q_lift=self.touchdown_posture(jump, sc.swing_lift) - q_td,
                t_liftoff=self.sim.time if jump.liftoff is None else jump.liftoff,
                t_swing=max(sc.swing_fraction * t_flight, self._dt))
        return jump.stance_data
