"""Transcriptions of the jump NLP: where variables and constraint rows sit.

* SeedTranscription: the seed's decision vector [Xdd, Xd, X, F] per knot (24 N values for
  two contacts) with Eqs (1)-(7) as equality rows between consecutive knots.
* CondensedTranscription: multiple shooting, w = [x0, u0, x1, u1, ..., xN] with state
  [p, α, ṗ, ω], control [F, α̇] and x(k+1) = f(x(k), u(k)). Each stage lists its dynamics gap
  first and then its path rows, the order fatrop's structure detection needs.
* KinodynamicTranscription: the condensed stages plus the legs: joint angles per knot (in the
  control of the stage ending at the knot; in the state too where a leg is in the air),
  contact point = forward kinematics, motor torque limits, wheels rolling where the body
  points. Its knot arrays carry the joint angles (`KnotArrays.joints`).

Wheels (rolling contacts) add how far they have rolled along the heading to the knot vector
(seed) or the state (condensed): in stance a wheel rolls, in the air its value is kept, and it
lands where along the landing heading the solver puts it. Point feet stay parameters. Each
knot's time step is a parameter, so one built NLP serves every phase duration.

All read the same parameter vector (layout.global_param_layout + per-knot params), use the
same constraint families and costs from `formulation`, and expose a casadi Function that maps
(w, p) to the knot arrays (`knot_arrays`: a KnotArrays), so results are unpacked in one way.
Numbers come in as typed records too: the guess and the tracking reference as a
`reference.ReferenceMotion`, the initial state as an `InitialState`.
"""

from dataclasses import dataclass
from functools import cached_property
from types import SimpleNamespace

import casadi as ca
import numpy as np

from . import contact as ct
from . import formulation as fm
from .dynamics import SEMI_IMPLICIT, ZERO_ORDER_HOLD
from .errors import ConfigError, InfeasibleError
from .kinematics import base_from_com, joint_spans, leg_kinematics, stand_joints
from .layout import (
    WEIGHT_BLOCKS,
    Layout,
    control_layout,
    global_param_layout,
    kinodynamic_control_layout,
    kinodynamic_state_layout,
    knot_layout,
    knot_param_layout,
    state_layout,
)
from .rotation import rotation_zyx
from .schedule import Phase


@dataclass(frozen=True)
class InitialState:
    """The given state at t = 0 (world frame): the initial-state parameters of the NLP."""

    position: np.ndarray        # (3,) CoM position [m]
    euler: np.ndarray           # (3,) ZYX angles [rad]
    velocity: np.ndarray        # (3,) CoM velocity [m/s]
    omega: np.ndarray           # (3,) angular velocity [rad/s]
    # (n_joints,) leg joint angles [rad] (kinodynamic form; None: the inverse kinematics of the
    # start stance)
    joints: np.ndarray = None


@dataclass(frozen=True)
class KnotArrays:
    """The knot arrays of a solution (world frame): knot 0 is the initial state, N follow."""

    position: np.ndarray        # (N+1, 3) CoM position [m]
    euler: np.ndarray           # (N+1, 3) ZYX angles [rad] (zero without attitude)
    velocity: np.ndarray        # (N+1, 3) CoM velocity [m/s]
    omega: np.ndarray           # (N+1, 3) angular velocity [rad/s]
    acceleration: np.ndarray    # (N, 3) CoM acceleration of knots 1..N [m/s^2]
    omega_dot: np.ndarray       # (N, 3) angular acceleration of knots 1..N [rad/s^2]
    forces: np.ndarray          # (N, C, 3) contact forces [N]
    feet: np.ndarray            # (N, C, 3) contact points (touchdown points in flight) [m]
    # (N+1, n_joints) leg joint angles [rad], knot 0 the initial posture; contacts in order,
    # each leg's joints in kinematics.LegKinematics.joint_names order (kinodynamic form only)
    joints: np.ndarray = None
    integration: str = SEMI_IMPLICIT    # how the positions follow (dynamics)


def _symbolic(value, depth=0):
    """Whether a value is or holds a CasADi expression (SX/MX)."""
    if isinstance(value, (ca.SX, ca.MX)):
        return True
    if depth > 3:
        return False
    if isinstance(value, dict):
        return any(_symbolic(v, depth + 1) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(_symbolic(v, depth + 1) for v in value)
    if isinstance(value, SimpleNamespace):
        return any(_symbolic(v, depth + 1) for v in vars(value).values())
    return _symbolic(value.expr, depth + 1) if isinstance(value, fm.Rows) else False


class Transcription:
    """Common part: parameters, row collection, result extraction."""

    name = ""
    n_joints = 0    # leg joint angles per knot (the kinodynamic form's)
    integration = SEMI_IMPLICIT     # Eq 6 of the model's step (dynamics)
    usable = 1.0    # share of the force limits the plan may use (the kinodynamic form's)

    def __init__(self, model, phase_index, in_contact, weights=None, max_tilt=None,
                 rolling_weight=0.0):
        """Build the NLP expressions for one contact schedule (knot counts and contacts).

        weights: a planner_config.Weights to bake into the cost as constants (about 4 %
        faster solves), or None to read them from the parameter vector at every solve.
        max_tilt: bound on |roll| and |pitch| of every knot [rad] (None: unbounded).
        rolling_weight: cost on the wheels' rolling speed [s^2/m^2].
        """
        self.model = model
        self.robot = model.robot
        self.attitude = model.attitude
        self.phase_index = np.asarray(phase_index)
        self.in_contact = np.asarray(in_contact, bool)
        self.n = len(self.phase_index)
        self.c = self.robot.n_contacts
        self.n_wheels = len(self.robot.rolling_contacts)
        self.max_tilt = max_tilt
        self.rolling_weight = float(rolling_weight)
        self.takeoff_knot = int(np.count_nonzero(self.phase_index == Phase.PUSH))
        self.gpar = global_param_layout(self.n_joints)
        self.kpar = knot_param_layout(self.c)
        self.param_layout = Layout("params", [("global", self.gpar.size),
                                              ("knots", self.kpar.size * self.n)])
        self.p = ca.SX.sym("p", self.param_layout.size)
        self.gp = self.gpar.split(self.p[: self.gpar.size])
        kp = self.p[self.gpar.size:]
        self.kp = [self.kpar.split(kp[k * self.kpar.size:(k + 1) * self.kpar.size])
                   for k in range(self.n)]
        self.baked_weights = weights
        self.weights = weights if weights is not None else SimpleNamespace(
            **{name: self.gp[f"w_{name}"] for name in WEIGHT_BLOCKS})
        self.g_rows = []
        self.families = {}
        self.cost = 0
        self._build()
        self.w = ca.vertcat(*self._w_parts)
        # Simple bounds on decision variables (lbx <= w <= ubx), from `bound` calls.
        self.lbx = np.full(self.w.shape[0], -np.inf)
        self.ubx = np.full(self.w.shape[0], np.inf)
        starts = np.cumsum([0] + [v.shape[0] for v in self._w_parts])
        for part, block, lo, hi in getattr(self, "_bounds", []):
            idx = starts[part] + np.arange(block.start, block.stop)
            self.lbx[idx], self.ubx[idx] = lo, hi
        self.g = ca.vertcat(*[r.expr for r in self.g_rows])
        self.lbg = np.concatenate([r.lb for r in self.g_rows])
        self.ubg = np.concatenate([r.ub for r in self.g_rows])
        self.equality = [e for r in self.g_rows for e in r.equality]
        # (family, first row, end) per row block, so that row_indices needs no expressions.
        self.row_spans, start = [], 0
        for r in self.g_rows:
            n = r.expr.shape[0]
            self.families[r.family] = self.families.get(r.family, 0) + n
            self.row_spans.append((r.family, start, start + n))
            start += n
        self.sizes = {"w": int(self.w.shape[0]), "g": int(self.g.shape[0]),
                      "p": int(self.p.shape[0])}
        out = self._knot_arrays
        self.extract = ca.Function("extract", [self.w, self.p],
                                   [ca.horzcat(*out[k]).T for k in self._array_names],
                                   ["w", "p"], list(self._array_names))

    _array_names = ("position", "euler", "velocity", "omega", "acceleration", "omega_dot",
                    "forces", "feet")

    def request_refusal(self, spec):
        """InfeasibleError for a request this NLP's robot model cannot make (None: none)."""
        return None

    def knot_arrays(self, w, p):
        """The KnotArrays of decision vector `w` under parameters `p`."""
        values = {name: np.array(v) for name, v in zip(self._array_names, self.extract(w, p))}
        if "joints" in values:
            values["joints"] = values["joints"].reshape(self.n + 1, self.n_joints)
        for name in ("forces", "feet"):
            values[name] = values[name].reshape(self.n, self.c, 3)
        return KnotArrays(**values, integration=self.integration)

    def add(self, rows):
        """Append constraint rows (a list of formulation.Rows) in order."""
        self.g_rows.extend(rows)

    @cached_property
    def nlp(self):
        """The casadi NLP dict {x, p, f, g}.

        Common subexpressions are merged first: the per-knot rotation matrices appear in
        several constraint families, and merging them shortens the derivative graphs. Merged
        once: the solver and its fallback are built from the same dict.
        """
        return {"x": self.w, "p": self.p, "f": ca.cse(self.cost), "g": ca.cse(self.g)}

    def init_blocks(self):
        """Initial-state parameter blocks, named like the knot blocks."""
        blocks = {"pos": self.gp["init_pos"], "vel": self.gp["init_vel"]}
        if self.attitude:
            blocks.update(euler=self.gp["init_euler"], omega=self.gp["init_omega"])
        return blocks

    def stance(self, k):
        """Per contact: in stance at knot k (0..N; the initial state stands)."""
        return np.ones(self.c, bool) if k == 0 else self.in_contact[k - 1]

    def wheel_modes(self, k):
        """How each wheel moves from knot k to knot k+1 (formulation.wheel_modes)."""
        return fm.wheel_modes(self.robot, self.stance(k), self.stance(k + 1))

    def contact_points(self, k, wheels):
        """The 3 C contact points of knot k (1..N) with the wheels rolled by `wheels`."""
        kp = self.kp[k - 1]
        return fm.contact_points(self.robot, kp["feet"], kp["heading"], wheels)

    def reported_feet(self, feet):
        """Plan's contact points per knot: in flight the touchdown points of the landing."""
        flight = [k for k in range(self.n) if not self.in_contact[k].any()]
        if flight and flight[-1] + 1 < self.n:
            touchdown = feet[flight[-1] + 1]
            feet = [touchdown if k in flight else f for k, f in enumerate(feet)]
        return feet

    def stage_constraints(self, k, knot, euler, feet):
        """Rows on knot k (1..N): reach box, take-off height and speed, attitude bound."""
        contact = self.in_contact[k - 1]
        rows = self._reach_box(knot, euler, feet, contact)
        if k == self.takeoff_knot:
            rows += fm.takeoff_state(knot["pos"], knot["vel"], self.gp["takeoff_z"],
                                     self.gp["takeoff_vz"])
        if euler is not None and self.max_tilt is not None:
            rows += fm.tilt_bound(euler, self.max_tilt)
        return rows

    def _reach_box(self, knot, euler, feet, contact):
        return fm.reach_box(self.robot, knot["pos"], euler, feet, contact)

    def wheel_guess(self, guess):
        """(N+1, W) wheel roll of a ReferenceMotion guess (knot 0 included): kept in the air."""
        rolled = guess.rolled
        w = np.zeros((self.n + 1, self.n_wheels))
        for k in range(1, self.n + 1):
            carried = [m == "carried" for m in self.wheel_modes(k - 1)]
            w[k] = np.where(carried, w[k - 1], rolled[k - 1])
        return w

    def _global_params(self, schedule, initial):
        """Global parameter blocks beyond the SRB's (none here)."""
        return {}

    def row_indices(self, family):
        """Indices into g of the rows of one constraint family."""
        out = [i for name, start, end in self.row_spans if name == family
               for i in range(start, end)]
        return np.array(out, dtype=int)

    def runtime_copy(self):
        """This transcription without its expressions: what solving and reading plans need.

        The layouts, bounds, row spans and the numeric Functions (`extract`, `leg_loads`)
        stay; the symbols (w, p, g, the cost, the rows' expressions) go, so that the copy
        pickles small (compiled_nlp caches it beside the NLP's compiled functions).
        """
        copy = object.__new__(type(self))
        copy.__dict__.update({k: v for k, v in vars(self).items() if not _symbolic(v)})
        return copy

    @property
    def stage_structure(self):
        """The stage sizes {N, nx, nu, ng} (lists of N+1) fatrop needs for a compiled NLP.

        None for a transcription without stages (the seed's). The rows are in stage order:
        stage k's gap (x_k+1 - f(x_k, u_k)), then the rows on (x_k, u_k); stage N's rows
        on x_N last.
        """
        starts = getattr(self, "_stage_rows_start", None)
        if starts is None:
            return None
        ends = [start for start in starts[1:]] + [self.sizes["g"]]
        gaps = [self.xlays[k + 1].size for k in range(self.n)] + [0]
        return {"N": self.n, "nx": [lay.size for lay in self.xlays],
                "nu": [lay.size for lay in self.ulays] + [0],
                "ng": [end - start - gap for start, end, gap in zip(starts, ends, gaps)]}

    def pack_params(self, spec, schedule, reference, initial):
        """Numeric parameter vector for one request.

        schedule: its reference.ContactSchedule; reference: its ReferenceMotion; initial: the
        InitialState.
        """
        # The ballistic take-off speed is half a flight step of gravity below the knot mean
        # (semi-implicit Euler); with held forces the knot velocity is the take-off's.
        dt_flight = float(schedule.dt[min(self.takeoff_knot, self.n - 1)])
        if self.integration == ZERO_ORDER_HOLD:
            dt_flight = 0.0
        gp = self.gpar.join(init_pos=initial.position,
                            init_euler=initial.euler, init_vel=initial.velocity,
                            init_omega=initial.omega,
                            goal_pos=[spec.forward, spec.lateral, spec.stand_height],
                            goal_euler=[0.0, 0.0, spec.yaw],
                            takeoff_z=spec.takeoff_height,
                            takeoff_vz=spec.takeoff_speed
                            - 0.5 * self.robot.gravity_vector[2] * dt_flight,
                            **{f"w_{name}": getattr(spec.weights, name)
                               for name in WEIGHT_BLOCKS},
                            **self._global_params(schedule, initial))
        n = self.n
        kps = self.kpar.stack(
            n, dt=schedule.dt, feet=schedule.feet.reshape(n, -1), heading=schedule.heading,
            ref_pos=reference.position[1:], ref_euler=reference.euler[1:],
            ref_vel=reference.velocity[1:], ref_omega=reference.omega[1:],
            ref_acc=reference.acceleration, ref_omega_dot=reference.omega_dot)
        return np.concatenate([gp, kps.ravel()])


class SeedTranscription(Transcription):
    """The seed's per-knot decision vector [Xdd, Xd, X, F] with Eqs (1)-(7) as rows."""

    name = "seed"

    def _build(self):
        lay = self.layout = knot_layout(self.c, self.attitude, self.n_wheels)
        z = [lay.sym(f"z{k + 1}") for k in range(self.n)]
        self._w_parts = z
        knots = [lay.split(zk) for zk in z]
        prev = self.init_blocks()
        prev_wheels = ca.SX.zeros(self.n_wheels)  # the push starts at the reference points
        feet_per_knot = []
        for k, knot in enumerate(knots):
            kp = self.kp[k]
            dt = kp["dt"]
            feet = self.contact_points(k + 1, knot.get("wheels"))
            feet_per_knot.append(feet)
            if self.attitude:
                res = self.model.residual(knot["acc"], knot["omega_dot"], knot["vel"],
                                          knot["omega"], knot["pos"], knot["euler"],
                                          knot["force"], prev["vel"], prev["omega"],
                                          prev["pos"], prev["euler"], feet, dt)
            else:
                res = self.model.residual(knot["acc"], knot["vel"], knot["pos"], knot["force"],
                                          prev["vel"], prev["pos"], feet, dt)
            self.add([fm.Rows("dynamics", res, np.zeros(res.shape[0]), np.zeros(res.shape[0]))])
            if self.n_wheels:
                rows, speeds = fm.wheel_motion(self.robot, prev_wheels, knot["wheels"], dt,
                                               self.wheel_modes(k))
                self.add(rows)
                self.cost += fm.rolling_cost(ca.vertcat(*speeds), self.rolling_weight)
                prev_wheels = knot["wheels"]
            self._knot_rows(k + 1, knot, kp, feet)
            self.cost += fm.tracking_cost(knot, kp, self.weights,
                                          fm.STATE_BLOCKS + fm.ACCEL_BLOCKS)
            self.cost += fm.force_cost(knot["force"], self.weights, self.c)
            prev = knot
        init = self.init_blocks()
        zero3 = ca.SX.zeros(3)
        self._knot_arrays = {
            "position": [init["pos"]] + [kn["pos"] for kn in knots],
            "velocity": [init["vel"]] + [kn["vel"] for kn in knots],
            "euler": [init.get("euler", zero3)] + [kn.get("euler", zero3) for kn in knots],
            "omega": [init.get("omega", zero3)] + [kn.get("omega", zero3) for kn in knots],
            "acceleration": [kn["acc"] for kn in knots],
            "omega_dot": [kn.get("omega_dot", zero3) for kn in knots],
            "forces": [kn["force"] for kn in knots],
            "feet": self.reported_feet(feet_per_knot),
        }

    def _knot_rows(self, k, knot, kp, feet):
        contact = self.in_contact[k - 1]
        self.add(fm.force_families(self.robot, knot["force"], contact, kp["heading"]))
        self.add(self.stage_constraints(k, knot, knot.get("euler"), feet))
        if k == self.n:
            self.add(fm.final_rest_state(knot, self.gp["goal_pos"], self.gp["goal_euler"]))
            self.add(fm.final_rest_accel(knot))
            if self.n_wheels:
                self.add(fm.final_wheels(knot["wheels"]))

    def pack_guess(self, guess):
        """Decision vector of a guess (a reference.ReferenceMotion)."""
        n = self.n
        blocks = dict(acc=guess.acceleration, vel=guess.velocity[1:],
                      pos=guess.position[1:], force=guess.forces.reshape(n, -1))
        if self.attitude:
            blocks.update(omega_dot=guess.omega_dot, omega=guess.omega[1:],
                          euler=guess.euler[1:])
        if self.n_wheels:
            blocks["wheels"] = self.wheel_guess(guess)[1:]
        return self.layout.stack(n, **blocks).ravel()


class CondensedTranscription(Transcription):
    """Multiple shooting: state [p, α, ṗ, ω], control [F, α̇], stage-ordered for fatrop.

    The stage hooks (`_state_layout`, `_control_layout`, `_wheels_next`, `_next_blocks`,
    `_initial_blocks`, `_rolling_heading`, `_stage_rows`, `_state_rows`, `_final_rows`) are
    where the kinodynamic form adds its legs; here they give the SRB model's rows.
    """

    name = "condensed"

    @property
    def force_scale(self):
        """Newtons per unit of the force control: the static load of one contact [N]."""
        return self.robot.mass * self.robot.g / self.robot.n_contacts

    def _state_layout(self, k):
        return state_layout(self.attitude, self.n_wheels)

    def _control_layout(self, k):
        # Controls carry forces only for the contacts in the schedule: in flight the control is
        # just (α̇, ω̇), which makes those stages cheaper for fatrop than zero-force rows would.
        return control_layout(int(np.count_nonzero(self.in_contact[k])), self.attitude,
                              self.modes[k].count("roll"), self.modes[k].count("touchdown"))

    def _stage_force(self, k, uk):
        """The world forces (3 C) of knot k+1 from stage k's control.

        The force control is in units of the static per-contact load: it puts forces on the
        scale of the other variables, which fatrop (no automatic scaling) needs.
        """
        return fm.scheduled_force(self.force_scale * uk["force"], self.in_contact[k])

    def _shoot(self, k, xk, uk, feet, dt):
        """The SRB step of stage k with attitude (dynamics.SrbModel.step).

        A dict of knot k+1's pos, euler, vel, omega, acc, omega_dot, implicit (Eq 2) and
        force (world).
        """
        force = self._stage_force(k, uk)
        out = self.model.step(xk["pos"], xk["euler"], xk["vel"], xk["omega"], force,
                              uk["euler_rate"], feet, dt)
        names = ("pos", "euler", "vel", "omega", "acc", "omega_dot", "implicit")
        return dict(zip(names, out), force=force)

    def _wheels_next(self, k, xk, uk):
        """The wheel state of knot k+1 from stage k's state and control (None: no wheels)."""
        if not self.n_wheels:
            return None
        return fm.wheel_step(xk["wheels"], self.kp[k]["dt"], uk.get("roll_speed"),
                             uk.get("touchdown"), self.modes[k])

    def _next_blocks(self, k, xk, uk, wheels):
        """State blocks of knot k+1 beyond the SRB's (the wheels)."""
        return {"wheels": wheels} if self.n_wheels else {}

    def _initial_blocks(self):
        init = self.init_blocks()
        if self.n_wheels:
            init["wheels"] = ca.SX.zeros(self.n_wheels)  # the push starts at the ref points
        return init

    def _rolling_heading(self, k, xk, uk):
        """The wheels' rolling direction at knot k+1: the stance heading (a parameter)."""
        return self.kp[k]["heading"]

    def _stage_rows(self, k, xk, uk, nxt, feet):
        """Rows of stage k on knot k+1 beyond the SRB's (none here).

        nxt: its state blocks, feet: its contact points.
        """

    def _final_accel(self, knot):
        return fm.final_rest_accel(knot)

    def _final_rows(self, last):
        if self.n_wheels:
            self.add(fm.final_wheels(last["wheels"]))

    def _n_rows(self):
        return sum(r.expr.shape[0] for r in self.g_rows)

    def _build(self):
        self._stage_rows_start = []
        self.modes = [self.wheel_modes(k) for k in range(self.n)]
        # One layout per knot: fatrop takes stages of different sizes.
        self.xlays = [self._state_layout(k) for k in range(self.n + 1)]
        self.xlay = self.xlays[0]
        self.ulays = [self._control_layout(k) for k in range(self.n)]
        xs = [self.xlays[k].sym(f"x{k}") for k in range(self.n + 1)]
        us = [self.ulays[k].sym(f"u{k}") for k in range(self.n)]
        self._w_parts = [v for k in range(self.n) for v in (xs[k], us[k])] + [xs[self.n]]
        states = [xl.split(x) for xl, x in zip(self.xlays, xs)]
        accs, omega_dots = [], []
        forces = []
        for k in range(self.n):
            xk, uk, kp = states[k], self.ulays[k].split(us[k]), self.kp[k]
            dt = kp["dt"]
            contact = self.in_contact[k]
            wheels = self._wheels_next(k, xk, uk)
            feet = self.contact_points(k + 1, wheels)
            extra = self._next_blocks(k, xk, uk, wheels)
            if self.attitude:
                step = self._shoot(k, xk, uk, feet, dt)
                uk["force"] = step["force"]
                pos, euler, vel, omega, acc, omega_dot, rate_res = (
                    step[b] for b in ("pos", "euler", "vel", "omega", "acc", "omega_dot",
                                      "implicit"))
                nxt = dict(pos=pos, euler=euler, vel=vel, omega=omega, **extra)
            else:
                uk["force"] = self._stage_force(k, uk)
                pos, vel, acc = self.model.step(xk["pos"], xk["vel"], uk["force"], feet, dt)
                omega_dot, rate_res = None, None
                nxt = dict(pos=pos, vel=vel, **extra)
            # Stage k: gap first, then rows on (x_k, u_k) only.
            self._stage_rows_start.append(self._n_rows())
            size = self.xlays[k + 1].size
            gap = xs[k + 1] - self.xlays[k + 1].join(**nxt)
            self.add([fm.Rows("dynamics", gap, np.zeros(size), np.zeros(size))])
            if k == 0:
                self.add(fm.initial_state(xk, self._initial_blocks()))
            else:
                self._state_rows(k, xk)
            forces.append(uk["force"])
            nxt_knot = {"force": uk["force"], "acc": acc}
            self.add(fm.force_families(self.robot, uk["force"], contact,
                                       self._rolling_heading(k, xk, uk), schedule_rows=False,
                                       usable=self.usable))
            if "roll_speed" in uk:
                self.add(fm.rolling_speed_bound(self.robot, uk["roll_speed"]))
                self.cost += fm.rolling_cost(uk["roll_speed"], self.rolling_weight)
            if rate_res is not None:
                self.add([fm.Rows("dynamics", rate_res, np.zeros(3), np.zeros(3))])
                nxt_knot["omega_dot"] = omega_dot
            self._stage_rows(k, xk, uk, nxt, feet)
            if k + 1 == self.n:
                self.add(self._final_accel(nxt_knot))
            # Cost of stage k: state of knot k (k >= 1), acceleration and force of knot k+1.
            if k > 0:
                self.cost += fm.tracking_cost(xk, self.kp[k - 1], self.weights, fm.STATE_BLOCKS)
            self.cost += fm.tracking_cost(nxt_knot, kp, self.weights, fm.ACCEL_BLOCKS)
            self.cost += fm.force_cost(uk["force"], self.weights, self.c)
            accs.append(acc)
            omega_dots.append(omega_dot if omega_dot is not None else ca.SX.zeros(3))
        last = states[self.n]
        self._stage_rows_start.append(self._n_rows())
        self._state_rows(self.n, last)
        self.add(fm.final_rest_state(last, self.gp["goal_pos"], self.gp["goal_euler"]))
        self._final_rows(last)
        self.cost += fm.tracking_cost(last, self.kp[self.n - 1], self.weights, fm.STATE_BLOCKS)
        zero3 = ca.SX.zeros(3)
        self._states = states
        self._knot_arrays = {
            "position": [s["pos"] for s in states],
            "velocity": [s["vel"] for s in states],
            "euler": [s.get("euler", zero3) for s in states],
            "omega": [s.get("omega", zero3) for s in states],
            "acceleration": accs,
            "omega_dot": omega_dots,
            "forces": forces,
            "feet": self.reported_feet([self.contact_points(k, self._wheel_state(states[k]))
                                        for k in range(1, self.n + 1)]),
        }

    @staticmethod
    def _wheel_state(state):
        return state.get("wheels")

    def _state_rows(self, k, xk):
        """Rows on the state of knot k (1..N): reach box, take-off, attitude bound."""
        feet = self.contact_points(k, self._wheel_state(xk))
        self.add(self.stage_constraints(k, xk, xk.get("euler"), feet))

    def pack_guess(self, guess):
        """Decision vector of a guess (a reference.ReferenceMotion)."""
        n = self.n
        dt = np.diff(guess.t)
        xb = dict(pos=guess.position, vel=guess.velocity)
        if self.attitude:
            xb.update(euler=guess.euler, omega=guess.omega)
        wheels = None
        if self.n_wheels:
            wheels = self.wheel_guess(guess)
            xb["wheels"] = wheels
        x = self.xlay.stack(n + 1, **xb)
        euler_rate = np.diff(guess.euler, axis=0) / dt[:, None]
        parts = []
        for k in range(n):
            ub = dict(force=guess.forces[k][self.in_contact[k]].ravel() / self.force_scale)
            if self.attitude:
                ub.update(euler_rate=euler_rate[k])
            if wheels is not None:
                d = wheels[k + 1] - wheels[k]
                modes = self.modes[k]
                rolls = [j for j, m in enumerate(modes) if m == "roll"]
                lands = [j for j, m in enumerate(modes) if m == "touchdown"]
                if rolls:
                    ub["roll_speed"] = d[rolls] / dt[k]
                if lands:
                    ub["touchdown"] = d[lands]
            parts += [x[k], self.ulays[k].join(**ub)]
        return np.concatenate(parts + [x[-1]])


# Torque bound of the limits probe (relaxed_bounds), in units of each motor's limit: finite,
# since fatrop drops a row whose bounds are both infinite and must see the same rows.
RELAXED_TORQUE = 100.0
# Largest |lateral| [m] an axle's robot is planned for (round-off of a zero request).
LATERAL_TOLERANCE = 1e-6


class KinodynamicTranscription(CondensedTranscription):
    """The condensed multiple shooting plus the legs.

    State [p, α, ṗ, ω, wheel ground points (, q)], control [F, α(k+1), rolling speeds,
    touchdown steps, q(k+1)]: the joint angles of the stage's end knot are its control, where
    that knot's forces are too, and also state where a leg is in the air (its speed
    (q(k+1) - q(k)) / dt is costed there). Every stage reads only (x_k, u_k), so fatrop
    detects the stages (of different sizes). Per stance knot: contact point = FK(q) (3 rows
    per contact) and the motor torques of the knot's forces within their limits; per knot:
    the joint ranges less a margin (bounds); in the air: contacts above the ground. Wheels
    roll along the body's heading of each step (contact.rolling_direction), so they never
    slip sideways in a turn. Wheels whose legs cannot move them sideways (no abduction) share
    one axle: a ground point under the body's lateral axis, from which the wheels sit at
    their legs' lateral offsets (an exact differential drive, whose body cannot roll on its
    wheels; two such wheels tracked one by one would make the lateral leg rows rank
    deficient). The reach box stays as a coarse bound, the normal force bound as a safety.
    """

    name = "kinodynamic"
    integration = ZERO_ORDER_HOLD   # SrbModel.attitude_step
    _array_names = CondensedTranscription._array_names + ("joints",)

    def __init__(self, model, phase_index, in_contact, weights=None, max_tilt=None,
                 rolling_weight=0.0, joint_margin=0.05, joint_rate_weight=1e-3, legs=None,
                 reach_margin=0.0, force_headroom=0.0):
        """Build the NLP as CondensedTranscription does, plus the legs.

        joint_margin [rad] off each joint stop, joint_rate_weight [s^2/rad^2] on q̇ where a
        leg is in the air, legs: the robot's LegKinematics (default
        kinematics.leg_kinematics of the model's robot), reach_margin [m] widening each face
        of the reach box, force_headroom [-] the share of the normal-force, wheel-torque and
        motor-torque limits the plan leaves to the tracking controller.
        """
        if not model.attitude:
            raise ConfigError("model", "the kinodynamic formulation needs the srb model")
        robot = model.robot
        self.legs = leg_kinematics(robot) if legs is None else tuple(legs)
        self.spans = joint_spans(self.legs)
        self.n_joints = self.spans[-1].stop
        self.base = base_from_com(robot)
        self.stand_joints = stand_joints(robot)
        self.joint_margin = float(joint_margin)
        self.joint_rate_weight = float(joint_rate_weight)
        self.reach_margin = float(reach_margin)
        self.force_headroom = float(force_headroom)
        self.usable = 1.0 - self.force_headroom
        in_plane = [i for i in robot.rolling_contacts if self.legs[i].in_plane]
        self.axle = tuple(in_plane) if len(in_plane) >= 2 else ()
        self.free_wheels = tuple(i for i in robot.rolling_contacts if i not in self.axle)
        lateral = np.array([self.legs[i].lateral_offset(self.base) for i in self.axle])
        # Each axle wheel's offset to the left of the axle point, which is their mean.
        self.axle_offsets = tuple(lateral - lateral.mean()) if self.axle else ()
        schedule = np.asarray(in_contact, bool)
        if self.axle and not (schedule[:, self.axle] == schedule[:, self.axle[:1]]).all():
            raise ConfigError("schedule", "the wheels of an axle must touch down and lift off "
                              "together")
        self.speed_limited = any(h.speed_limit is not None for leg in self.legs
                                 for h in leg.joints)
        self._torque_ratios = []
        super().__init__(model, phase_index, in_contact, weights=weights, max_tilt=max_tilt,
                         rolling_weight=rolling_weight)
        zero = ca.SX.zeros(self.n_joints)
        ratios = [zero] + [r if r is not None else zero for r in self._torque_ratios]
        self.leg_loads = ca.Function("leg_loads", [self.w, self.p],
                                     [ca.horzcat(*ratios).T], ["w", "p"], ["torque_ratio"])

    # ---- wheels --------------------------------------------------------------------------

    def _mode(self, k, i):
        """How contact i (a wheel) moves from knot k to k+1: roll, touchdown or carried."""
        return self.modes[k][self.robot.rolling_contacts.index(i)]

    def _axle_mode(self, k):
        return self._mode(k, self.axle[0]) if self.axle else None

    def _free_modes(self, k):
        return [self._mode(k, i) for i in self.free_wheels]

    def _wheel_blocks(self, state, yaw):
        """The wheel state of a knot as a dict (axle_point, wheel_points, yaw); None: none."""
        if not self.n_wheels:
            return None
        return {"axle_point": state.get("axle_point"),
                "wheel_points": state.get("wheel_points"), "yaw": yaw}

    def _wheel_state(self, state):
        return self._wheel_blocks(state, state["euler"][2])

    def _ground_points(self, wheels):
        """{contact: (x, y)} of the wheels of a wheel state."""
        points = {}
        for i, offset in zip(self.axle, self.axle_offsets):
            points[i] = ct.axle_wheel(wheels["axle_point"], offset, wheels["yaw"])
        for j, i in enumerate(self.free_wheels):
            points[i] = wheels["wheel_points"][2 * j:2 * j + 2]
        return points

    def contact_points(self, k, wheels):
        """The 3 C contact points of knot k (1..N): wheels at their ground points."""
        if wheels is None:
            return self.kp[k - 1]["feet"]
        return fm.ground_points(self.robot, self.kp[k - 1]["feet"], self._ground_points(wheels))

    def _yaws(self, k, xk, uk):
        """Yaw of knots k and k+1."""
        return xk["euler"][2], uk["euler_next"][2]

    def _shoot(self, k, xk, uk, feet, dt):
        """The step with α(k+1) as the control (dynamics.attitude_step).

        Also knot k+1's body-frame forces and contact offsets from the CoM (into `uk`).
        """
        force = self._stage_force(k, uk)
        out = self.model.attitude_step(xk["pos"], xk["euler"], xk["vel"], xk["omega"], force,
                                       uk["euler_next"], feet, dt)
        names = ("pos", "euler", "vel", "omega", "acc", "omega_dot", "implicit", "force_body",
                 "offsets")
        step = dict(zip(names, out), force=force)
        contact = self.in_contact[k]
        uk["force_body"] = ca.vertcat(*[step["force_body"][3 * i:3 * i + 3]
                                        for i in range(self.c) if contact[i]])
        uk["offsets"] = step["offsets"]
        return step

    def _rolling_heading(self, k, xk, uk):
        """The rolling direction at knot k+1, where its forces act: that knot's heading."""
        return ca.vertcat(*ct.heading(self._yaws(k, xk, uk)[1]))

    def _wheels_next(self, k, xk, uk):
        if not self.n_wheels:
            return None
        dt = self.kp[k]["dt"]
        yaw0, yaw1 = self._yaws(k, xk, uk)
        direction = ct.rolling_direction(yaw0, yaw1)
        nxt = {"axle_point": None, "wheel_points": None, "yaw": yaw1}
        if self.axle:
            nxt["axle_point"] = fm.ground_step(xk["axle_point"], dt, uk.get("axle_speed"),
                                               uk.get("axle_touchdown"), self._axle_mode(k),
                                               direction)
        if self.free_wheels:
            parts, r, t = [], 0, 0
            for j, mode in enumerate(self._free_modes(k)):
                speed = jump = None
                if mode == "roll":
                    speed, r = uk["roll_speed"][r], r + 1
                elif mode == "touchdown":
                    jump, t = uk["touchdown"][2 * t:2 * t + 2], t + 1
                parts.append(fm.ground_step(xk["wheel_points"][2 * j:2 * j + 2], dt, speed,
                                            jump, mode, direction))
            nxt["wheel_points"] = ca.vertcat(*parts)
        return nxt

    def _next_blocks(self, k, xk, uk, wheels):
        blocks = {}
        if "joints" in self.xlays[k + 1]:
            blocks["joints"] = uk["joints"]
        if self.axle:
            blocks["axle_point"] = wheels["axle_point"]
        if self.free_wheels:
            blocks["wheel_points"] = wheels["wheel_points"]
        return blocks

    def _initial_blocks(self):
        init = self.init_blocks()
        # The push starts at its reference points.
        feet = self.kp[0]["feet"]
        if self.axle:
            init["axle_point"] = sum(feet[3 * i:3 * i + 2] for i in self.axle) / len(self.axle)
        if self.free_wheels:
            init["wheel_points"] = ca.vertcat(*[feet[3 * i:3 * i + 2] for i in self.free_wheels])
        if "joints" in self.xlays[0]:
            init["joints"] = self.gp["init_joints"]
        return init

    # ---- hooks of the condensed stage ------------------------------------------------------

    def joints_in_state(self, k):
        """Whether knot k's joint angles are state.

        Where stage k needs them for the speed of a leg in the air (or for joint speed
        limits, which every stage then reads).
        """
        if self.speed_limited:
            return True
        return k < self.n and not (self.stance(k) & self.stance(k + 1)).all()

    def _state_layout(self, k):
        return kinodynamic_state_layout(len(self.free_wheels), bool(self.axle),
                                        self.n_joints if self.joints_in_state(k) else 0)

    def _control_layout(self, k):
        modes = self._free_modes(k)
        return kinodynamic_control_layout(int(np.count_nonzero(self.in_contact[k])),
                                          modes.count("roll"), modes.count("touchdown"),
                                          self._axle_mode(k), self.n_joints)

    def _reach_box(self, knot, euler, feet, contact):
        return []   # in the stage before the knot (_stage_rows)

    def _stage_rows(self, k, xk, uk, nxt, feet):
        """Knot k+1's legs and the stage's joint and axle speeds.

        Contact = FK, motor torques (the knot's forces are stage k's), joint ranges.
        """
        contact = self.in_contact[k]
        q = uk["joints"]
        self._joints.append(q)
        rot = rotation_zyx(nxt["euler"])
        rows = fm.joint_torque(self.legs, self.spans, q, uk["force_body"], rot, contact,
                               self.usable)
        self.add(rows)
        self._torque_ratios.append(self._per_joint(rows[0].expr, contact) if rows else None)
        # The final rest state (p, α at rest at N) holds knots N-1 and N in one pose: at N
        # an in-plane wheel's lateral row would repeat N-1's (its ground point rolls only
        # along the heading).
        self.add(fm.leg_contact(self.legs, self.spans, self.base, uk["offsets"], rot, q,
                                contact, self.axle, lateral=k + 1 < self.n))
        # The reach box on the same offsets (in the state's own terms it would repeat their
        # derivatives): a coarse bound beside the legs' kinematics, widened by reach_margin.
        self.add(fm.reach_box_of_offsets(self.robot, uk["offsets"], contact,
                                         self.reach_margin))
        # Bounds on the controls, not rows: cheaper for fatrop.
        self._bounds.append((2 * k + 1, self.ulays[k].slice("joints"),
                             *fm.joint_range_bound(self.legs, self.joint_margin)))
        if "axle_speed" in uk:
            yaw0, yaw1 = self._yaws(k, xk, uk)
            self.add(fm.axle_rolling_speed(self.robot, uk["axle_speed"], self.kp[k]["dt"],
                                           self.axle_offsets, yaw0, yaw1))
            self.cost += fm.rolling_cost(uk["axle_speed"], self.rolling_weight)
        if "joints" in xk:
            rates = (q - xk["joints"]) / self.kp[k]["dt"]
            self.add(fm.joint_speed(self.legs, rates))
            # Where a leg is in the air at either end of the stage its motion is free: keep
            # it smooth. In stance the contact fixes it.
            free = ~(self.stance(k) & self.stance(k + 1))
            idx = [j for i in range(self.c) if free[i]
                   for j in range(self.spans[i].start, self.spans[i].stop)]
            if idx:
                self.cost += fm.joint_rate_cost(rates[idx], self.joint_rate_weight)

    def _per_joint(self, stacked, contact):
        """A stacked per-stance-contact vector spread over all joints (zeros in the air)."""
        parts, r = [], 0
        for i, leg in enumerate(self.legs):
            if contact[i]:
                parts.append(stacked[r:r + leg.n_joints])
                r += leg.n_joints
            else:
                parts.append(ca.SX.zeros(leg.n_joints))
        return ca.vertcat(*parts)

    def _state_rows(self, k, xk):
        """Rows on knot k (1..N): the condensed rows, the axle level, flight clearance."""
        super()._state_rows(k, xk)
        contact = self.in_contact[k - 1]
        # At N-1 and N the final rest state levels the body already.
        if self.axle and contact[self.axle[0]] and k < self.n - 1:
            self.add(fm.axle_level(xk["euler"]))
        if not contact.any():
            self.add(fm.ground_clearance(self.legs, self.spans, self.base, xk["pos"],
                                         rotation_zyx(xk["euler"]), xk["joints"]))

    def _final_accel(self, knot):
        if self.axle:
            return fm.final_rest_accel_on_axle(knot, self.kp[self.n - 1]["heading"])
        return fm.final_rest_accel(knot)

    def _final_rows(self, last):
        kp = self.kp[self.n - 1]
        feet = kp["feet"]
        points, goals = [], []
        if self.axle:
            points.append(last["axle_point"])
            goals.append(sum(feet[3 * i:3 * i + 2] for i in self.axle) / len(self.axle))
        for j, i in enumerate(self.free_wheels):
            points.append(last["wheel_points"][2 * j:2 * j + 2])
            goals.append(feet[3 * i:3 * i + 2])
        self.add(fm.final_ground_points(points, goals, kp["heading"]))

    def _build(self):
        self._joints = []
        self._bounds = []
        super()._build()
        self._knot_arrays["joints"] = [self.gp["init_joints"]] + self._joints

    # ---- numbers in ------------------------------------------------------------------------

    def _global_params(self, schedule, initial):
        joints = initial.joints
        if joints is None:
            feet = schedule.feet[0][None]
            joints = self.leg_ik(feet, initial.position[None], initial.euler[None])[0]
        return {"init_joints": joints}

    def leg_ik(self, feet, position, euler):
        """(K, n_joints) joint angles that put the contacts at `feet` (K, C, 3), world.

        position, euler: (K, 3) CoM and ZYX angles of the body. A few Gauss-Newton steps
        from the stand posture (kinematics.LegKinematics.inverse): a guess, not a solve.
        """
        rot = rotation_zyx(np.asarray(euler, float))
        offsets = np.einsum("kji,kcj->kci", rot, feet - position[:, None, :]) - self.base
        q = np.empty((len(feet), self.n_joints))
        for i, leg in enumerate(self.legs):
            span = self.spans[i]
            q[:, span] = leg.inverse(offsets[:, i], rot, self.stand_joints[span],
                                     iterations=20, margin=self.joint_margin)
        return q

    def _under_body(self, guess, nominal):
        """(N+1, 2) a ground point under the body's nominal stance point (x, y, body).

        It follows the body in stance and stays where it left the ground in the air.
        """
        pts = np.zeros((self.n + 1, 2))
        on = [self.stance(k).all() for k in range(self.n + 1)]
        for k in range(self.n + 1):
            c, s = np.cos(guess.euler[k, 2]), np.sin(guess.euler[k, 2])
            under = guess.position[k, :2] + np.array([c * nominal[0] - s * nominal[1],
                                                      s * nominal[0] + c * nominal[1]])
            pts[k] = under if on[k] or k == 0 else pts[k - 1]
        return pts

    def pack_guess(self, guess):
        """Decision vector of a guess (a reference.ReferenceMotion).

        The reference with its wheels under the body (a turn rolls them where they point)
        and the legs' inverse kinematics of its contacts.
        """
        n = self.n
        dt = np.diff(guess.t)
        nominal = np.array([c.nominal for c in self.robot.contacts])
        feet = np.concatenate([guess.feet[:1], guess.feet], axis=0).copy()
        xb = dict(pos=guess.position, vel=guess.velocity, euler=guess.euler,
                  omega=guess.omega)
        axle = None
        if self.axle:
            axle = self._under_body(guess, nominal[list(self.axle)].mean(axis=0))
            xb["axle_point"] = axle
            for i, offset in zip(self.axle, self.axle_offsets):
                feet[:, i, :2] = ct.axle_wheel(axle, offset, guess.euler[:, 2])
        free = [self._under_body(guess, nominal[i]) for i in self.free_wheels]
        if free:
            xb["wheel_points"] = np.concatenate(free, axis=1)
            for i, pts in zip(self.free_wheels, free):
                feet[:, i, :2] = pts
        q = self.leg_ik(feet, guess.position, guess.euler)
        # In the air the legs move from their take-off to their touchdown posture.
        stance = np.array([self.stance(k) for k in range(n + 1)])
        for i in range(self.c):
            on = np.flatnonzero(stance[:, i])
            for j in range(self.spans[i].start, self.spans[i].stop):
                q[:, j] = np.interp(np.arange(n + 1), on, q[on, j])
        xb["joints"] = q
        x = [self.xlays[k].join(**{b: v[k] for b, v in xb.items() if b in self.xlays[k]})
             for k in range(n + 1)]
        parts = []
        for k in range(n):
            ub = dict(force=guess.forces[k][self.in_contact[k]].ravel() / self.force_scale,
                      euler_next=guess.euler[k + 1], joints=q[k + 1])
            direction = ct.rolling_direction(guess.euler[k, 2], guess.euler[k + 1, 2])
            if axle is not None:
                step = axle[k + 1] - axle[k]
                if self._axle_mode(k) == "roll":
                    ub["axle_speed"] = (step @ direction) / dt[k]
                elif self._axle_mode(k) == "touchdown":
                    ub["axle_touchdown"] = step
            rolls, lands = [], []
            for j, mode in enumerate(self._free_modes(k)):
                step = free[j][k + 1] - free[j][k]
                if mode == "roll":
                    rolls.append((step @ direction) / dt[k])
                elif mode == "touchdown":
                    lands.extend(step)
            if rolls:
                ub["roll_speed"] = rolls
            if lands:
                ub["touchdown"] = lands
            parts += [x[k], self.ulays[k].join(**ub)]
        return np.concatenate(parts + [x[-1]])

    # ---- limits of a solution ------------------------------------------------------------

    def request_refusal(self, spec):
        """A sideways jump of wheels on one axle: refused, naming the legs.

        Wheels whose legs have no abduction roll only along the heading with the body level
        over them (the axle rows): a differential drive, whose CoM cannot move sideways in
        stance without turning, so no push gives it a lateral take-off speed.
        """
        if not self.axle or abs(spec.lateral) <= LATERAL_TOLERANCE:
            return None
        legs = ", ".join(self.robot.contact_names[i] for i in self.axle)
        return InfeasibleError(
            "lateral", f"{spec.lateral:+.3f} m: the wheels {legs} roll only along the heading "
            "(their legs have no abduction joint) with the body level over them, so the push "
            "cannot move the CoM sideways without turning; allowed lateral is 0 m (turn with "
            "yaw, then jump forward)", bound=0.0)

    def relaxed_bounds(self, widen=1.0):
        """(lbg, ubg, lbx, ubx) with the joint limits relaxed.

        The motor torque limits are lifted and the joint ranges widened by `widen` [rad]:
        the NLP whose solution shows which joint limit a request exceeds.
        """
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        idx = self.row_indices("joint_torque")
        lbg[idx], ubg[idx] = -RELAXED_TORQUE, RELAXED_TORQUE
        return lbg, ubg, self.lbx - widen, self.ubx + widen

    def limits_binding(self, w, p, torque=0.98, angle=0.01):
        """Whether an iterate presses on a joint limit.

        A torque over `torque` of its limit or an angle within `angle` [rad] of its bound
        (or beyond either).
        """
        ratios = np.abs(np.array(self.leg_loads(w, p)))
        joints = self.knot_arrays(w, p).joints[1:]
        lower, upper = fm.joint_range_bound(self.legs, self.joint_margin)
        return bool(ratios.max() > torque * self.usable or np.any(joints < lower + angle)
                    or np.any(joints > upper - angle))

    def limit_violations(self, w, p, tol=1e-3):
        """Joint limits a solution exceeds, worst first.

        Each (excess, joint, what, value, bound, knot): excess the torque over what the plan
        may use of its limit (the limit less force_headroom), relative to that, or the angle
        beyond the range [rad].
        """
        ratios = np.array(self.leg_loads(w, p)).reshape(self.n + 1, self.n_joints)
        joints = self.knot_arrays(w, p).joints
        limits = np.concatenate([leg.torque_limits for leg in self.legs])
        lower, upper = fm.joint_range_bound(self.legs, self.joint_margin)
        names = [name for leg in self.legs for name in leg.joint_names]
        out = []
        for k in range(1, self.n + 1):
            for j, name in enumerate(names):
                r = abs(ratios[k, j]) / self.usable
                if r > 1.0 + tol:
                    out.append((r - 1.0, name, "torque", r * self.usable * limits[j],
                                self.usable * limits[j], k))
                if joints[k, j] < lower[j] - tol:
                    out.append((lower[j] - joints[k, j], name, "angle", joints[k, j],
                                lower[j], k))
                elif joints[k, j] > upper[j] + tol:
                    out.append((joints[k, j] - upper[j], name, "angle", joints[k, j],
                                upper[j], k))
        return sorted(out, key=lambda v: -v[0])

    def limit_refusal(self, w, p, schedule):
        """InfeasibleError naming the joint limit a solution exceeds most (None: none).

        schedule: the request's reference.ContactSchedule (knot times and phases).
        """
        found = self.limit_violations(w, p)
        if not found:
            return None
        worst = {}      # per joint and kind its worst excess, worst first
        for v in found:
            worst.setdefault((v[1], v[2]), v)
        texts = [self._violation_text(v, schedule) for v in worst.values()]
        _, joint, _, _, bound, _ = found[0]
        message = texts[0].removeprefix(joint + " ")
        if len(texts) > 1:
            message += "; also " + ", ".join(texts[1:3])
        message += (" (what the plan without the joint limits needs; the solver found none "
                    "within them)")
        return InfeasibleError(joint, message, bound=float(bound))

    def _violation_text(self, violation, schedule):
        _, joint, what, value, bound, k = violation
        phase = Phase(int(self.phase_index[k - 1]))
        if k == self.takeoff_knot:
            where = "take-off"
        elif phase is Phase.LANDING and self.phase_index[k - 2] != Phase.LANDING:
            where = "touchdown"
        else:
            where = f"{phase.label} t = {schedule.t[k]:.3f} s"
        if what == "torque":
            share = (f" ({self.usable:.0%} of its {bound / self.usable:.1f} N·m limit; "
                     "kinodynamic.force_headroom)" if self.force_headroom else "")
            return f"{joint} torque {value:.1f} N·m > {bound:.1f} N·m{share} at {where}"
        side = "<" if value < bound else ">"
        return (f"{joint} angle {value:.3f} rad {side} {bound:.3f} rad (its range less the "
                f"{self.joint_margin:g} rad margin) at {where}")


TRANSCRIPTIONS = {"seed": SeedTranscription, "condensed": CondensedTranscription,
                  "kinodynamic": KinodynamicTranscription}
