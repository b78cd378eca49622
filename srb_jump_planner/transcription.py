"""Transcriptions of the jump NLP: where variables and constraint rows sit.

* SeedTranscription: the seed's decision vector [Xdd, Xd, X, F] per knot (24 N values for
  two contacts) with Eqs (1)-(7) as equality rows between consecutive knots.
* CondensedTranscription: multiple shooting, w = [x0, u0, x1, u1, ..., xN] with state
  [p, α, ṗ, ω], control [F, α̇] and x(k+1) = f(x(k), u(k)). Each stage lists its dynamics gap
  first and then its path rows, the order fatrop's structure detection needs.

Wheels (rolling contacts) add how far they have rolled along the heading to the knot vector
(seed) or the state (condensed): in stance a wheel rolls, in the air its value is kept, and it
lands where along the landing heading the solver puts it. Point feet stay parameters. Each
knot's time step is a parameter, so one built NLP serves every phase duration.

Both read the same parameter vector (layout.global_param_layout + per-knot params), use the
same constraint families and costs from `formulation`, and expose a casadi Function that maps
(w, p) to the knot arrays (`knot_arrays`: a KnotArrays), so results are unpacked in one way.
Numbers come in as typed records too: the guess and the tracking reference as a
`reference.ReferenceMotion`, the initial state as an `InitialState`.
"""

from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np

from . import formulation as fm
from .layout import (
    WEIGHT_BLOCKS,
    Layout,
    control_layout,
    global_param_layout,
    knot_layout,
    knot_param_layout,
    state_layout,
)
from .schedule import Phase


@dataclass(frozen=True)
class InitialState:
    """The given state at t = 0 (world frame): the initial-state parameters of the NLP."""

    position: np.ndarray        # (3,) CoM position [m]
    euler: np.ndarray           # (3,) ZYX angles [rad]
    velocity: np.ndarray        # (3,) CoM velocity [m/s]
    omega: np.ndarray           # (3,) angular velocity [rad/s]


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


class Transcription:
    """Common part: parameters, row collection, result extraction."""

    name = ""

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
        self.gpar = global_param_layout()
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
        self.g = ca.vertcat(*[r.expr for r in self.g_rows])
        self.lbg = np.concatenate([r.lb for r in self.g_rows])
        self.ubg = np.concatenate([r.ub for r in self.g_rows])
        self.equality = [e for r in self.g_rows for e in r.equality]
        for r in self.g_rows:
            self.families[r.family] = self.families.get(r.family, 0) + r.expr.shape[0]
        out = self._knot_arrays
        self.extract = ca.Function("extract", [self.w, self.p],
                                   [ca.horzcat(*out[k]).T for k in self._array_names],
                                   ["w", "p"], list(self._array_names))

    _array_names = ("position", "euler", "velocity", "omega", "acceleration", "omega_dot",
                    "forces", "feet")

    def knot_arrays(self, w, p):
        """The KnotArrays of decision vector `w` under parameters `p`."""
        values = {name: np.array(v) for name, v in zip(self._array_names, self.extract(w, p))}
        for name in ("forces", "feet"):
            values[name] = values[name].reshape(self.n, self.c, 3)
        return KnotArrays(**values)

    def add(self, rows):
        """Append constraint rows (a list of formulation.Rows) in order."""
        self.g_rows.extend(rows)

    @property
    def nlp(self):
        """The casadi NLP dict {x, p, f, g}.

        Common subexpressions are merged first: the per-knot rotation matrices appear in
        several constraint families, and merging them shortens the derivative graphs.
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
        rows = fm.reach_box(self.robot, knot["pos"], euler, feet, contact)
        if k == self.takeoff_knot:
            rows += fm.takeoff_state(knot["pos"], knot["vel"], self.gp["takeoff_z"],
                                     self.gp["takeoff_vz"])
        if euler is not None and self.max_tilt is not None:
            rows += fm.tilt_bound(euler, self.max_tilt)
        return rows

    def wheel_guess(self, guess):
        """(N+1, W) wheel roll of a ReferenceMotion guess (knot 0 included): kept in the air."""
        rolled = guess.rolled
        w = np.zeros((self.n + 1, self.n_wheels))
        for k in range(1, self.n + 1):
            carried = [m == "carried" for m in self.wheel_modes(k - 1)]
            w[k] = np.where(carried, w[k - 1], rolled[k - 1])
        return w

    def pack_params(self, spec, schedule, reference, initial):
        """Numeric parameter vector for one request.

        schedule: its reference.ContactSchedule; reference: its ReferenceMotion; initial: the
        InitialState.
        """
        # The ballistic take-off speed is half a flight step of gravity below the knot mean.
        dt_flight = float(schedule.dt[min(self.takeoff_knot, self.n - 1)])
        gp = self.gpar.join(init_pos=initial.position,
                            init_euler=initial.euler, init_vel=initial.velocity,
                            init_omega=initial.omega,
                            goal_pos=[spec.forward, spec.lateral, spec.stand_height],
                            goal_euler=[0.0, 0.0, spec.yaw],
                            takeoff_z=spec.takeoff_height,
                            takeoff_vz=spec.takeoff_speed
                            - 0.5 * self.robot.gravity_vector[2] * dt_flight,
                            **{f"w_{name}": getattr(spec.weights, name)
                               for name in WEIGHT_BLOCKS})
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
    """Multiple shooting: state [p, α, ṗ, ω], control [F, α̇], stage-ordered for fatrop."""

    name = "condensed"

    @property
    def force_scale(self):
        """Newtons per unit of the force control: the static load of one contact [N]."""
        return self.robot.mass * self.robot.g / self.robot.n_contacts

    def _build(self):
        xl = self.xlay = state_layout(self.attitude, self.n_wheels)
        self.modes = [self.wheel_modes(k) for k in range(self.n)]
        # Controls carry forces only for the contacts in the schedule: in flight the control is
        # just (α̇, ω̇), which makes those stages cheaper for fatrop than zero-force rows would.
        self.ulays = [control_layout(int(np.count_nonzero(self.in_contact[k])), self.attitude,
                                     self.modes[k].count("roll"),
                                     self.modes[k].count("touchdown"))
                      for k in range(self.n)]
        xs = [xl.sym(f"x{k}") for k in range(self.n + 1)]
        us = [self.ulays[k].sym(f"u{k}") for k in range(self.n)]
        self._w_parts = [v for k in range(self.n) for v in (xs[k], us[k])] + [xs[self.n]]
        states = [xl.split(x) for x in xs]
        accs, omega_dots = [], []
        forces = []
        for k in range(self.n):
            xk, uk, kp = states[k], self.ulays[k].split(us[k]), self.kp[k]
            dt = kp["dt"]
            contact = self.in_contact[k]
            # The force control is in units of the static per-contact load: it puts forces
            # on the scale of the other variables, which fatrop (no automatic scaling) needs.
            uk["force"] = fm.scheduled_force(self.force_scale * uk["force"], contact)
            forces.append(uk["force"])
            wheels = None
            if self.n_wheels:
                wheels = fm.wheel_step(xk["wheels"], dt, uk.get("roll_speed"),
                                       uk.get("touchdown"), self.modes[k])
            feet = self.contact_points(k + 1, wheels)
            if self.attitude:
                pos, euler, vel, omega, acc, omega_dot, rate_res = self.model.step(
                    xk["pos"], xk["euler"], xk["vel"], xk["omega"], uk["force"],
                    uk["euler_rate"], feet, dt)
                nxt = xl.join(pos=pos, euler=euler, vel=vel, omega=omega, **(
                    {"wheels": wheels} if self.n_wheels else {}))
            else:
                pos, vel, acc = self.model.step(xk["pos"], xk["vel"], uk["force"], feet, dt)
                omega_dot, rate_res = None, None
                nxt = xl.join(pos=pos, vel=vel, **({"wheels": wheels} if self.n_wheels else {}))
            # Stage k: gap first, then rows on (x_k, u_k) only.
            gap = xs[k + 1] - nxt
            self.add([fm.Rows("dynamics", gap, np.zeros(xl.size), np.zeros(xl.size))])
            if k == 0:
                init = self.init_blocks()
                if self.n_wheels:
                    init["wheels"] = ca.SX.zeros(self.n_wheels)
                self.add(fm.initial_state(xk, init))
            else:
                self._state_rows(k, xk)
            nxt_knot = {"force": uk["force"], "acc": acc}
            self.add(fm.force_families(self.robot, uk["force"], contact, kp["heading"],
                                       schedule_rows=False))
            if "roll_speed" in uk:
                self.add(fm.rolling_speed_bound(self.robot, uk["roll_speed"]))
                self.cost += fm.rolling_cost(uk["roll_speed"], self.rolling_weight)
            if rate_res is not None:
                self.add([fm.Rows("dynamics", rate_res, np.zeros(3), np.zeros(3))])
                nxt_knot["omega_dot"] = omega_dot
            if k + 1 == self.n:
                self.add(fm.final_rest_accel(nxt_knot))
            # Cost of stage k: state of knot k (k >= 1), acceleration and force of knot k+1.
            if k > 0:
                self.cost += fm.tracking_cost(xk, self.kp[k - 1], self.weights, fm.STATE_BLOCKS)
            self.cost += fm.tracking_cost(nxt_knot, kp, self.weights, fm.ACCEL_BLOCKS)
            self.cost += fm.force_cost(uk["force"], self.weights, self.c)
            accs.append(acc)
            omega_dots.append(omega_dot if omega_dot is not None else ca.SX.zeros(3))
        last = states[self.n]
        self._state_rows(self.n, last)
        self.add(fm.final_rest_state(last, self.gp["goal_pos"], self.gp["goal_euler"]))
        if self.n_wheels:
            self.add(fm.final_wheels(last["wheels"]))
        self.cost += fm.tracking_cost(last, self.kp[self.n - 1], self.weights, fm.STATE_BLOCKS)
        zero3 = ca.SX.zeros(3)
        self._knot_arrays = {
            "position": [s["pos"] for s in states],
            "velocity": [s["vel"] for s in states],
            "euler": [s.get("euler", zero3) for s in states],
            "omega": [s.get("omega", zero3) for s in states],
            "acceleration": accs,
            "omega_dot": omega_dots,
            "forces": forces,
            "feet": self.reported_feet([self.contact_points(k, states[k].get("wheels"))
                                        for k in range(1, self.n + 1)]),
        }

    def _state_rows(self, k, xk):
        """Rows on the state of knot k (1..N): reach box, take-off, attitude bound."""
        feet = self.contact_points(k, xk.get("wheels"))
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


TRANSCRIPTIONS = {"seed": SeedTranscription, "condensed": CondensedTranscription}
