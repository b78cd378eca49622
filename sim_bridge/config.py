"""Controller and simulation parameters (config/sim.yaml), with defaults for every key.

The YAML is merged over `DEFAULTS` (unknown keys are an error), then a robot's own tuning
(`config/robots/<name>/sim.yaml`, if there is one), then explicit overrides, and frozen into a
typed `SimConfig`: one dataclass per section, so a controller reads `cfg.push.kp_pos`.
"""

import copy
import dataclasses
from dataclasses import dataclass
from pathlib import Path

from srb_jump_planner.resources import config_path
from srb_jump_planner.safe_io import load_yaml, short

DEFAULTS = {
    "control_dt": 0.001,
    "balance": {"q_x": 500.0, "q_pitch": 200.0, "q_yaw": 30.0, "q_vx": 100.0,
                "q_pitch_rate": 2.0, "q_yaw_rate": 1.0, "r_wheel": 0.5, "leg_kp": 300.0,
                "leg_kd": 6.0, "roll_kp": 0.6, "roll_kd": 0.0, "height_rate": 0.10},
    "push": {"kp_pos": [300.0, 300.0, 300.0], "kd_pos": [60.0, 50.0, 30.0],
             "kp_att": [10, 10, 200.0], "kd_att": [120, 120, 25.0],
             "w_force": 1.0, "w_torque": 20.0, "w_plan": 0.002, "min_normal_force": 2.0,
             "foot_kp": 20000.0, "foot_kd": 200.0, "foot_relative": True,
             "foot_pitch_kp": 0.05, "foot_pitch_kd": 0.0, "foot_pitch_max": 0.04,
             "hip_pitch_kp": 20.0,
             "hip_pitch_kd": 0.1},
    "flight": {"leg_kp": 100.0, "leg_kd": 3.0, "landing_extension": 0.0,
               "wheel_speed_kd": 0.05, "wheel_torque": 5.0, "max_pitch_comp": 0.5,
               "wheel_pitch_kp": 10.0, "wheel_pitch_kd": 1.0},
    "landing": {"touchdown_force": 15.0, "track_fraction": 0.8, "handover_time": 0.05,
                "max_pitch_error": 0.15,
                "leg_kp": 150.0,
                "leg_kd": 5.0, "duration": 0.4, "pitch_recover_time": 0.4},
    # Robots on point feet (see config/sim.yaml): the standing PD wrench that a contact-force
    # QP distributes over the feet, the legs' torques, the flight swing (wheel robots balance
    # with `balance`).
    "stance": {"kp_pos": [150.0, 150.0, 150.0], "kd_pos": [25.0, 25.0, 25.0],
               "kp_att": [250.0, 250.0, 250.0], "kd_att": [30.0, 30.0, 30.0],
               "joint_kd": 0.3, "accel_filter": 0.3, "swing_fraction": 0.6,
               "swing_lift": 0.04},
    "fall": {"max_tilt": 0.7, "max_tilt_flight": 1.2},
    "settle": {"pitch": 0.035, "speed": 0.10, "rate": 0.2, "hold": 0.3, "window": 2.0},
    # sim_bridge.plan_gate: what a plan must satisfy to be armed (see config/sim.yaml).
    "plan_gate": {"max_points": 2000, "max_message_bytes": 2_000_000,
                  "max_file_bytes": 20_000_000, "max_text": 128, "max_duration": 5.0,
                  "min_dt": 2.0e-4, "mass_tolerance": 0.02, "inertia_tolerance": 0.05,
                  "gravity_tolerance": 0.05, "friction_tolerance": 0.02,
                  "force_margin": 0.05, "force_tolerance": 0.5, "reach_margin": 0.02,
                  "ground_tolerance": 0.01, "wheel_slip": 0.002, "max_tilt": 0.35,
                  "yaw_margin": 0.1, "max_com_distance": 2.0, "com_height": [0.05, 1.0],
                  "start_tolerance": 0.002, "final_speed": 0.05, "final_rate": 0.1,
                  "dynamics": {"eq1": 1.0e-3, "eq2": 1.0e-3, "eq3": 1.0e-4, "eq4": 1.0e-3,
                               "eq5_7": 1.0e-4, "eq6": 1.0e-5}},
    # What `success` of a jump result means besides no fall and settled (see config/sim.yaml).
    "result": {"apex_tolerance": 0.15, "apex_tolerance_min": 0.005, "landing_tolerance": 0.05},
}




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


_SECTIONS = {"balance": BalanceConfig, "push": PushConfig, "flight": FlightConfig,
             "landing": LandingConfig, "stance": StanceConfig, "fall": FallConfig,
             "settle": SettleConfig, "result": ResultConfig}


@dataclass(frozen=True)
class SimConfig:
    """The whole simulator configuration, typed (see config/sim.yaml for every key)."""

    control_dt: float
    balance: BalanceConfig
    push: PushConfig
    flight: FlightConfig
    landing: LandingConfig
    stance: StanceConfig
    fall: FallConfig
    settle: SettleConfig
    result: ResultConfig
    plan_gate: dict            # sim_bridge.plan_gate reads it into its own limits

    @classmethod
    def from_dict(cls, data):
        """Freeze a merged config mapping; ValueError names a value of the wrong type."""
        kw = {"control_dt": _float(data["control_dt"], "control_dt"),
              "plan_gate": copy.deepcopy(data["plan_gate"])}
        for name, section in _SECTIONS.items():
            values = {}
            for f in dataclasses.fields(section):
                default = DEFAULTS[name][f.name]
                where = f"{name}.{f.name}"
                raw = data[name][f.name]
                if isinstance(default, bool):
                    if not isinstance(raw, bool):
                        raise ValueError(f"sim config: {where} must be true or false")
                    values[f.name] = raw
                elif isinstance(default, list):
                    if not isinstance(raw, (list, tuple)) or len(raw) != len(default):
                        raise ValueError(f"sim config: {where} must be a list of "
                                         f"{len(default)} numbers")
                    values[f.name] = tuple(_float(v, where) for v in raw)
                else:
                    values[f.name] = _float(raw, where)
            kw[name] = section(**values)
        return cls(**kw)

    def as_dict(self):
        """Plain nested dict (for result files and config dumps)."""
        return dataclasses.asdict(self)


def _float(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"sim config: {where}={short(value)} is not a number")
    return float(value)


def _merge(base, over, where=""):
    for key, value in (over or {}).items():
        if key not in base:
            raise ValueError(f"sim config: unknown key {short(f'{where}{key}')} "
                             f"(known: {', '.join(base)})")
        if isinstance(base[key], dict):
            if not isinstance(value, dict):
                raise ValueError(f"sim config: '{where}{key}' must be a mapping")
            _merge(base[key], value, f"{where}{key}.")
        else:
            base[key] = value
    return base


def _read(path):
    """One sim YAML, bounded (safe_io.MAX_YAML_BYTES, alias and depth limits)."""
    data = load_yaml(path, "sim config") or {}
    if not isinstance(data, dict):
        raise ValueError(f"sim config: '{path}' is not a YAML mapping")
    return data


def load_sim_config(path=None, overrides=None, robot=None):
    """The typed config: defaults, config/sim.yaml, the robot's sim.yaml, `path`, overrides.

    robot: a RobotConfig (or None); its folder's `sim.yaml`, if present, holds the robot's
    own controller tuning. path: a user's YAML over both (every key optional).
    """
    if isinstance(path, SimConfig):
        return path
    cfg = copy.deepcopy(DEFAULTS)
    try:
        shipped = config_path("sim.yaml")
    except FileNotFoundError:
        shipped = None
    if shipped is not None and shipped.is_file():
        _merge(cfg, _read(shipped))
    if robot is not None and robot.source:
        own = Path(robot.source).parent / "sim.yaml"
        if own.is_file():
            _merge(cfg, _read(own))
    if path is not None:
        if not Path(path).is_file():
            raise ValueError(f"sim config: no such file '{path}'")
        _merge(cfg, _read(path))
    _merge(cfg, overrides or {})
    if not 0.0005 <= _float(cfg["control_dt"], "control_dt") <= 0.002:
        raise ValueError(f"sim config: control_dt={cfg['control_dt']} outside 0.0005..0.002 s")
    return SimConfig.from_dict(cfg)
