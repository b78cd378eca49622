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

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sim_bridge.control import kernels
from sim_bridge.control.context import Command
from sim_bridge.control.stance import StanceController
from sim_bridge.model import fast_index
from srb_jump_planner.rotation import rotation_zyx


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

    def __init__(self, ctx):
        super().__init__(ctx)
        # The robot's model as loaded (shared, read only here): what the controller believes.
        self.model = ctx.robot.mj_model
        self.data = mujoco.MjData(self.model)
        nv = self.model.nv
        self.gravity = self.model.opt.gravity.copy()
        sc = ctx.stance
        self._gains = tuple(np.array(getattr(sc, name), dtype=float)
                            for name in ("kp_pos", "kd_pos", "kp_att", "kd_att"))
        self.com = np.zeros(3)              # the model's CoM at the measured state [m]
        self.vcom = np.zeros(3)             # its velocity [m/s]
        self.down = np.zeros(len(self.rm.legs), dtype=bool)   # feet on the ground
        self._mass_matrix = np.zeros((nv, nv))
        self._bias = np.zeros(nv)
        self._qacc = np.zeros(nv)
        self._qvel_prev = np.zeros(nv)
        self._t_prev = None
        self._seen = None                   # the measurement observed last
        self._dt = ctx.dt
        # Per-tick work on all legs at once: each leg's joints as slices of the legs' block.
        rm = self.rm
        self._leg_dof = fast_index(rm.leg_dof)
        self._leg_act = fast_index(rm.leg_act)
        self._leg_qpos = fast_index(rm.leg_qpos)
        spans = np.cumsum([0] + [len(leg.dof) for leg in rm.legs])
        self._leg_of_dof = np.repeat(np.arange(len(rm.legs)), np.diff(spans)).astype(np.int64)
        self._ints_dof = np.asarray(rm.leg_dof, dtype=np.int64)
        self._ints_act = np.asarray(rm.leg_act, dtype=np.int64)
        self._jacs = np.zeros((len(rm.legs), 3, nv))
        n = len(rm.legs)
        self._share = None                  # the standing force share, per mass and gravity
        self._all_down = np.ones(n, bool)
        self._points = np.zeros((n, 3))     # the feet at the measured state (scratch)
        d = self.data
        # The controller's MuJoCo arrays the kernels read and write (views of its data).
        self._addr = (self.model._address, d._address)
        b = rm.base_body
        self._views = (d.qpos, d.qvel, d.qfrc_passive, d.subtree_com[b], d.subtree_linvel[b],
                       d.geom_xpos)
        self._foot_geoms = np.array(rm.contact_geoms, dtype=np.int64)
        self._foot_drop = np.array([[0.0, 0.0, leg.radius] for leg in rm.legs])
        self._foot_bodies = np.array([leg.body for leg in rm.legs], dtype=np.int64)
        self._sim_points = np.zeros((n, 3))   # the feet in the simulation (scratch)
        self._ints_qpos = np.asarray(rm.leg_qpos, dtype=np.int64)
        self._forces = np.zeros((n, 3))       # the simulation's contact forces (scratch)
        self._f6 = np.zeros(6)
        self._no_contacts = (np.zeros((0, 2), dtype=np.int32), np.zeros((0, 9)))
        self._seen_model = False

    # ---- the controller's model at the measured state ----------------------------------
    def _observe(self, tick, model=True):
        """Kinematics, M, bias, CoM, feet on the ground and the acceleration estimate.

        Once per measurement (control tick), from whichever call comes first. model=False
        leaves out the controller's model (kinematics, M, bias, CoM): the flight's torques do
        not use it; a later call of the same tick makes it.
        """
        s = tick.meas
        fresh = s is not self._seen
        if not fresh and (self._seen_model or not model):
            return
        v = self._views
        if fresh:
            self._seen = s
            self._seen_model = model
            now = tick.time
            # The feet on the ground (the simulation's contact forces) and the accelerations:
            # a finite difference of the measured velocities, low-pass filtered, restarted
            # after a gap (a reset) (kernels.point_sense); with the model, in the same call.
            restart = self._t_prev is None or abs(now - self._t_prev - self._dt) > 1e-9
            ctx, rm = self.ctx, self.rm
            sense = (*ctx.addresses, *(ctx.contacts() or self._no_contacts), rm.floor_geom,
                     rm.contact_of_geom, self._f6, self._forces, self.down, self._qacc, s.qvel,
                     self._qvel_prev, float(self._dt), float(ctx.stance.accel_filter), restart)
            self._t_prev = now
            if not model:
                kernels.point_sense(*sense)
                return
            kernels.point_sense_observe(*sense, self._addr[0], self._addr[1], v[0], v[1],
                                        s.qpos, self._bias, v[2], self._mass_matrix, v[3],
                                        v[4], self.com, self.vcom)
            return
        self._seen_model = True
        # mj_kinematics, mj_comPos, mj_crb, mj_comVel, mj_rne, mj_passive, mj_fullM and
        # mj_subtreeVel on the controller's model (kernels.point_observe)
        kernels.point_observe(self._addr[0], self._addr[1], v[0], v[1], s.qpos, s.qvel,
                              self._bias, v[2], self._mass_matrix, v[3], v[4], self.com,
                              self.vcom)

    def _leg_torques(self, tick, forces, damping=0.0):
        """Joint torques that apply `forces` (C x 3) at the feet, the legs carrying themselves.

        A leg whose foot is in the air gets no inertia torques (M qdd would feed its own
        acceleration back into it): its force then drives the foot to the ground.
        """
        # The feet (sphere centres less radii) and their Jacobians on the controller's model
        # (kernels.point_leg_torques_at).
        tau = np.empty(self.ctx.model.nu)
        kernels.point_leg_torques_at(
            self._addr[0], self._addr[1], tau, self._jacs, self._points, self._views[5],
            self._foot_geoms, self._foot_drop, self._foot_bodies,
            np.asarray(forces, dtype=float), self._ints_dof, self._leg_of_dof, self._ints_act,
            self._bias, tick.meas.qvel, float(damping), self._mass_matrix, self._qacc,
            self.down)
        return tau

    # ---- the StanceController interface -------------------------------------------------
    def balance(self, tick, leg_kp=None, leg_kd=None, height=None, pitch_ref=0.0):
        """CoM at (x_ref, commanded height over the feet), base at (0, pitch_ref, yaw_ref).

        leg_kp/leg_kd do not apply: the legs are torque-controlled through the contact
        forces, whose PD gains are the `stance` section's.
        """
        self._observe(tick)
        ctx, sc, sp = self.ctx, self.ctx.stance, tick.setpoint
        s = tick.meas
        h = sp.height if height is None else height
        n = len(self.rm.legs)
        if self._share is None:
            self._share = np.tile(-self.gravity * ctx.ctrl_mass / n, (n, 1))
        # The CoM at x_ref and h above the feet's mean, the base at (0, pitch_ref, yaw_ref):
        # kernels.standing_wrench, then the force QP on it (kernels.standing_force_qp).
        rm = self.rm
        forces = ctx.qp.solve_fused(
            kernels.standing_force_qp,
            (float(ctx.ctrl_mass), self.gravity, sp.x_ref, float(h), float(pitch_ref),
             float(sp.yaw_ref), self.com, self.vcom, s.euler, s.rot, s.omega,
             ctx.ctrl_inertia, *self._gains, rm.geom_xpos, self._foot_geoms, self._foot_drop),
            self._sim_points, self._share, self._all_down, s.euler[2],
            ctx.push.min_normal_force)
        return Command(tau=self._leg_torques(tick, forces, sc.joint_kd), forces=forces)

    def contact_torques(self, tick, forces, points, ref):
        """The legs' torques that apply `forces` in the push and the landing's tracking."""
        self._observe(tick)
        return self._leg_torques(tick, forces)

    def flight(self, tick, ref):
        """Legs along the swing from the take-off posture to the plan's touchdown posture."""
        self._observe(tick, model=False)
        swing = self.swing_plan(tick)
        s = (tick.time - swing.t_liftoff) / swing.t_swing
        lift = np.sin(np.pi * s) if s < 1.0 else math.nan
        tau = np.empty(self.ctx.model.nu)
        fc, m = self.ctx.flight, tick.meas
        kernels.swing_torques(tau, swing.q_takeoff, swing.q_touchdown, swing.q_lift,
                              smooth_step(s), float(lift), m.qpos, m.qvel, self._ints_qpos,
                              self._ints_dof, self._ints_act, float(fc.leg_kp),
                              float(fc.leg_kd))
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
        seed = self.rm.stand(float(np.clip(jump.h_land, *self.ctx.height_range)))[0]
        return self.rm.kin.feet_ik(offsets, seed)

    def swing_plan(self, tick):
        """The jump's `SwingPlan`, made at its first flight tick and kept in the jump state."""
        jump = tick.jump
        if jump.stance_data is None:
            sc = self.ctx.stance
            q_td = self.touchdown_posture(jump)
            t_flight = jump.t_td_plan - jump.t_push_end
            jump.stance_data = SwingPlan(
                q_takeoff=tick.meas.qpos[self.rm.leg_qpos].copy(), q_touchdown=q_td,
                q_lift=self.touchdown_posture(jump, sc.swing_lift) - q_td,
                t_liftoff=tick.time if jump.liftoff is None else jump.liftoff,
                t_swing=max(sc.swing_fraction * t_flight, self._dt))
        return jump.stance_data
