"""Reading jump plans (`srb_jump_plan/1`) into numpy arrays for the simulation.

Accepts a plan as a JSON file path, a dict, or an object with `to_dict()`/`as_dict()` (such as
`srb_jump_planner.plan.JumpPlan`). This module checks the *form* of a plan: that every field is
there with the right type and shape, within the size limits, and says which field is not.
Whether the numbers are safe to execute on a robot is `sim_bridge.plan_gate`'s job.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim_bridge.config import DEFAULTS

FORMAT = "srb_jump_plan/1"
PHASE_NAMES = ("push", "flight", "landing")
_GATE = DEFAULTS["plan_gate"]


@dataclass
class PlanData:
    """A plan as numpy arrays, with interpolation at a time since the trigger."""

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

    @property
    def n_knots(self):
        """Number of knots N (the initial state is not a knot)."""
        return len(self.t) - 1

    def phase_time(self, name, key):
        """`t_start`/`t_end` of the phase called `name` (push, flight, landing)."""
        for phase in self.phases:
            if phase.get("name") == name:
                return float(phase[key])
        idx = PHASE_NAMES.index(name)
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


def read_plan_file(path, max_bytes=None):
    """The JSON object of a plan file; refuses files above `max_bytes` before reading them."""
    limit = int(_GATE["max_file_bytes"] if max_bytes is None else max_bytes)
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"plan: no such file '{path}'")
    size = path.stat().st_size
    if size > limit:
        raise ValueError(f"plan: '{path}' is {size / 1e6:.1f} MB, above the limit of "
                         f"{limit / 1e6:g} MB (plan_gate.max_file_bytes)")
    try:
        with open(path, "rb") as fh:
            return json.loads(fh.read(limit + 1))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"plan: '{path}' is not valid JSON ({exc})") from None
    except RecursionError:
        raise ValueError(f"plan: '{path}' nests JSON too deeply") from None
    except OSError as exc:
        raise ValueError(f"plan: cannot read '{path}' ({exc.strerror})") from None


def _as_dict(plan, max_file_bytes):
    if isinstance(plan, (str, Path)):
        return read_plan_file(plan, max_file_bytes)
    if isinstance(plan, dict):
        return plan
    for attr in ("to_dict", "as_dict", "to_json_dict"):
        if hasattr(plan, attr):
            return getattr(plan, attr)()
    raise ValueError(f"plan: cannot read a plan from {type(plan).__name__}")


def _text(obj, key, where):
    value = obj.get(key)
    if not isinstance(value, str):
        kind = "missing" if value is None else f"a {type(value).__name__}, not a string"
        raise ValueError(f"plan: {where} is {kind}")
    return value


def _number(obj, key, where, default=None):
    value = obj.get(key, default)
    if value is None:
        raise ValueError(f"plan: {where} is missing")
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"plan: {where} is a {type(value).__name__}, not a number")
    try:
        return float(value)
    except OverflowError:
        raise ValueError(f"plan: {where} is too large for a float") from None


def _length(obj, key, where, n, max_points):
    """len() of a list field, checked against the expected length before any conversion."""
    value = obj.get(key)
    if value is None:
        raise ValueError(f"plan: missing field '{where}'")
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise ValueError(f"plan: field '{where}' is a {type(value).__name__}, not an array")
    size = len(value)
    if n is None and size > max_points:
        raise ValueError(f"plan: field '{where}' has {size} entries, above the limit of "
                         f"{max_points} (plan_gate.max_points)")
    if n is not None and size != n:
        raise ValueError(f"plan: field '{where}' has {size} entries, expected {n}")
    return size


_KINDS = {float: "iuf", bool: "b", int: "iu"}
_KIND_NAMES = {float: "numbers", bool: "booleans", int: "integers"}


def _array(obj, key, shape, dtype=float, where=None, max_points=None):
    """Field `key` as an array of `shape`; ValueError names the field, its shape or type."""
    where = where or key
    _length(obj, key, where, shape[0], max_points)
    try:
        arr = np.asarray(obj[key])
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"plan: field '{where}' is not a regular array of "
                         f"{_KIND_NAMES[dtype]}") from None
    if arr.shape != shape:
        raise ValueError(f"plan: field '{where}' has shape {arr.shape}, expected {shape}")
    if arr.dtype.kind not in _KINDS[dtype]:
        raise ValueError(f"plan: field '{where}' holds {arr.dtype.name} values, expected "
                         f"{_KIND_NAMES[dtype]}")
    return arr.astype(dtype)


def _phases(d):
    phases = d.get("phases", [])
    if not isinstance(phases, list) or len(phases) > len(PHASE_NAMES):
        raise ValueError(f"plan: field 'phases' must be a list of at most {len(PHASE_NAMES)} "
                         f"phases")
    out = []
    for i, phase in enumerate(phases):
        if not isinstance(phase, dict):
            raise ValueError(f"plan: phases[{i}] is a {type(phase).__name__}, not an object")
        name = _text(phase, "name", f"phases[{i}].name")
        if name not in PHASE_NAMES:
            raise ValueError(f"plan: phases[{i}].name '{name[:40]}' is not one of "
                             f"{', '.join(PHASE_NAMES)}")
        for key in ("t_start", "t_end"):
            _number(phase, key, f"phases[{i}].{key}")
        out.append(phase)
    return out


def load_plan(plan, max_points=None, max_file_bytes=None):
    """Read `plan` into a `PlanData`, checking its form; ValueError names the bad field.

    max_points: largest number of knot times (N + 1), checked before any array is converted;
    max_file_bytes: largest plan file read (defaults: the `plan_gate` section of the config).
    """
    if isinstance(plan, PlanData):
        return plan
    max_points = int(_GATE["max_points"] if max_points is None else max_points)
    d = _as_dict(plan, max_file_bytes)
    if not isinstance(d, dict):
        raise ValueError(f"plan: top level is a {type(d).__name__}, not a JSON object")
    fmt = d.get("format")
    if fmt != FORMAT:
        raise ValueError(f"plan: format is {str(fmt)[:40]!r}, expected '{FORMAT}'")
    rob = d.get("robot")
    if not isinstance(rob, dict):
        raise ValueError("plan: missing 'robot' object")
    name = _text(rob, "name", "robot.name")
    names = rob.get("contact_names")
    if not isinstance(names, list) or not names or len(names) > 64 \
            or not all(isinstance(c, str) for c in names):
        raise ValueError(f"plan: robot.contact_names must be a list of 1..64 strings, got "
                         f"{type(names).__name__} {str(names)[:60]}")
    c = len(names)
    n = _length(d, "t", "t", None, max_points) - 1
    if n < 2:
        raise ValueError(f"plan: field 't' needs at least 3 knot times, got {n + 1}")
    t = _array(d, "t", (n + 1,))
    plan_id = d.get("plan_id", "unnamed")
    if not isinstance(plan_id, str):
        raise ValueError(f"plan: plan_id is a {type(plan_id).__name__}, not a string")
    out = PlanData(
        plan_id=plan_id,
        robot_name=name,
        mass=_number(rob, "mass", "robot.mass"),
        inertia=_array(rob, "inertia", (3, 3), where="robot.inertia"),
        contact_names=list(names),
        friction=_number(rob, "friction", "robot.friction"),
        gravity=_array(d, "gravity", (3,)),
        dt=_number(d, "dt", "dt"),
        stand_height=_number(d, "stand_height", "stand_height"),
        t=t,
        position=_array(d, "position", (n + 1, 3)),
        euler=_array(d, "euler", (n + 1, 3)),
        velocity=_array(d, "velocity", (n + 1, 3)),
        omega=_array(d, "omega", (n + 1, 3)),
        acceleration=_array(d, "acceleration", (n, 3)),
        omega_dot=_array(d, "omega_dot", (n, 3)),
        forces=_array(d, "forces", (n, c, 3)),
        in_contact=_array(d, "in_contact", (n, c), dtype=bool),
        foot_positions=_array(d, "foot_positions", (n, c, 3)),
        phase_index=_array(d, "phase_index", (n,), dtype=int),
        phases=_phases(d),
        raw=d,
    )
    return out
