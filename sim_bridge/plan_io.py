"""Reading and validating jump plans (`srb_jump_plan/1`) for execution in the simulation.

Accepts a plan as a JSON file path, a dict, or an object with `to_dict()`/`as_dict()` (such as
`srb_jump_planner.plan.JumpPlan`). Bad content raises `ValueError` naming the reason.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT = "srb_jump_plan/1"


@dataclass
class PlanData:
    """A validated plan as numpy arrays, with interpolation at a time since the trigger."""

    plan_id: str
    robot_name: str
    mass: float
    inertia: np.ndarray
    contact_names: list
    friction: float
    gravity: np.ndarray
    dt: float
    stand_height: float
    t: np.ndarray            # (N+1,)
    position: np.ndarray     # (N+1, 3)
    euler: np.ndarray        # (N+1, 3) ZYX: roll, pitch, yaw
    velocity: np.ndarray     # (N+1, 3)
    omega: np.ndarray        # (N+1, 3)
    acceleration: np.ndarray  # (N, 3)
    omega_dot: np.ndarray    # (N, 3)
    forces: np.ndarray       # (N, C, 3)
    in_contact: np.ndarray   # (N, C)
    foot_positions: np.ndarray  # (N, C, 3)
    phase_index: np.ndarray  # (N,)
    phases: list
    raw: dict

    @property
    def duration(self):
        """Time of the last knot [s]."""
        return float(self.t[-1])

    def phase_time(self, name, key):
        """`t_start`/`t_end` of the phase called `name` (push, flight, landing)."""
        for phase in self.phases:
            if phase.get("name") == name:
                return float(phase[key])
        idx = {"push": 0, "flight": 1, "landing": 2}[name]
        knots = np.nonzero(self.phase_index == idx)[0]
        if len(knots) == 0:
            raise ValueError(f"plan: no '{name}' phase")
        return float(self.t[knots[0]] if key == "t_start" else self.t[knots[-1] + 1])

    def knot_state(self, t):
        """Interpolated position, euler, velocity, omega at time t (clamped to the plan)."""
        tt = min(max(float(t), self.t[0]), self.t[-1])
        k = min(max(int(np.searchsorted(self.t, tt, side="right")) - 1, 0), len(self.t) - 2)
        a = (tt - self.t[k]) / (self.t[k + 1] - self.t[k])
        lerp = lambda arr: (1 - a) * arr[k] + a * arr[k + 1]  # noqa: E731
        return lerp(self.position), lerp(self.euler), lerp(self.velocity), lerp(self.omega)

    def knot_index(self, t):
        """Index into the N per-interval arrays for time t (zero-order hold on (t[k], t[k+1]])."""
        k = int(np.searchsorted(self.t, t, side="left") - 1)
        return min(max(k, 0), len(self.t) - 2)


def _as_dict(plan):
    if isinstance(plan, (str, Path)):
        path = Path(plan)
        if not path.is_file():
            raise ValueError(f"plan: no such file '{plan}'")
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"plan: '{plan}' is not valid JSON ({exc})") from None
    if isinstance(plan, dict):
        return plan
    for attr in ("to_dict", "as_dict", "to_json_dict"):
        if hasattr(plan, attr):
            return getattr(plan, attr)()
    raise ValueError(f"plan: cannot read a plan from {type(plan).__name__}")


def _array(d, key, shape):
    if key not in d:
        raise ValueError(f"plan: missing field '{key}'")
    try:
        arr = np.asarray(d[key], dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"plan: field '{key}' is not a numeric array") from None
    if arr.shape != shape:
        raise ValueError(f"plan: field '{key}' has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"plan: field '{key}' contains NaN or infinite values")
    return arr


def load_plan(plan, robot=None, model_mass=None):
    """Validate `plan` and return a `PlanData`.

    robot: the robot yaml dict the simulation runs; the plan must be for that robot (name,
    contact names, mass within 2 %, stand height inside the range).
    """
    if isinstance(plan, PlanData):
        return plan
    d = _as_dict(plan)
    if not isinstance(d, dict):
        raise ValueError("plan: top level is not a JSON object")
    fmt = d.get("format")
    if fmt != FORMAT:
        raise ValueError(f"plan: format is '{fmt}', expected '{FORMAT}'")
    rob = d.get("robot")
    if not isinstance(rob, dict):
        raise ValueError("plan: missing 'robot' object")
    for key in ("name", "mass", "contact_names"):
        if key not in rob:
            raise ValueError(f"plan: robot.{key} is missing")
    names = list(rob["contact_names"])
    if robot is not None:
        if rob["name"] != robot["name"]:
            raise ValueError(f"plan: robot is '{rob['name']}', the simulation runs "
                             f"'{robot['name']}'")
        expected = [c["name"] for c in robot["contacts"]]
        if names != expected:
            raise ValueError(f"plan: contact_names {names} do not match the robot's {expected}")
        mass = float(robot["mass"])
        if abs(float(rob["mass"]) - mass) > 0.02 * mass:
            raise ValueError(f"plan: robot.mass {rob['mass']} kg differs from the robot's "
                             f"{mass} kg by more than 2 %")
    c = len(names)
    if "t" not in d:
        raise ValueError("plan: missing field 't'")
    t = np.asarray(d["t"], dtype=float).reshape(-1)
    n = len(t) - 1
    if n < 2:
        raise ValueError(f"plan: needs at least 3 knot times, got {len(t)}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0) or abs(t[0]) > 1e-9:
        raise ValueError("plan: 't' must start at 0 and increase strictly")
    dt = float(d.get("dt", t[1] - t[0]))
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"plan: dt={dt} must be positive")
    stand = float(d.get("stand_height", 0.0))
    if robot is not None:
        lo, hi = robot["stand_height"]["min"], robot["stand_height"]["max"]
        if not lo <= stand <= hi:
            raise ValueError(f"plan: stand_height {stand} m outside the robot's range "
                             f"{lo}..{hi} m")
    gravity = _array(d, "gravity", (3,)) if "gravity" in d else np.array([0, 0, -9.81])
    out = PlanData(
        plan_id=str(d.get("plan_id", "unnamed")),
        robot_name=str(rob["name"]),
        mass=float(rob["mass"]),
        inertia=np.asarray(rob.get("inertia", np.eye(3) * 0.1), dtype=float).reshape(3, 3),
        contact_names=names,
        friction=float(rob.get("friction", 0.8)),
        gravity=gravity,
        dt=dt,
        stand_height=stand,
        t=t,
        position=_array(d, "position", (n + 1, 3)),
        euler=_array(d, "euler", (n + 1, 3)),
        velocity=_array(d, "velocity", (n + 1, 3)),
        omega=_array(d, "omega", (n + 1, 3)),
        acceleration=_array(d, "acceleration", (n, 3)),
        omega_dot=_array(d, "omega_dot", (n, 3)),
        forces=_array(d, "forces", (n, c, 3)),
        in_contact=np.asarray(d.get("in_contact"), dtype=bool) if "in_contact" in d else None,
        foot_positions=_array(d, "foot_positions", (n, c, 3)),
        phase_index=np.asarray(d.get("phase_index", []), dtype=int).reshape(-1),
        phases=list(d.get("phases", [])),
        raw=d,
    )
    if out.in_contact is None or out.in_contact.shape != (n, c):
        raise ValueError(f"plan: field 'in_contact' missing or not of shape ({n}, {c})")
    if out.phase_index.shape != (n,):
        raise ValueError(f"plan: field 'phase_index' missing or not of length {n}")
    if not set(np.unique(out.phase_index)) <= {0, 1, 2} or 1 not in out.phase_index:
        raise ValueError("plan: phase_index must use 0 (push), 1 (flight), 2 (landing) and "
                         "contain a flight phase")
    if np.linalg.norm(out.position[0, :2]) > 1e-3 or np.linalg.norm(out.velocity[0]) > 1e-3:
        raise ValueError("plan: the CoM must start at (0, 0, stand_height) at rest")
    if np.max(np.abs(out.euler)) > 4.0:
        raise ValueError("plan: euler angles beyond +-4 rad")
    return out
