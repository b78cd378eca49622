"""Controller and simulation parameters: config/sim.yaml, typed and validated once.

config/sim.yaml is the base and the one place of every default. Over it come a robot's own
tuning (`config/robots/<name>/sim.yaml`, if there is one) and a user's YAML, each with keys of
the base only (an unknown key is an error) and values of the base's type (a number,
true/false, a list of as many numbers, a mapping). The merged mapping is frozen into a typed
`SimConfig`: one dataclass per section, so a controller reads `cfg.push.kp_pos` and the plan
gate `cfg.plan_gate.max_points`. Changes in code are typed too:
`cfg.with_("push", kp_pos=(200.0, 200.0, 200.0))` is checked as the same key in a YAML file.
"""

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from sim_bridge.control.force_qp import SOLVERS as QP_SOLVERS
from sim_bridge.plan_gate import EQUATIONS, GateLimits
from srb_jump_planner.resources import config_path
from srb_jump_planner.safe_io import load_yaml, short


@dataclass(frozen=True)
class BalanceConfig:
    """Wheel robots standing: LQR weights, leg PD, roll through leg length, height rate."""

    q_x: float
    q_pitch: float
    q_yaw: float
    q_vx: float
    q_pitch_rate: float
    q_yaw_rate: float
    r_wheel: float
    leg_kp: float
    leg_kd: float
    roll_kp: float
    roll_kd: float
    height_rate: float


@dataclass(frozen=True)
class PushConfig:
    """Tracking the plan's stances with the force QP (push, and the landing's first part)."""

    kp_pos: tuple
    kd_pos: tuple
    kp_att: tuple
    kd_att: tuple
    w_force: float
    w_torque: float
    w_plan: float
    min_normal_force: float
    foot_kp: float
    foot_kd: float
    foot_relative: bool
    foot_pitch_kp: float
    foot_pitch_kd: float
    foot_pitch_max: float
    hip_pitch_kp: float
    hip_pitch_kd: float
    apex_release_window: float
    qp_solver: str              # the force QP's solver, one of force_qp.SOLVERS


@dataclass(frozen=True)
class FlightConfig:
    """Legs to the landing posture; wheels spun up and used as reaction wheels."""

    leg_kp: float
    leg_kd: float
    landing_extension: float
    wheel_speed_kd: float
    wheel_torque: float
    max_pitch_comp: float
    wheel_pitch_kp: float
    wheel_pitch_kd: float


@dataclass(frozen=True)
class LandingConfig:
    """Touchdown detection, landing tracking and the hand-over to the stance."""

    touchdown_force: float
    track_fraction: float
    handover_time: float
    max_pitch_error: float
    leg_kp: float
    leg_kd: float
    duration: float
    pitch_recover_time: float


@dataclass(frozen=True)
class StanceConfig:
    """Point-foot robots: standing PD wrench, legs' torques, flight swing (see sim.yaml)."""

    kp_pos: tuple               # CoM position [1/s^2]
    kd_pos: tuple               # CoM velocity [1/s]
    kp_att: tuple               # attitude, times the inertia [1/s^2]
    kd_att: tuple               # angular rate, times the inertia [1/s]
    joint_kd: float             # leg joint damping in stance [N m s/rad]
    accel_filter: float         # low-pass share per tick of the acceleration estimate [-]
    swing_fraction: float       # share of the planned flight the legs swing over [-]
    swing_lift: float           # feet raised in the middle of the swing [m]


@dataclass(frozen=True)
class FallConfig:
    """Tilt beyond which the robot has fallen [rad] (on the ground, in the air)."""

    max_tilt: float
    max_tilt_flight: float


@dataclass(frozen=True)
class SettleConfig:
    """What 'balanced again' means after a landing."""

    pitch: float
    speed: float
    rate: float
    hold: float
    window: float


@dataclass(frozen=True)
class ResultConfig:
    """What `success` of a jump result needs besides no fall and settled."""

    apex_tolerance: float
    apex_tolerance_min: float
    landing_tolerance: float


# Text values: the names a key allows.
_CHOICES = {"push.qp_solver": QP_SOLVERS}

_SECTIONS = {"balance": BalanceConfig, "push": PushConfig, "flight": FlightConfig,
             "landing": LandingConfig, "stance": StanceConfig, "fall": FallConfig,
             "settle": SettleConfig, "result": ResultConfig, "plan_gate": GateLimits}


@dataclass(frozen=True)
class SimConfig:
    """The whole simulator configuration, typed (see config/sim.yaml for every key)."""

    timestep: float             # physics step [s] (0: the model's own)
    control_dt: float           # control tick [s]
    balance: BalanceConfig
    push: PushConfig
    flight: FlightConfig
    landing: LandingConfig
    stance: StanceConfig
    fall: FallConfig
    settle: SettleConfig
    result: ResultConfig
    plan_gate: GateLimits

    def with_(self, section=None, **changes):
        """Copy with fields of `section` replaced, each checked as that key of a YAML file is.

        section: "push", "plan_gate", "plan_gate.dynamics", ... (None: the top level, e.g.
        control_dt). ValueError names the key and the type or range it needs.
        """
        over = changes
        for name in reversed(section.split(".")) if section else ():
            over = {name: over}
        return _frozen_config(_merge(self.as_dict(), over))

    def as_dict(self):
        """The config as a mapping of config/sim.yaml's shape (for dumps and `with_`)."""
        out = {"timestep": self.timestep, "control_dt": self.control_dt}
        for name in _SECTIONS:
            record = getattr(self, name)
            out[name] = {f.name: _yaml_value(getattr(record, f.name))
                         for f in dataclasses.fields(record)}
        out["plan_gate"]["dynamics"] = dict(self.plan_gate.dynamics)
        return out


def _yaml_value(value):
    """A field value as config/sim.yaml writes it: tuples as lists."""
    return list(value) if isinstance(value, tuple) else value


def _frozen_config(data):
    """Freeze a merged config mapping whose values `_merge` has checked against the base."""
    if not 0.0005 <= _number(data["control_dt"], "control_dt") <= 0.002:
        raise ValueError(f"sim config: control_dt={data['control_dt']} outside 0.0005..0.002 s")
    step = _number(data["timestep"], "timestep")
    if step != 0.0 and not 0.0001 <= step <= 0.002:
        raise ValueError(f"sim config: timestep={data['timestep']} outside 0.0001..0.002 s "
                         f"(or 0: the model's own)")
    if step and abs(data["control_dt"] / step - round(data["control_dt"] / step)) > 1e-6:
        raise ValueError(f"sim config: control_dt={data['control_dt']} is not a whole number "
                         f"of physics steps (timestep={step})")
    kw = {"timestep": step, "control_dt": float(data["control_dt"])}
    for name, section in _SECTIONS.items():
        values = data[name]
        missing = [f.name for f in dataclasses.fields(section) if f.name not in values]
        if missing:
            raise ValueError(f"sim config: {name}.{missing[0]} is missing from the base "
                             f"config/sim.yaml")
        kw[name] = section(**{f.name: (_dynamics(values[f.name]) if f.name == "dynamics"
                                       else _frozen(values[f.name], f.type))
                              for f in dataclasses.fields(section)})
    return SimConfig(**kw)


def _dynamics(values):
    """plan_gate.dynamics as ((equation, tolerance), ...) in the plan gate's EQUATIONS order."""
    missing = [e for e in EQUATIONS if e not in values]
    if missing:
        raise ValueError(f"sim config: plan_gate.dynamics.{missing[0]} is missing from the base "
                         f"config/sim.yaml")
    return tuple((e, float(values[e])) for e in EQUATIONS)


def _frozen(value, kind):
    """A checked YAML value as a field of type `kind`: lists become tuples of floats."""
    if isinstance(value, list):
        return tuple(float(v) for v in value)
    if isinstance(value, (bool, str)):
        return value
    return int(value) if kind in (int, "int") else float(value)


def _checked(base, value, where):
    """`value` for a key whose base value is `base`; ValueError names the key and the type."""
    if isinstance(base, bool):
        if not isinstance(value, bool):
            raise ValueError(f"sim config: {where} must be true or false")
        return value
    if isinstance(base, str):
        allowed = _CHOICES.get(where, ())
        if not isinstance(value, str) or (allowed and value not in allowed):
            raise ValueError(f"sim config: {where}={short(value)} is not one of "
                             f"{', '.join(allowed)}")
        return value
    if isinstance(base, list):
        if not isinstance(value, (list, tuple)) or len(value) != len(base):
            raise ValueError(f"sim config: {where} must be a list of {len(base)} numbers")
        return [_number(v, where) for v in value]
    if isinstance(base, int):
        x = _number(value, where)
        if x != int(x):
            raise ValueError(f"sim config: {where}={short(value)} is not an integer")
        return int(x)
    return _number(value, where)


def _number(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"sim config: {where}={short(value)} is not a number")
    try:
        return float(value)
    except OverflowError:
        raise ValueError(f"sim config: {where}={short(value)} is too large") from None


def _merge(base, over, where=""):
    """Merge `over` into `base` (in place): keys of the base only, values of the base's type."""
    if not isinstance(over, dict):
        raise ValueError(f"sim config: '{where.rstrip('.') or 'top level'}' must be a mapping")
    for key, value in over.items():
        if key not in base:
            raise ValueError(f"sim config: unknown key {short(f'{where}{key}')} "
                             f"(known: {', '.join(base)})")
        if isinstance(base[key], dict):
            if not isinstance(value, dict):
                raise ValueError(f"sim config: '{where}{key}' must be a mapping")
            _merge(base[key], value, f"{where}{key}.")
        else:
            base[key] = _checked(base[key], value, f"{where}{key}")
    return base


def _read(path):
    """One sim YAML, bounded (safe_io.MAX_YAML_BYTES, alias and depth limits)."""
    data = load_yaml(path, "sim config") or {}
    if not isinstance(data, dict):
        raise ValueError(f"sim config: '{path}' is not a YAML mapping")
    return data


def load_sim_config(path=None, robot=None):
    """The typed config: config/sim.yaml, the robot's sim.yaml, then `path`.

    robot: a RobotConfig (or None); its folder's `sim.yaml`, if present, holds the robot's
    own controller tuning. path: a user's YAML over both (every key optional), or a SimConfig
    (returned as it is). Change a loaded config with `SimConfig.with_`.
    """
    if isinstance(path, SimConfig):
        return path
    try:
        shipped = config_path("sim.yaml")
    except FileNotFoundError as exc:
        raise ValueError(f"sim config: the base config/sim.yaml is missing ({exc})") from None
    cfg = _read(shipped)
    if robot is not None and robot.source:
        own = Path(robot.source).parent / "sim.yaml"
        if own.is_file():
            _merge(cfg, _read(own))
    if path is not None:
        if not Path(path).is_file():
            raise ValueError(f"sim config: no such file '{path}'")
        _merge(cfg, _read(path))
    return _frozen_config(cfg)
