"""JumpPlan: the solved jump trajectory and its JSON file format ``srb_jump_plan/1``.

Conventions: SI units, world frame z up, angles ZYX (roll φ, pitch θ, yaw ψ, R = Rz(ψ)Ry(θ)Rx(φ)),
angular velocity ω and forces in the world frame. N knots k = 1..N; each phase has its own
time step (its duration over its fixed number of knots), dt(k) = t[k] - t[k-1]; knot 0 is the
given initial state (CoM at (0, 0, stand_height), yaw 0, at rest). The last knot
is at rest at the stand height, displaced by (forward, lateral) and rotated by yaw.

Discretisation (the seed's Eqs 1-7, semi-implicit Euler): knot k holds Ẍ(k), Ẋ(k), X(k), F(k);
the force F(k) acts over the interval (t[k-1], t[k]] and produces the acceleration of knot k:

    p̈(k) = Σ_i f_i(k)/m + g
    I_w ω̇(k) + ω(k-1) × I_w ω(k-1) = Σ_i (foot_i(k) − p(k)) × f_i(k)
        with I_w = R(α(k-1)) I_body R(α(k-1))ᵀ
    ṗ(k) = ṗ(k-1) + dt(k) p̈(k),   ω(k) = ω(k-1) + dt(k) ω̇(k)
    p(k) = p(k-1) + dt(k) ṗ(k),   α(k) = α(k-1) + dt(k) E(α(k)) ω(k)

Because of this scheme the velocity of knot k is the mean velocity over (t[k-1], t[k]]; in
flight the knots lie exactly on the ballistic parabola that leaves p(k_to) at t[k_to] with
velocity ṗ(k_to) + g dt/2 (k_to = last push knot, dt the flight phase's step).

JSON keys (arrays are nested lists; N = number of knots, C = number of contacts):

    format          "srb_jump_plan/1"
    plan_id         string, unique per solve
    robot           {name, mass [kg], inertia (3x3 body frame, kg m^2), contact_names (C),
                     friction, max_normal_force [N], max_rolling_force [N]}
    gravity         [gx, gy, gz] m/s^2
    dt              time step of the flight phase [s] (each phase's step is in `phases`)
    stand_height    CoM height over the ground at rest [m]
    t               (N+1) knot times [s], t[0] = 0 is the initial state
    position        (N+1)x3 CoM position [m]
    euler           (N+1)x3 ZYX angles [φ, θ, ψ] [rad]
    velocity        (N+1)x3 CoM velocity [m/s]
    omega           (N+1)x3 angular velocity, world frame [rad/s]
    acceleration    N x3 CoM acceleration of knots 1..N [m/s^2]
    omega_dot       N x3 angular acceleration of knots 1..N [rad/s^2]
    forces          N x C x 3 contact forces on the robot, world frame [N] (zero in flight)
    in_contact      N x C booleans
    foot_positions  N x C x 3 contact points on the ground, world frame [m]; in flight the
                    touchdown points of the landing. Wheels roll: their points move along
                    the heading during a stance; point feet stay where they touched down
    phase_index     N ints: 0 push (stance), 1 flight, 2 landing (stance)
    phases          [{name: "push"|"flight"|"landing", t_start, t_end [s], dt [s], knots}]
    takeoff         {knot, time, position, velocity} ballistic take-off state (see above)
    metrics         {rise [m] (apex over the start (stand) height: the requested `height`),
                     flight_rise [m] (apex over the take-off height, v_z^2 / 2g of the
                     take-off state), apex_height [m] (CoM height at the apex),
                     takeoff_height [m] (CoM height at take-off), apex_over_stand [m] (same
                     as rise, kept for readers of older files), flight_time [s],
                     ballistic_flight_time [s] (2 v_z / g of the take-off state),
                     peak_force [N] (largest per-contact force norm), forward, lateral [m],
                     yaw [rad] (achieved), max_abs_roll, max_abs_pitch [rad],
                     max_force_step [N] (largest knot-to-knot change of a force component
                     within a stance phase), max_wheel_travel [m] (largest distance a wheel
                     rolls within a stance)}
    solver          {name, fallback_from (the solver that failed first, or null),
                     formulation, model, status, success, iterations, solve_time_s (all
                     attempts of the request), setup_time_s, solve_times_s (list; one per
                     repeat), time_limit_s, cost}
    request         the JumpSpec as a dict

Writers also offer CSV (one row per knot) and a C header; see srb_jump_planner.export.
"""

import json
from dataclasses import dataclass, field

import numpy as np

FORMAT = "srb_jump_plan/1"
PHASE_NAMES = ("push", "flight", "landing")

_ARRAY_KEYS = {
    # key: (dtype, trailing shape as a function of C) used when reading a file back
    "t": (float, ()), "position": (float, (3,)), "euler": (float, (3,)),
    "velocity": (float, (3,)), "omega": (float, (3,)), "acceleration": (float, (3,)),
    "omega_dot": (float, (3,)), "forces": (float, ("C", 3)), "in_contact": (bool, ("C",)),
    "foot_positions": (float, ("C", 3)), "phase_index": (int, ()), "gravity": (float, (3,)),
}


@dataclass
class JumpPlan:
    """A solved jump; attributes mirror the JSON keys (numpy arrays for the array keys)."""

    plan_id: str
    robot: dict
    gravity: np.ndarray
    dt: float
    stand_height: float
    t: np.ndarray
    position: np.ndarray
    euler: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    acceleration: np.ndarray
    omega_dot: np.ndarray
    forces: np.ndarray
    in_contact: np.ndarray
    foot_positions: np.ndarray
    phase_index: np.ndarray
    phases: list
    takeoff: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    request: dict = field(default_factory=dict)
    format: str = FORMAT

    @property
    def n_knots(self):
        """Number of knots N (the initial state is not a knot)."""
        return int(len(self.t) - 1)

    @property
    def n_contacts(self):
        """Number of contacts C."""
        return int(self.forces.shape[1])

    @property
    def contact_names(self):
        """Contact names in array order."""
        return list(self.robot.get("contact_names", []))

    def to_dict(self):
        """Plain JSON-ready dict (format srb_jump_plan/1)."""
        out = {"format": self.format, "plan_id": self.plan_id, "robot": _plain(self.robot),
               "gravity": self.gravity.tolist(), "dt": float(self.dt),
               "stand_height": float(self.stand_height)}
        for key in ("t", "position", "euler", "velocity", "omega", "acceleration", "omega_dot",
                    "forces", "in_contact", "foot_positions", "phase_index"):
            out[key] = np.asarray(getattr(self, key)).tolist()
        out["phases"] = _plain(self.phases)
        out["takeoff"] = _plain(self.takeoff)
        out["metrics"] = _plain(self.metrics)
        out["solver"] = _plain(self.solver)
        out["request"] = _plain(self.request)
        return out

    @classmethod
    def from_dict(cls, data):
        """Rebuild a plan from `to_dict()` output; checks the format tag and array shapes."""
        if data.get("format") != FORMAT:
            raise ValueError(f"format: expected '{FORMAT}', got {data.get('format')!r}")
        n = len(data["t"]) - 1
        c = len(data["robot"]["contact_names"])
        kw = {}
        for key, (dtype, tail) in _ARRAY_KEYS.items():
            arr = np.asarray(data[key], dtype=dtype)
            lead = () if key == "gravity" else ((n + 1,) if key in (
                "t", "position", "euler", "velocity", "omega") else (n,))
            shape = lead + tuple(c if s == "C" else s for s in tail)
            if arr.size == 0:
                arr = arr.reshape(shape)
            if arr.shape != shape:
                raise ValueError(f"{key}: expected shape {shape}, got {arr.shape}")
            kw[key] = arr
        return cls(plan_id=str(data["plan_id"]), robot=dict(data["robot"]),
                   dt=float(data["dt"]), stand_height=float(data["stand_height"]),
                   phases=list(data["phases"]), takeoff=dict(data.get("takeoff", {})),
                   metrics=dict(data.get("metrics", {})), solver=dict(data.get("solver", {})),
                   request=dict(data.get("request", {})), **kw)

    def save_json(self, path):
        """Write the plan as JSON (format srb_jump_plan/1)."""
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(self.to_dict(), fh, indent=1)
            fh.write("\n")

    @classmethod
    def load_json(cls, path):
        """Read a plan written by `save_json`."""
        with open(path, encoding="utf-8") as fh:
            return cls.from_dict(json.load(fh))

    def summary(self):
        """One-line human summary: rise, flight, peak force, solve time, iterations.

        The rise is the apex over the start (stand) height, the requested `height`; the
        flight rise in brackets is the part above the take-off height.
        """
        m, s = self.metrics, self.solver
        nan = float("nan")
        return (f"rise {m.get('rise', nan) * 100:.1f} cm (flight rise "
                f"{m.get('flight_rise', nan) * 100:.1f} cm from take-off at "
                f"{m.get('takeoff_height', nan) * 100:.1f} cm), flight "
                f"{m.get('flight_time', nan) * 1e3:.0f} ms, peak force "
                f"{m.get('peak_force', nan):.1f} N, solve "
                f"{s.get('solve_time_s', nan) * 1e3:.1f} ms "
                f"({s.get('name', '?')}/{s.get('formulation', '?')}, "
                f"{s.get('iterations', '?')} iterations, {s.get('status', '?')})")


def _plain(obj):
    """Convert numpy scalars/arrays inside dicts and lists to JSON-serialisable values."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
