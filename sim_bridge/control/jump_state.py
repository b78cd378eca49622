"""Modes of the simulated robot, the state of one jump and the plan reference at a time."""

import bisect
import enum
import time
from dataclasses import dataclass, field, replace

import numpy as np

from sim_bridge.control import kernels
from srb_jump_planner.dynamics import SEMI_IMPLICIT
from srb_jump_planner.rotation import rot_z
from srb_jump_planner.schedule import PHASES, Phase


class Mode(str, enum.Enum):
    """Controller state machine: standing and armed, the jump's phases, fallen.

    The jump modes are the schedule's phases (`Mode.of(phase)`, `mode.phase`).
    """

    STANDING = "STANDING"
    ARMED = "ARMED"
    PUSH = Phase.PUSH.mode
    FLIGHT = Phase.FLIGHT.mode
    LANDING = Phase.LANDING.mode
    FALLEN = "FALLEN"

    @classmethod
    def of(cls, phase):
        """The mode of a jump phase."""
        return cls(Phase(phase).mode)

    @property
    def phase(self):
        """The jump phase of this mode (None for STANDING, ARMED, FALLEN)."""
        return next((p for p in PHASES if p.mode == self.value), None)


JUMPING = tuple(Mode.of(p) for p in PHASES)


@dataclass
class PlanReference:
    """The plan at one time, in the world frame of the trigger."""

    p: np.ndarray           # CoM position [m]
    v: np.ndarray           # CoM velocity [m/s]
    w: np.ndarray           # angular velocity [rad/s]
    euler: np.ndarray       # ZYX angles, yaw from the trigger's heading [rad]
    a: np.ndarray           # CoM acceleration [m/s^2]
    wd: np.ndarray          # angular acceleration [rad/s^2]
    f: np.ndarray           # contact forces (C x 3) [N]
    contact: np.ndarray     # contact flags (C,)
    feet: np.ndarray        # contact points (C x 3) [m]
    phase: Phase            # the plan's phase at that time
    feet_mid: np.ndarray | None = None  # the contact points' mean, where known (C x 3 -> 3)


@dataclass
class JumpState:
    """Everything one jump keeps from its trigger to its result."""

    plan: object                # the JumpPlan
    mass: float                 # mass used for the force feed-forward [kg]
    t0: float                   # trigger time [s]
    yaw0: float                 # heading at the trigger [rad]
    rz: np.ndarray              # its rotation
    origin: np.ndarray          # world point of the plan's origin (ground below the start CoM)
    t_push_end: float           # plan time the push is released [s]
    t_td_plan: float            # plan time of touchdown [s]
    start_com: np.ndarray       # true CoM at the trigger
    h_land: float               # CoM height of the landing posture [m]
    max_z: float                # highest true CoM so far [m]
    apex_z: float | None = None  # the plan's apex (world) where the push may end on it [m]
    wall0: float = field(default_factory=time.perf_counter)
    log: list = field(default_factory=list)
    err2: list = field(default_factory=list)
    qp_us: list = field(default_factory=list)
    max_pitch: float = 0.0
    max_roll: float = 0.0
    liftoff: float | None = None
    liftoff_z: float = 0.0
    touchdown: float | None = None
    td_com: np.ndarray | None = None
    td_yaw: float = 0.0
    td_pitch: float = 0.0       # pitch the landing holds, then levels [rad]
    handover: float | None = None         # time the landing tracking handed over
    handover_pitch: float | None = None   # pitch that made it hand over early
    tau_track: np.ndarray | None = None   # last tracking torques (faded out)
    settle_time: float | None = None
    settle_count: int = 0
    stance_data: object = None  # the stance controller's own data of this jump (or None)
    _last_reference: tuple = field(default=None, repr=False, compare=False)
    _world: object = field(default=None, repr=False, compare=False)

    @classmethod
    def start(cls, plan, meas, truth, now, mass, landing_extension, min_height, max_height):
        """The state of a jump triggered now from the measured stance.

        The landing posture's CoM height is kept within [min_height, max_height] [m].
        """
        yaw0 = float(meas.euler[2])
        t_push_end = plan.phase_end(Phase.PUSH)
        # A semi-implicit Euler plan's flight is the parabola through its knots, which
        # leaves the last push knot slower by g dt/2 than the end-of-interval velocity that
        # continuous physics reaches under the same force. Releasing the push early by tau,
        # with (F_z/m) tau = g dt/2, lifts off onto that parabola. A zero-order-hold plan's
        # knots are the continuous states of its held forces: it is released at its knot.
        g = float(np.linalg.norm(plan.gravity))
        origin_z = meas.com[2] - plan.position[0, 2]
        apex_z = None
        if plan.integration == SEMI_IMPLICIT:
            k_last = plan.knot_index(t_push_end - 0.5 * plan.dt)
            a_push = float(plan.forces[k_last, :, 2].sum()) / plan.mass
            if a_push > 0:
                t_push_end -= min(0.5 * plan.dt, 0.5 * plan.dt * g / a_push)
        else:
            takeoff = plan.takeoff_state
            apex_z = float(origin_z + takeoff.height + takeoff.flight_rise(g))
        t_td_plan = plan.phase_start(Phase.LANDING)
        # Landing posture: the plan's CoM height at touchdown (legs long, little motion in
        # flight, so the base keeps its attitude), plus the configured extension.
        z_td = plan.knot_state(t_td_plan)[0][2]
        h_land = float(np.clip(z_td + landing_extension, min_height, max_height))
        return cls(plan=plan, mass=mass, t0=now, yaw0=yaw0, rz=rot_z(yaw0),
                   origin=np.array([meas.com[0], meas.com[1], origin_z]),
                   t_push_end=t_push_end, t_td_plan=t_td_plan, start_com=truth.com.copy(),
                   h_land=h_land, max_z=float(truth.com[2]), apex_z=apex_z)

    def held_reference(self, tp):
        """The reference past the push's end at tp: the last vertical push held on.

        The CoM moves on at the take-off's horizontal velocity (the flight's distance is the
        plan's) while the last vertical force is held.
        """
        ref = self.reference(np.nextafter(self.t_push_end, -np.inf))
        s = tp - self.t_push_end
        vertical = np.array([0.0, 0.0, 1.0])
        a = ref.a * vertical
        return replace(ref, p=ref.p + s * ref.v + 0.5 * s * s * a, v=ref.v + s * a, a=a,
                       f=ref.f * vertical)

    def reference(self, tp):
        """Plan reference at plan time tp (since the trigger); read it, do not change it.

        The last one is kept: a tick asks for the same time more than once (the phase, the
        log).
        """
        last = self._last_reference
        if last is not None and last[0] == tp:
            return last[1]
        ref = self._reference(tp)
        self._last_reference = (tp, ref)
        return ref

    def _reference(self, tp):
        # The plan's knot_state and knot_index on its arrays turned into the trigger's frame
        # once (`_world`): per tick one interpolation of one stacked row, and row look-ups.
        world = self._world
        if world is None:
            world = self._world = _WorldPlan.of(self)
        t = world.t
        tt = min(max(float(tp), world.t0), world.t1)
        # np.searchsorted(t, tt, side="right") and (side="left", as plan.knot_index) on the
        # sorted knot times
        k = min(max(bisect.bisect_right(t, tt) - 1, 0), len(t) - 2)
        a = (tt - t[k]) / (t[k + 1] - t[k])
        s = np.empty(world.states.shape[1])
        kernels.interpolate(s, world.states[k], world.states[k + 1], a)
        k = min(max(bisect.bisect_left(t, float(tp)) - 1, 0), len(t) - 2)
        acc, wd, f, contact, feet, phase, feet_mid = world.rows[k]
        return PlanReference(p=s[0:3], euler=s[3:6], v=s[6:9], w=s[9:12], a=acc, wd=wd, f=f,
                             contact=contact, feet=feet, phase=phase, feet_mid=feet_mid)


@dataclass(frozen=True)
class _WorldPlan:
    """A jump's plan in the world frame of its trigger (`JumpState.reference` reads it)."""

    t: list                     # knot times [s]
    t0: float
    t1: float
    states: np.ndarray          # per knot [p, euler, v, w] (N + 1, 12)
    acceleration: np.ndarray    # per interval (N, 3)
    omega_dot: np.ndarray
    forces: np.ndarray          # (N, C, 3)
    feet: np.ndarray            # (N, C, 3)
    feet_mid: np.ndarray        # their mean per interval (N, 3)
    phases: list                # Phase per interval
    # per interval (acceleration, omega_dot, forces, in_contact, feet rows, phase, feet_mid
    # row): views made once
    rows: list = field(default_factory=list)

    @classmethod
    def of(cls, jump):
        """The plan of `jump` turned by its heading and moved to its origin."""
        plan, rz = jump.plan, jump.rz
        euler = plan.euler + [0.0, 0.0, jump.yaw0]
        feet = plan.foot_positions @ rz.T + jump.origin * [1, 1, 0]
        states = np.hstack([jump.origin + plan.position @ rz.T, euler, plan.velocity @ rz.T,
                            plan.omega @ rz.T])
        out = cls(t=plan.t.tolist(), t0=float(plan.t[0]), t1=float(plan.t[-1]),
                  states=states, acceleration=plan.acceleration @ rz.T,
                  omega_dot=plan.omega_dot @ rz.T, forces=plan.forces @ rz.T,
                  feet=feet, feet_mid=np.array([f.mean(axis=0) for f in feet]),
                  phases=[Phase(int(i)) for i in plan.phase_index])
        out.rows.extend(
            (out.acceleration[k], out.omega_dot[k], out.forces[k], plan.in_contact[k],
             out.feet[k], out.phases[k], out.feet_mid[k]) for k in range(len(out.phases)))
        return out
