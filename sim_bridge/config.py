"""Controller and simulation parameters (config/sim.yaml), with defaults for every key."""

import copy
from pathlib import Path

import yaml

from srb_jump_planner.resources import config_path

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
    "fall": {"max_tilt": 0.7, "max_tilt_flight": 1.2},
    "settle": {"pitch": 0.035, "speed": 0.10, "rate": 0.2, "hold": 0.3, "window": 2.0},
    # sim_bridge.plan_gate: what a plan must satisfy to be armed (see config/sim.yaml).
    "plan_gate": {"max_points": 2000, "max_message_bytes": 2_000_000,
                  "max_file_bytes": 20_000_000, "max_text": 128, "max_duration": 5.0,
                  "min_dt": 2.0e-4, "mass_tolerance": 0.02, "inertia_tolerance": 0.05,
                  "gravity_tolerance": 0.05, "friction_tolerance": 0.02,
                  "force_margin": 0.05, "force_tolerance": 0.5, "reach_margin": 0.02,
                  "ground_tolerance": 0.01, "wheel_slip": 0.002, "max_tilt": 0.35,
                  "yaw_margin": 0.05, "max_com_distance": 2.0, "com_height": [0.05, 1.0],
                  "start_tolerance": 0.002, "final_speed": 0.05, "final_rate": 0.1,
                  "dynamics": {"eq1": 1.0e-3, "eq2": 1.0e-3, "eq3": 1.0e-4, "eq4": 1.0e-3,
                               "eq5_7": 1.0e-4, "eq6": 1.0e-5}},
    # What `success` of a jump result means besides no fall and settled (see config/sim.yaml).
    "result": {"apex_tolerance": 0.15, "apex_tolerance_min": 0.005, "landing_tolerance": 0.05},
}


def _merge(base, over, where=""):
    for key, value in (over or {}).items():
        if key not in base:
            raise ValueError(f"sim config: unknown key '{where}{key}' "
                             f"(known: {', '.join(base)})")
        if isinstance(base[key], dict):
            if not isinstance(value, dict):
                raise ValueError(f"sim config: '{where}{key}' must be a mapping")
            _merge(base[key], value, f"{where}{key}.")
        else:
            base[key] = value
    return base


def load_sim_config(path=None, overrides=None):
    """Return the config dict: defaults, then config/sim.yaml (or `path`), then `overrides`."""
    cfg = copy.deepcopy(DEFAULTS)
    if path is None:
        try:
            path = config_path("sim.yaml")
        except FileNotFoundError:
            path = None
    if path is not None and Path(path).is_file():
        with open(path, encoding="utf-8") as fh:
            _merge(cfg, yaml.safe_load(fh) or {})
    _merge(cfg, overrides or {})
    if not 0.0005 <= float(cfg["control_dt"]) <= 0.002:
        raise ValueError(f"sim config: control_dt={cfg['control_dt']} outside 0.0005..0.002 s")
    return cfg
