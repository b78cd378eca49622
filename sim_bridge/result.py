"""JumpResult: the outcome of one simulated jump and its JSON file format ``srb_jump_result/1``.

Positions are in the world frame of the simulation, relative to the start where a field says
so; angles in rad; times in s (simulated, unless named wall). Planned values come from the plan
(`planned_apex` is the plan's own rise, `JumpPlan.rise`), achieved values from the simulator's
ground truth. A value that does not exist (no touchdown, not settled) is None, NaN included:
the file has null there.

JSON keys, in file order (the fields of `JumpResult` of the same names):

    format              "srb_jump_result/1"
    plan_id             the plan that was run
    success             no fall, settled, apex and touchdown within config `result`
    failed              [text] every criterion that was missed, with its bound
    fell, fall_reason   whether and why the robot fell ("" if not)
    planned_apex, achieved_apex      rise of the CoM over its start [m]
    apex_error, apex_error_rel       achieved - planned [m], and over planned [-]
    landing_error       horizontal distance of the touchdown CoM from the plan's [m]
    final_position_error   horizontal distance of the final CoM from the plan's end [m]
    planned_landing, achieved_landing   touchdown CoM (x, y) [m]
    planned_yaw, achieved_yaw        heading change of the jump [rad]
    yaw_error, yaw_error_touchdown   achieved - planned, at the end and at touchdown [rad]
    planned_flight_rise, achieved_flight_rise   apex over the lift-off height [m]
    max_abs_pitch, max_abs_roll      largest |pitch|, |roll| during the jump [rad]
    tracking_rms        RMS CoM tracking error in push and flight [m]
    settled, settle_time_s           balanced again, and how long after touchdown [s]
    flight_time_s, planned_flight_time_s   lift-off to touchdown [s]
    jump_start_s        simulated time of the trigger [s]
    control_rate_hz     [Hz]
    qp_solve_us_median, qp_solve_us_max, qp_solves   force QP solve times [us] and count
    perturb             {mass, friction, tilt, noise, seed} of the run
    sim_time_s, wall_time_s, real_time_factor, trigger_time_s, final_mode   the whole run

The run's log and the plan it ran are fields of the object (`log`, `plan`), not of the file.
"""

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields

from sim_bridge.model import Perturbation
from srb_jump_planner.safe_io import load_json, write_atomic

FORMAT = "srb_jump_result/1"
MAX_FILE_BYTES = 1_000_000   # result file read by `load_result` [bytes]


@dataclass(frozen=True)
class JumpResult:
    """One simulated jump's outcome; see the module docstring for every field."""

    plan_id: str
    success: bool
    fell: bool
    fall_reason: str = ""
    failed: tuple = ()
    planned_apex: float = None
    achieved_apex: float = None
    apex_error: float = None
    apex_error_rel: float = None
    landing_error: float = None
    final_position_error: float = None
    planned_landing: tuple = None
    achieved_landing: tuple = None
    planned_yaw: float = None
    achieved_yaw: float = None
    yaw_error: float = None
    yaw_error_touchdown: float = None
    planned_flight_rise: float = None
    achieved_flight_rise: float = None
    max_abs_pitch: float = None
    max_abs_roll: float = None
    tracking_rms: float = None
    settled: bool = None
    settle_time_s: float = None
    flight_time_s: float = None
    planned_flight_time_s: float = None
    jump_start_s: float = None
    control_rate_hz: float = None
    qp_solve_us_median: float = None
    qp_solve_us_max: float = None
    qp_solves: int = None
    perturb: Perturbation = None
    sim_time_s: float = None
    wall_time_s: float = None
    real_time_factor: float = None
    trigger_time_s: float = None
    final_mode: str = None
    format: str = FORMAT
    # Not in the file: the jump's log rows (Simulation.LOG_COLUMNS) and the plan it ran.
    log: tuple = field(default=(), repr=False, compare=False)
    plan: object = field(default=None, repr=False, compare=False)

    _ORDER = ("format", "plan_id", "success", "failed", "fell", "fall_reason")

    def with_(self, **changes):
        """Copy with some fields replaced."""
        return dataclasses.replace(self, **changes)

    def to_dict(self):
        """The JSON object (format srb_jump_result/1): NaN and infinities are null."""
        names = [f.name for f in fields(self) if f.name not in ("log", "plan")]
        order = list(self._ORDER) + [n for n in names if n not in self._ORDER]
        return {name: _plain(getattr(self, name)) for name in order}

    @classmethod
    def from_dict(cls, data):
        """A result of its JSON object (older files without some keys: None there)."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            fmt = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise ValueError(f"result: format is {str(fmt)[:40]!r}, expected '{FORMAT}'")
        known = {f.name for f in fields(cls)} - {"log", "plan"}
        values = {k: v for k, v in data.items() if k in known}
        for key in ("failed", "planned_landing", "achieved_landing"):
            if isinstance(values.get(key), list):
                values[key] = tuple(values[key])
        if isinstance(values.get("perturb"), dict):
            values["perturb"] = Perturbation(**{k: v for k, v in values["perturb"].items()
                                                if k in Perturbation.RANGES})
        for key in ("plan_id", "success", "fell"):
            values.setdefault(key, None)
        return cls(**values)

    def save_json(self, path):
        """Write the result JSON, whole or not at all."""
        write_atomic(path, json.dumps(self.to_dict(), indent=2) + "\n")


def load_result(path):
    """Read a result file written by `JumpResult.save_json` (or an older srb_jump_result/1)."""
    return JumpResult.from_dict(load_json(path, "result", MAX_FILE_BYTES))


def _plain(value):
    if isinstance(value, Perturbation):
        return value.as_dict()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
