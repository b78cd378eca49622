"""The simulated robot and its controller: a state machine driven at the control rate.

STANDING (the stance controller balances) -> ARMED (a plan is loaded) -> PUSH (contact-force QP
tracking the plan, every tick) -> FLIGHT (legs to the landing posture) -> LANDING (touchdown,
tracking, hand-over to the balance) -> STANDING; FALLEN on excess tilt or base contact, left
only by `reset()`. The parts are in `sim_bridge.control`; this class wires them to one MuJoCo
model of any robot description (`sim_bridge.model.RobotModel`): the phases and the stance
controller read the run's `ControlContext` and a per-tick `Tick`, and return a `Command` that
is applied here (`sim_bridge.control.context`).

`Simulation` is what a ROS node or the headless runner drives: `step()`, `step_for(s)`,
`arm(plan)`, `queue(plan)`, `trigger()`, `set_stand_height(h)`, `reset()`, `mode`, state
accessors, `status()` (a `SimStatus`), and the `results` queue / `on_result` callback that
yield one `JumpResult` (sim_bridge.result) per completed jump.
"""

import collections
import sys
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from sim_bridge.config import load_sim_config
from sim_bridge.control.context import Command, ControlContext, Setpoint, Tick
from sim_bridge.control.estimator import Estimator
from sim_bridge.control.evaluation import evaluate
from sim_bridge.control.falls import FallDetector
from sim_bridge.control.jump_state import JUMPING, JumpState, Mode
from sim_bridge.control.phases import PHASES
from sim_bridge.control.point_stance import PointStance
from sim_bridge.control.wheel_stance import WheelStance
from sim_bridge.model import Perturbation, RobotModel
from sim_bridge.plan_gate import PlanGate
from srb_jump_planner.robot import load_robot
from srb_jump_planner.rotation import quat_to_euler_zyx

__all__ = ["Mode", "SimStatus", "Simulation"]

# The modes the tick compares with, as module names: an Enum member's class attribute costs
# several times a global's look-up, a dozen times a tick.
_FALLEN, _FLIGHT = Mode.FALLEN, Mode.FLIGHT
_BALANCING = (Mode.STANDING, Mode.ARMED)
_IN_FLIGHT_RECORD = (Mode.PUSH, Mode.FLIGHT)   # the apex and tracking error are kept in these


def _print_mujoco_warning(text):
    sys.stderr.write(f"MuJoCo warning: {text}\n")


# Without a handler MuJoCo appends its warnings (an unstable step, say) to MUJOCO_LOG.TXT in
# the working folder: they go to stderr instead. A handler the user set stays.
if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(_print_mujoco_warning)


def stance_for(ctx):
    """The stance controller for the robot's contact kinds; ValueError for a mix."""
    kinds = {c.kind for c in ctx.robot.contacts}
    if kinds == {"wheel"}:
        return WheelStance(ctx)
    if kinds == {"point"}:
        return PointStance(ctx)
    raise ValueError(f"robot '{ctx.robot.name}': contacts mix kinds {sorted(kinds)}; the "
                     f"simulator balances robots whose contacts are all wheels or all points")


@dataclass(frozen=True)
class SimStatus:
    """The simulation's state for status messages."""

    mode: Mode
    plan_id: str            # the armed (or jumping) plan's id, "" without one
    stand_height: float     # commanded stand height [m]
    time: float             # simulation time since the last reset [s]


class Simulation:
    """A MuJoCo robot with its jump controller; see the module docstring.

    robot: a name, folder or RobotConfig; config: a SimConfig, a YAML path or None (the
    defaults, config/sim.yaml and the robot's own sim.yaml).
    """

    LOG_COLUMNS = ("t", "mode", "com_x", "com_y", "com_z", "ref_x", "ref_y", "ref_z", "pitch",
                   "ref_pitch", "yaw", "ref_yaw", "fz_total", "ref_fz_total", "fx_total",
                   "ref_fx_total")

    def __init__(self, stand_height=None, perturb=None, config=None, robot="wheel_biped"):
        if isinstance(perturb, str):
            perturb = Perturbation.parse(perturb)
        self.perturb = perturb or Perturbation()
        self.robot = load_robot(robot)
        self.cfg = load_sim_config(config, robot=self.robot)
        # The robot's MJCF was compiled once by load_robot; the model here is a copy of it.
        self.rm = RobotModel(self.perturb, robot=self.robot, timestep=self.cfg.timestep)
        self.model, self.data = self.rm.model, self.rm.data
        self._ctrl = self.data.ctrl   # a view
        # What the controllers read; the aliases below are its values, for the accessors.
        self.ctx = ControlContext.build(self.robot, self.cfg, self.rm)
        self.height_range = self.ctx.height_range
        rng = self.robot.stand_height
        self.default_height = rng.default if stand_height is None else stand_height
        self.joint_names = list(self.rm.joint_names)
        self.contact_names = list(self.robot.contact_names)
        self.n_sub = self.ctx.n_sub
        self.control_rate_hz = self.ctx.control_rate_hz
        self.qp = self.ctx.qp
        self.stance = stance_for(self.ctx)
        self.phases = {phase.mode: phase(self.stance) for phase in PHASES}
        self.falls = FallDetector(self.cfg.fall, self.rm)
        self.results = collections.deque()
        self.last_plan = None
        self.queued_plan = None
        # Re-arm a landed plan so that the next trigger repeats it (a plan queued mid-jump
        # takes precedence); a fall never re-arms.
        self.repeat = False
        self.on_result = None
        self.log_enabled = True
        self.last_log = []
        self.rng = np.random.default_rng(self.perturb.seed)
        self.estimator = Estimator(self.rm, self.perturb.noise, self.rng)
        self._tau_min = -self.rm.ctrl_limit
        # stand height change per tick at the rate limit [m]
        self._height_step = self.cfg.balance.height_rate * self.n_sub * self.model.opt.timestep
        self._gate = None
        self.reset(self.default_height)

    # ------------------------------------------------------------------------ public API
    def reset(self, stand_height=None):
        """Put the robot back standing at rest at the origin (mode STANDING, plan disarmed)."""
        h = self.stand_height if stand_height is None and hasattr(self, "stand_height") \
            else (self.default_height if stand_height is None else stand_height)
        self._check_height(h)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.rm.stand_qpos(h, pitch=self.perturb.tilt)
        mujoco.mj_forward(self.model, self.data)
        self.stand_height = h
        self.setpoint = Setpoint(x_ref=np.zeros(2), yaw_ref=0.0, height=h)
        self.mode = Mode.STANDING
        self.plan = None
        self.queued_plan = None
        self.jump = None
        self.fall_reason = ""
        self.tau = np.zeros(self.model.nu)
        self.last_forces = np.zeros((self.robot.n_contacts, 3))
        self._weigh_ticks = self._weight_samples = 0
        self._weight = 0.0
        self._estimate()

    def set_stand_height(self, h):
        """Command a new stand height [m] (within the robot's range); reached at a rate limit."""
        self._check_height(h)
        self.stand_height = float(h)

    @property
    def gate(self):
        """The plan gate for this robot and this simulation's gravity (built on first use)."""
        if self._gate is None:
            self._gate = PlanGate(self.robot, self.model.opt.gravity.copy(),
                                  self.cfg.plan_gate)
        return self._gate

    def arm(self, plan):
        """Load a plan for the next trigger; ValueError names what is wrong with it.

        The plan gate checks it first (`sim_bridge.plan_gate`): a refused plan raises
        `PlanRejected` and changes nothing (the robot keeps balancing, a plan armed before
        stays armed).
        """
        data = self.gate.check(plan)
        if self.mode in JUMPING:
            raise ValueError(f"arm: cannot arm while in {self.mode.value}")
        if self.mode == Mode.FALLEN:
            raise ValueError("arm: the robot has fallen; reset first")
        self.plan = data
        self.last_plan = data  # kept after the jump, so that it can be armed again
        self.set_stand_height(data.stand_height)
        self.mode = Mode.ARMED
        return data

    def queue(self, plan):
        """Arm `plan` now, or (mid-jump) once the robot stands again; returns "armed"/"queued".

        The plan gate checks it at once either way (`PlanRejected`); a plan queued while
        jumping replaces one queued before and is armed when the landing has settled.
        """
        data = self.gate.check(plan)
        if self.mode in JUMPING:
            self.queued_plan = data
            return "queued"
        self.arm(data)
        return "armed"

    def trigger(self):
        """Start the armed jump now; returns False (nothing happens) unless ARMED."""
        if self.mode != Mode.ARMED or self.plan is None:
            return False
        plan = self.plan
        g = float(np.linalg.norm(plan.gravity))
        # The weighed mass once the stance has been measured for a while (0.2 s), else the model's.
        mass = self._weight / g if self._weight_samples >= 20 else self.ctx.ctrl_mass
        self.jump = JumpState.start(plan, self.meas, self.truth, self.time, mass,
                                    self.cfg.flight.landing_extension, self.height_range[0],
                                    self.robot.leg_extension - 0.02)
        self.mode = Mode.PUSH
        return True

    @property
    def time(self):
        """Simulation time [s]."""
        return float(self.data.time)

    def step(self):
        """One control tick: estimate, control, then physics for control_dt."""
        ctx = self.ctx
        ctx.begin_tick()
        try:
            self._estimate()
            self._control()
        finally:
            ctx.end_tick()
        self._ctrl[:] = self.tau  # actuator order
        mujoco.mj_step(self.model, self.data, self.n_sub)

    def step_for(self, seconds):
        """Advance `seconds` of simulated time."""
        n = int(round(seconds * self.control_rate_hz))
        for _ in range(n):
            self.step()

    def base_pose(self):
        """Base position (world, m) and orientation quaternion (w, x, y, z)."""
        return self.data.qpos[0:3].copy(), self.data.qpos[3:7].copy()

    def base_twist(self):
        """Base linear velocity (world) and angular velocity (world) [m/s, rad/s]."""
        rot = self.data.xmat[self.rm.base_body].reshape(3, 3)
        return self.data.qvel[0:3].copy(), rot @ self.data.qvel[3:6]

    def com_state(self):
        """Whole-robot CoM position and velocity (world)."""
        return self.meas.com.copy(), self.meas.vcom.copy()

    def euler(self):
        """Base ZYX Euler angles (roll, pitch, yaw) [rad]."""
        return quat_to_euler_zyx(self.data.qpos[3:7])

    def joint_positions(self):
        """Joint positions in `joint_names` order [rad]."""
        return self.data.qpos[self.rm.joint_qpos].copy()

    def joint_velocities(self):
        """Joint velocities in `joint_names` order [rad/s]."""
        return self.data.qvel[self.rm.joint_dof].copy()

    def joint_efforts(self):
        """Applied joint torques in `joint_names` order [N m]."""
        return self.data.actuator_force[self.rm.act].copy()

    def contact_forces(self):
        """Ground reaction force on each contact (world frame, N), keyed by contact name."""
        return self.ctx.contact_forces()

    def plan_frame(self):
        """Where a plan runs in the world: (origin xyz, heading yaw) of its coordinates.

        A plan is planned from its own take-off stance; at the trigger it is turned by the
        heading and moved to the ground below the measured CoM (`JumpState.start`). From the
        trigger to the result this is the running jump's placement; otherwise it is where the
        armed (or last) plan would run if triggered now.
        """
        j = self.jump
        if j is not None:
            return j.origin, j.yaw0
        plan = self.plan or self.last_plan
        z0 = float(plan.position[0, 2]) if plan is not None else self.stand_height
        com = self.meas.com
        return np.array([com[0], com[1], com[2] - z0]), float(self.meas.euler[2])

    def contact_points(self):
        """World contact points (C x 3) of the wheels or feet."""
        return self.rm.contact_points(self.data)

    def status(self):
        """The `SimStatus` now."""
        return SimStatus(mode=self.mode, plan_id=self.plan.plan_id if self.plan else "",
                         stand_height=self.stand_height, time=self.time)

    def finish_jump(self):
        """Evaluate the jump in progress, queue its result and forget it."""
        j = self.jump
        if j is None:
            return
        fell = self.mode == Mode.FALLEN
        result = evaluate(j, self.truth, self.data.subtree_com[self.rm.base_body].copy(),
                          self.fall_reason if fell else "", self.cfg, self.control_rate_hz,
                          self.perturb)
        self.last_log = j.log
        self.jump = None
        self.plan = None
        if self.repeat and not fell and self.queued_plan is None:
            self.queued_plan = j.plan
        self.results.append(result)
        if self.on_result is not None:
            self.on_result(result)

    # ----------------------------------------------------------------------- internals
    def _check_height(self, h):
        lo, hi = self.height_range
        if not (lo <= float(h) <= hi):
            raise ValueError(f"stand height {h} m outside the allowed range {lo}..{hi} m")

    def _estimate(self):
        self.meas, self.truth = self.estimator.update(self.model, self.data)
        self.true_euler = self.truth.euler

    def _control(self):
        if self.mode != _FALLEN:
            reason = self.falls.check(self.true_euler, self.data, self.mode == _FLIGHT,
                                      self.ctx.contacts())
            if reason:
                self.fall_reason = reason
                self.mode = _FALLEN
                if self.jump is not None:
                    self.finish_jump()
        if self.mode == _FALLEN:
            self.tau = np.zeros(self.model.nu)
            return
        # rate-limited stand height
        step = self._height_step
        h = self.setpoint.height
        h += min(step, max(-step, self.stand_height - h))
        if h != self.setpoint.height:
            self.setpoint = replace(self.setpoint, height=h)
        if self.mode in _BALANCING:
            self._arm_queued()
            self._apply(self.stance.balance(self._tick()))
            self._weigh()
        else:
            cmd = Command()
            while cmd.tau is None:  # no torques: the phase handed this tick to the next one
                cmd = self.phases[self.mode].step(self.ctx, self._tick())
                self._apply(cmd)
        if self.jump is not None:
            self._record()
        # np.clip's values, without its per-call overhead
        self.tau = np.minimum(np.maximum(self.tau, self._tau_min), self.rm.ctrl_limit)

    def _tick(self):
        return Tick(time=self.time, meas=self.meas, truth=self.truth, setpoint=self.setpoint,
                    stand_height=self.stand_height, jump=self.jump)

    def _apply(self, cmd):
        if cmd.tau is not None:
            self.tau = cmd.tau
        if cmd.forces is not None:
            self.last_forces = cmd.forces
        if cmd.setpoint is not None:
            self.setpoint = cmd.setpoint
        if cmd.finished:
            self.finish_jump()  # evaluated in the mode it ended in
        if cmd.mode is not None:
            self.mode = cmd.mode

    def _arm_queued(self):
        """Standing again: arm the plan queued mid-jump (or the landed one, with `repeat`)."""
        if self.queued_plan is None or self.mode != Mode.STANDING:
            return
        plan, self.queued_plan = self.queued_plan, None
        self.arm(plan)

    def _weigh(self):
        """Running estimate of the robot's weight from the contacts' normal forces at rest.

        The jump's force feed-forward uses it, so a robot heavier or lighter than its model
        still pushes off with the planned acceleration.
        """
        self._weigh_ticks += 1
        if self._weigh_ticks % 10 or np.linalg.norm(self.meas.vcom) > 0.05:
            return
        fz = sum(self.ctx.contact_force_array()[:, 2].tolist())
        if self.perturb.noise > 0:
            # rng.normal(0.0, s): s times the generator's next standard normal
            fz += 0.0 + 2.0 * self.perturb.noise * float(self.estimator.normals.take(1)[0])
        self._weight_samples += 1
        rate = max(0.05, 1.0 / self._weight_samples)
        self._weight += rate * (fz - self._weight)

    def _record(self):
        j = self.jump
        tp = self.time - j.t0
        truth = self.truth
        # On floats: 3-vectors cost less so. The truth's CoM is the simulation's subtree CoM.
        e0, e1, _ = truth.euler.tolist()
        j.max_pitch = max(j.max_pitch, abs(e1))
        j.max_roll = max(j.max_roll, abs(e0))
        if self.mode in _IN_FLIGHT_RECORD:
            c0, c1, c2 = truth.com.tolist()
            j.max_z = max(j.max_z, c2)
            if tp <= j.plan.duration:
                p0, p1, p2 = j.reference(tp).p.tolist()
                d0, d1, d2 = c0 - p0, c1 - p1, c2 - p2
                j.err2.append(d0 * d0 + d1 * d1 + d2 * d2)   # np.sum's order
        if self.log_enabled:
            e = truth.euler
            true_com = truth.com.copy()
            ref = j.reference(tp)
            f = self.ctx.contact_force_array()
            j.log.append((tp, self.mode.value, *true_com, *ref.p, e[1], ref.euler[1], e[2],
                          ref.euler[2], f[:, 2].sum(), ref.f[:, 2].sum(), f[:, 0].sum(),
                          ref.f[:, 0].sum()))
