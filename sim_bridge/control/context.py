"""What the jump phases and the stance controllers read and what they command.

`ControlContext` is fixed for a run (MuJoCo handles, robot, config sections, the controller's
beliefs); `Tick` is one control tick's inputs; a `Command` is what a phase or a stance
controller returns, and the `Simulation` applies it. Nothing here holds the `Simulation`.
"""

from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim_bridge.config import (
    BalanceConfig,
    FlightConfig,
    LandingConfig,
    PushConfig,
    SettleConfig,
    SimConfig,
    StanceConfig,
)
from sim_bridge.control import kernels
from sim_bridge.control.estimator import Measurement, Truth
from sim_bridge.control.force_qp import ForceQP
from sim_bridge.control.jump_state import JumpState, Mode
from sim_bridge.model import RobotModel
from srb_jump_planner.model_import import say
from srb_jump_planner.robot import RobotConfig


@dataclass(frozen=True)
class ControlContext:
    """The run's fixed inputs. The handles are shared: `data` is the live MuJoCo state."""

    model: mujoco.MjModel       # the simulated (perturbed) model
    data: mujoco.MjData         # its state (read only by the controllers)
    rm: RobotModel              # named indices, postures
    robot: RobotConfig          # the robot description (contacts, limits, mj_model)
    qp: ForceQP                 # the contact-force QP (its solver is updated every tick)
    ctrl_mass: float            # mass the controller believes [kg]
    ctrl_inertia: np.ndarray    # body inertia it believes [kg m^2]
    n_sub: int                  # physics steps per control tick
    control_rate_hz: float
    height_range: tuple         # stand heights allowed (lo, hi) [m]
    balance: BalanceConfig
    push: PushConfig
    flight: FlightConfig
    landing: LandingConfig
    stance: StanceConfig
    settle: SettleConfig
    addresses: tuple = ()       # (model, data) addresses, for the kernels that call MuJoCo
    _f6: np.ndarray = field(default_factory=lambda: np.zeros(6), repr=False, compare=False)
    # The contacts' (geom, frame) arrays while a tick runs (`Simulation.step` sets and clears
    # them): read once per tick, not per use.
    _tick_contacts: list = field(default_factory=list, repr=False, compare=False)

    @classmethod
    def build(cls, robot, cfg: SimConfig, rm):
        """The context of `robot` simulated as `rm` with the config `cfg`."""
        model = rm.model
        n_sub = max(1, int(round(cfg.control_dt / model.opt.timestep)))
        if abs(n_sub * model.opt.timestep - cfg.control_dt) > 1e-9:
            say(f"robot '{robot.name}': the model's time step {model.opt.timestep * 1e3:g} ms "
                f"(sim config timestep: 0 keeps it) runs the control loop every "
                f"{n_sub * model.opt.timestep * 1e3:g} ms, not control_dt = "
                f"{cfg.control_dt * 1e3:g} ms")
        pc = cfg.push
        # The wheels' force limit along the heading is the one the planner and the gate use.
        f_roll = [robot.max_rolling_force if c.rolls else np.inf for c in robot.contacts]
        qp = ForceQP(robot.n_contacts, robot.friction, robot.max_normal_force, f_roll,
                     pc.w_force, pc.w_torque, pc.w_plan, solver=pc.qp_solver)
        rng = robot.stand_height
        return cls(model=model, data=rm.data, rm=rm, robot=robot, qp=qp,
                   ctrl_mass=robot.mass, ctrl_inertia=robot.inertia_matrix, n_sub=n_sub,
                   control_rate_hz=1.0 / (n_sub * model.opt.timestep),
                   height_range=(rng.min, rng.max), balance=cfg.balance, push=pc,
                   flight=cfg.flight, landing=cfg.landing, stance=cfg.stance,
                   settle=cfg.settle, addresses=(model._address, rm.data._address))

    @property
    def dt(self):
        """Control period [s]."""
        return self.n_sub * self.model.opt.timestep

    def contact_forces(self):
        """Ground reaction force on each contact now (world frame, N), keyed by contact name."""
        return dict(zip(self.robot.contact_names, self.contact_force_array()))

    def contact_force_array(self):
        """Ground reaction forces on the contacts now (C x 3, contact order, world frame, N).

        mj_contactForce on every contact of a wheel or foot with the floor, turned to the
        world frame (frame^T f) and onto the wheel or foot (`kernels.contact_forces`).
        """
        rm = self.rm
        out = np.empty((len(rm.contact_geoms), 3))
        contacts = self.contacts()
        if contacts is None:
            out.fill(0.0)
        else:
            kernels.contact_forces(*self.addresses, out, *contacts, rm.floor_geom,
                                   rm.contact_of_geom, self._f6)
        return out

    def contacts(self):
        """(geom (ncon x 2), frame (ncon x 9)) of MuJoCo's contacts now, None without any."""
        cached = self._tick_contacts
        if cached:
            return cached[0]
        data = self.data
        if not data.ncon:
            return None
        con = data.contact
        # Copies, always C-contiguous: a view of one contact is, of more is not, and each
        # layout is a kernel specialisation of its own (compiled or loaded at its first use).
        return np.ascontiguousarray(con.geom), np.ascontiguousarray(con.frame)

    def begin_tick(self):
        """Keep the contacts for the tick that starts (until `end_tick`)."""
        self._tick_contacts.append(self.contacts())

    def end_tick(self):
        """The state is about to change: forget the tick's contacts."""
        self._tick_contacts.clear()


@dataclass(frozen=True)
class Setpoint:
    """Where the balance holds the robot."""

    x_ref: np.ndarray           # CoM position in the ground plane [m]
    yaw_ref: float              # heading [rad]
    height: float               # commanded (rate-limited) stand height [m]


# Tick and Command are made every tick: plain slotted dataclasses (a frozen one's
# constructor costs four times as much). Read them, do not change them.
@dataclass(slots=True)
class Tick:
    """One control tick's inputs."""

    time: float                 # simulation time [s]
    meas: Measurement           # what the controller sees
    truth: Truth                # ground truth, for settling only
    setpoint: Setpoint
    stand_height: float         # the operator's stand height (the target of `height`) [m]
    jump: JumpState | None = None   # the jump in progress (its phases update it)


@dataclass(slots=True)
class Command:
    """What a controller commands for a tick; None leaves the simulation's value as it is."""

    tau: np.ndarray | None = None       # joint torques; None: the new `mode` acts this tick
    mode: Mode | None = None            # the mode to switch to
    setpoint: Setpoint | None = None
    forces: np.ndarray | None = None    # contact forces (C x 3) the torques apply [N]
    finished: bool = False              # the jump is over: evaluate it (before `mode`)
