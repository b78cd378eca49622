"""The jump's phases, one class each: push, flight, landing.

Each phase's `step()` sets the simulation's torques for one control tick and moves the mode on
(PUSH -> FLIGHT at the plan's release time, FLIGHT -> LANDING at touchdown, LANDING ->
STANDING once settled). Push and the landing's first part track the plan's stance with the
force QP (`track_plan`); the stance controller turns forces into torques.
"""

import numpy as np

from sim_bridge.control.evaluation import is_settled
from sim_bridge.control.jump_state import Mode
from srb_jump_planner.rotation import attitude_error


def track_plan(sim, tp):
    """Contact-force QP on the plan at plan time tp: the push, and the landing's stance."""
    j = sim.jump
    pc = sim.cfg.push
    s = sim.meas
    ref = j.reference(tp)
    # desired CoM acceleration and angular acceleration
    a_des = ref.a + np.multiply(pc.kp_pos, ref.p - s.com) + np.multiply(pc.kd_pos, ref.v - s.vcom)
    e_rot = attitude_error(ref.euler, s.euler)
    iw = s.rot @ sim.ctrl_inertia @ s.rot.T
    # Damp the centroidal angular momentum (legs included), so that the robot leaves the
    # ground with the planned spin and not the legs' extension momentum.
    w_eff = np.linalg.solve(iw, s.angmom)
    wd_des = ref.wd + np.multiply(pc.kp_att, e_rot) + np.multiply(pc.kd_att, ref.w - w_eff)
    b = np.concatenate([j.mass * (a_des - j.plan.gravity), iw @ wd_des])
    points = sim.rm.contact_points(sim.data)
    forces = sim.qp.solve([p - s.com for p in points], b, ref.f, ref.contact, s.euler[2],
                          pc.min_normal_force)
    j.qp_us.append(sim.qp.last_us)
    sim.last_forces = forces
    sim.tau = sim.stance.contact_torques(forces, points, ref)


class Push:
    """Track the plan's push until its release time, then lift off."""

    mode = Mode.PUSH

    def step(self, sim):
        """One tick of the push (or the first tick of the flight)."""
        j = sim.jump
        tp = sim.time - j.t0
        if tp >= j.t_push_end:
            sim.mode = Mode.FLIGHT
            j.liftoff = sim.time
            j.liftoff_z = float(sim.truth.com[2])
            sim.phases[Mode.FLIGHT].step(sim)
            return
        track_plan(sim, tp)


class Flight:
    """Legs to the landing posture until the feet touch down."""

    mode = Mode.FLIGHT

    def touchdown(self, sim):
        """Total normal force above the threshold, at least 30 ms after lift-off."""
        if sim.time - sim.jump.liftoff < 0.03:
            return False
        fz = sum(f[2] for f in sim.contact_forces().values())
        return fz > sim.cfg.landing.touchdown_force

    def step(self, sim):
        """One tick in the air (or the first tick of the landing)."""
        j = sim.jump
        if self.touchdown(sim):
            sim.mode = Mode.LANDING
            j.touchdown = sim.time
            j.td_com = sim.truth.com.copy()
            j.td_yaw = float(sim.truth.euler[2])
            # come to rest at the plan's final CoM position, facing its final heading
            sim.x_ref = (j.origin + j.rz @ j.plan.position[-1])[:2]
            sim.yaw_ref = float(j.plan.euler[-1, 2] + j.yaw0)
            j.td_pitch = float(sim.meas.euler[1])
            sim.phases[Mode.LANDING].step(sim)
            return
        sim.tau = sim.stance.flight(j, j.reference(sim.time - j.t0))


class Landing:
    """Track the plan's landing stance, hand over to the stance balance, wait to settle."""

    mode = Mode.LANDING

    def step(self, sim):
        """One tick of the landing; STANDING with the result once settled."""
        j = sim.jump
        lc = sim.cfg.landing
        t_since = sim.time - j.touchdown
        sim.height_cmd = sim.stand_height
        # The plan's landing stance (feet placed or rolling, forces braking the speed) is
        # tracked like the push; the balance takes over before its end, where it is at rest.
        t_track = lc.track_fraction * (j.plan.duration - j.t_td_plan)
        if t_since < t_track and j.handover_pitch is None:
            # A pitch far off the plan (a heavier robot than planned, a hard touchdown) is
            # better caught by the balance than tracked further.
            ref_pitch = j.reference(j.t_td_plan + t_since).euler[1]
            if abs(sim.meas.euler[1] - ref_pitch) > lc.max_pitch_error:
                j.handover_pitch = float(sim.meas.euler[1])
        if t_since < t_track and j.handover_pitch is None:
            track_plan(sim, j.t_td_plan + t_since)
            j.td_pitch = float(sim.meas.euler[1])
            j.handover = sim.time
            j.tau_track = sim.tau.copy()
            return
        t_since_handover = sim.time - (j.handover if j.handover is not None else j.touchdown)
        # Fade from the last tracking torques to the balance: a step in leg torque at the
        # hand-over makes the robot hop.
        blend = 1.0
        if j.tau_track is not None and lc.handover_time > 0:
            blend = min(1.0, t_since_handover / lc.handover_time)
        # Hold the pitch at the hand-over and bring it back to level over `pitch_recover_time`.
        t_rec = lc.pitch_recover_time
        fade = max(0.0, 1.0 - t_since_handover / t_rec) if t_rec > 0 else 0.0
        pitch_ref = min(0.5, max(-0.5, j.td_pitch * fade))
        if t_since_handover < lc.duration:
            sim.tau = sim.stance.balance(leg_kp=lc.leg_kp, leg_kd=lc.leg_kd, pitch_ref=pitch_ref)
        else:
            sim.tau = sim.stance.balance(pitch_ref=pitch_ref)
        if blend < 1.0:
            sim.tau = blend * sim.tau + (1.0 - blend) * j.tau_track
        sc = sim.cfg.settle
        pitch_rate = sim.truth.omega @ sim.data.xmat[sim.rm.base_body].reshape(3, 3)[:, 1]
        j.settle_count = j.settle_count + 1 if is_settled(sim.truth, pitch_rate, sc) else 0
        if j.settle_count >= sc.hold * sim.control_rate_hz and j.settle_time is None:
            j.settle_time = sim.time - sc.hold
        if (j.settle_time is not None and t_since >= max(lc.duration, 0.5)) \
                or t_since > sc.window + 0.2:
            sim.finish_jump()
            sim.mode = Mode.STANDING


PHASES = (Push, Flight, Landing)
