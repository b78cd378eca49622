"""The jump's phases, one class each: push, flight, landing.

Each phase's `step(ctx, tick)` returns the `Command` of one control tick (`context`): torques,
the next mode (PUSH -> FLIGHT at the plan's release time, FLIGHT -> LANDING at touchdown,
LANDING -> STANDING once settled, with `finished`), set-points. A command without torques hands
the tick to the new mode's phase. Push and the landing's first part track the plan's stance
with the force QP (`track_plan`); the stance controller turns forces into torques.
"""

from dataclasses import replace

import numpy as np

from sim_bridge.control import kernels
from sim_bridge.control.context import Command, Setpoint, Tick
from sim_bridge.control.evaluation import is_settled
from sim_bridge.control.jump_state import Mode

_GAINS = {}


def _gains(section):
    """(kp_pos, kd_pos, kp_att, kd_att) of a config section as arrays, made once each.

    Kept by the section's identity (with the section): hashing a config section hashes all
    of its fields, a few microseconds a tick.
    """
    kept = _GAINS.get(id(section))
    if kept is None or kept[0] is not section:
        if len(_GAINS) >= 16:
            _GAINS.clear()
        kept = _GAINS[id(section)] = (section, tuple(
            np.array(getattr(section, name), dtype=float)
            for name in ("kp_pos", "kd_pos", "kp_att", "kd_att")))
    return kept[1]


def track_plan(ctx, stance, tick, tp, ref=None):
    """Contact-force QP on the plan at plan time tp: the push, and the landing's stance.

    ref: the PlanReference to track instead of the plan's at tp.
    """
    j = tick.jump
    pc = ctx.push
    s = tick.meas
    ref = j.reference(tp) if ref is None else ref
    # Desired CoM acceleration and angular acceleration, as the wrench on the CoM
    # (kernels.tracking_wrench). The angular rate fed back is the centroidal momentum's
    # (legs included), so that the robot leaves the ground with the planned spin and not the
    # legs' extension momentum.
    # Then the force QP on it (kernels.tracking_force_qp).
    rm = ctx.rm
    points = np.empty((len(rm.contact_geoms), 3))
    forces = ctx.qp.solve_fused(
        kernels.tracking_force_qp,
        (float(j.mass), j.plan.gravity, ref.a, ref.p, ref.v, ref.euler, ref.w, ref.wd, s.com,
         s.vcom, s.euler, s.rot, s.angmom, ctx.ctrl_inertia, *_gains(pc), rm.geom_xpos,
         rm.contact_geom_index, rm.contact_drop),
        points, ref.f, ref.contact, s.euler[2], pc.min_normal_force)
    j.qp_us.append(ctx.qp.last_us)
    return Command(tau=stance.contact_torques(tick, forces, points, ref), forces=forces)


class JumpPhase:
    """A jump phase; `stance` is the robot's stance controller."""

    mode = None

    def __init__(self, stance):
        self.stance = stance

    def step(self, ctx, tick):
        """The `Command` of one tick in this phase."""
        raise NotImplementedError


class Push(JumpPhase):
    """Track the plan's push until its release time, then lift off."""

    mode = Mode.PUSH

    def step(self, ctx, tick):
        """One tick of the push, or the lift-off (the flight acts in this tick)."""
        j = tick.jump
        tp = tick.time - j.t0
        # A held-force plan's push ends on the measured apex within the window around its
        # take-off: early once the CoM would reach the planned apex, late (the last push
        # forces held on) while it would not.
        window = ctx.push.apex_release_window if j.apex_z is not None else 0.0
        if tp >= j.t_push_end - window and window > 0:
            if self._apex_reached(tick):
                return self._liftoff(tick)
            if tp >= j.t_push_end:
                if tp >= j.t_push_end + window:
                    return self._liftoff(tick)
                return track_plan(ctx, self.stance, tick, tp, ref=j.held_reference(tp))
        if tp >= j.t_push_end:
            return self._liftoff(tick)
        return track_plan(ctx, self.stance, tick, tp)

    @staticmethod
    def _liftoff(tick):
        j = tick.jump
        j.liftoff = tick.time
        j.liftoff_z = float(tick.truth.com[2])
        return Command(mode=Mode.FLIGHT)

    @staticmethod
    def _apex_reached(tick):
        """Whether the measured CoM's ballistic apex reaches the plan's."""
        j = tick.jump
        vz = float(tick.meas.vcom[2])
        g = float(np.linalg.norm(j.plan.gravity))
        return vz > 0 and float(tick.meas.com[2]) + vz * vz / (2 * g) >= j.apex_z


class Flight(JumpPhase):
    """Legs to the landing posture until the feet touch down."""

    mode = Mode.FLIGHT

    def touchdown(self, ctx, tick):
        """Total normal force above the threshold, at least 30 ms after lift-off."""
        if tick.time - tick.jump.liftoff < 0.03:
            return False
        fz = sum(ctx.contact_force_array()[:, 2].tolist())
        return fz > ctx.landing.touchdown_force

    def step(self, ctx, tick):
        """One tick in the air, or the touchdown (the landing acts in this tick)."""
        j = tick.jump
        if self.touchdown(ctx, tick):
            j.touchdown = tick.time
            j.td_com = tick.truth.com.copy()
            j.td_yaw = float(tick.truth.euler[2])
            # come to rest at the plan's final CoM position, facing its final heading
            setpoint = replace(tick.setpoint, x_ref=(j.origin + j.rz @ j.plan.position[-1])[:2],
                               yaw_ref=float(j.plan.euler[-1, 2] + j.yaw0))
            j.td_pitch = float(tick.meas.euler[1])
            return Command(mode=Mode.LANDING, setpoint=setpoint)
        return Command(tau=self.stance.flight(tick, j.reference(tick.time - j.t0)))


class Landing(JumpPhase):
    """Track the plan's landing stance, hand over to the stance balance, wait to settle."""

    mode = Mode.LANDING

    def step(self, ctx, tick):
        """One tick of the landing; STANDING and `finished` once settled."""
        j = tick.jump
        lc = ctx.landing
        t_since = tick.time - j.touchdown
        # The landing holds the stand height itself, not rate-limited. (The constructors, not
        # dataclasses.replace: it inspects the fields on every call.)
        sp = tick.setpoint
        setpoint = sp
        if sp.height != tick.stand_height:
            setpoint = Setpoint(x_ref=sp.x_ref, yaw_ref=sp.yaw_ref, height=tick.stand_height)
            tick = Tick(time=tick.time, meas=tick.meas, truth=tick.truth, setpoint=setpoint,
                        stand_height=tick.stand_height, jump=tick.jump)
        # The plan's landing stance (feet placed or rolling, forces braking the speed) is
        # tracked like the push; the balance takes over before its end, where it is at rest.
        t_track = lc.track_fraction * (j.plan.duration - j.t_td_plan)
        if t_since < t_track and j.handover_pitch is None:
            # A pitch far off the plan (a heavier robot than planned, a hard touchdown) is
            # better caught by the balance than tracked further.
            ref_pitch = j.reference(j.t_td_plan + t_since).euler[1]
            if abs(tick.meas.euler[1] - ref_pitch) > lc.max_pitch_error:
                j.handover_pitch = float(tick.meas.euler[1])
        if t_since < t_track and j.handover_pitch is None:
            cmd = track_plan(ctx, self.stance, tick, j.t_td_plan + t_since)
            j.td_pitch = float(tick.meas.euler[1])
            j.handover = tick.time
            j.tau_track = cmd.tau.copy()
            return Command(tau=cmd.tau, mode=cmd.mode, setpoint=setpoint, forces=cmd.forces,
                           finished=cmd.finished)
        t_since_handover = tick.time - (j.handover if j.handover is not None else j.touchdown)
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
            cmd = self.stance.balance(tick, leg_kp=lc.leg_kp, leg_kd=lc.leg_kd,
                                      pitch_ref=pitch_ref)
        else:
            cmd = self.stance.balance(tick, pitch_ref=pitch_ref)
        tau = cmd.tau
        if blend < 1.0:
            tau = blend * tau + (1.0 - blend) * j.tau_track
        sc = ctx.settle
        # the measurement's rotation is the simulation's base xmat, as read this tick
        pitch_rate = tick.truth.omega @ tick.meas.rot[:, 1]
        j.settle_count = j.settle_count + 1 if is_settled(tick.truth, pitch_rate, sc) else 0
        if j.settle_count >= sc.hold * ctx.control_rate_hz and j.settle_time is None:
            j.settle_time = tick.time - sc.hold
        done = (j.settle_time is not None and t_since >= max(lc.duration, 0.5)) \
            or t_since > sc.window + 0.2
        return Command(tau=tau, mode=Mode.STANDING if done else None, setpoint=setpoint,
                       forces=cmd.forces, finished=done)


PHASES = (Push, Flight, Landing)
